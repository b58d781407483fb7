"""The GRF fill in a periodic box (SPEC section 10): the one-at-a-time loop's particles bit
for bit across the seams, the overlap bound by the minimum image, and the close pack that
tiles the cell."""
import math

import numpy as np
import pytest

from grfsim import InputError
from grfsim.fill import close_pack, grf
from grfsim.pairs import contact_pairs
from grfsim.regions import make_region
from grf_reference import reference_grf


CASES = [
    # cell, r1, alpha, o_max, M, seed, counting
    ({"shape": "periodic_box", "min": [0, 0], "max": [14, 10]}, 1.0, 0.999, 0.285, 400, 0, "total"),
    ({"shape": "periodic_box", "min": [-3, 2], "max": [9, 14]}, 1.0, 0.99, 0.1, 60, 7, "consecutive"),
    # radii falling fast, and a cell of 2 fill cells along y (each visited once)
    ({"shape": "periodic_box", "min": [0, 0], "max": [12, 2.5]}, 0.7, 0.98, 0.3, 800, 3, "total"),
    ({"shape": "periodic_box", "min": [0, 0, 0], "max": [6, 5, 7]}, 1.0, 0.995, 0.2, 300, 4, "total"),
]


def _near_seams(region, x, r1):
    return np.any((x - region.lo < r1) | (region.hi - x < r1), axis=1)


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{len(c[0]['min'])}d-{c[6]}-s{c[5]}")
def test_periodic_fill_equals_one_at_a_time_loop(case):
    spec, r1, alpha, o_max, M, seed, counting = case
    region = make_region(spec)
    ref = reference_grf(region, o_max, M, seed, r1=r1, alpha=alpha, rejection_count=counting, periodic=True)
    ref_pos, ref_rad, ref_rej = ref.position, ref.radius, ref.rejections_before
    assert len(ref_rad) > 10 and _near_seams(region, ref_pos, r1).sum() > 3
    parallel = 0
    for i, (batch, accepts) in enumerate(((None, 512), (None, 16384), (37, 5), (1, 1), (4096, 300))):
        f = grf(region, r1, alpha, o_max, M, seed, rejection_count=counting, device="cpu", batch=batch,
                batch_accepts=accepts, cell_order=i % 2 == 0)
        assert f.n == len(ref_rad), (batch, f.n, len(ref_rad))
        assert np.array_equal(f.position, ref_pos)
        assert np.array_equal(f.radius, ref_rad)
        assert np.array_equal(f.rejections_before, ref_rej)
        parallel += f.stats.parallel_batches
    assert parallel > 0
    # across the seams the bound holds by the minimum image, and some pairs straddle them
    cell = region.cell
    i, j = contact_pairs(f.position, 1.5 * f.radius, cell)
    d = np.linalg.norm(cell.separation(f.position[j] - f.position[i]), axis=1)
    assert np.all(1.0 - d / (f.radius[i] + f.radius[j]) <= o_max + 1e-12)
    straddle = np.linalg.norm(f.position[j] - f.position[i], axis=1) > d + 1.0
    assert straddle.sum() >= 3


def test_a_free_box_misses_the_seam_pairs_a_periodic_one_refuses():
    """The same trials in a rectangle and a periodic box part where a trial meets a particle
    across the seam: the periodic fill is not the rectangle's."""
    spec = {"min": [0, 0], "max": [14, 10]}
    free = grf({"shape": "rectangle", **spec}, 1.0, 0.999, 0.285, 400, 0, device="cpu")
    per = grf({"shape": "periodic_box", **spec}, 1.0, 0.999, 0.285, 400, 0, device="cpu")
    k = min(free.n, per.n)
    assert not np.array_equal(free.position[:k], per.position[:k])


def test_periodic_cell_too_small_for_the_overlap_range():
    with pytest.raises(InputError) as e:
        grf({"shape": "periodic_box", "min": [0, 0], "max": [2.5, 10]}, 1.0, 0.999, 0.285, 100, 0, device="cpu")
    assert e.value.field == "fill.region" and "too small" in str(e.value)


def test_close_pack_tiles_a_fitting_cell_without_a_seam():
    """A hexagonal lattice of radius r fits a cell of 2 r nx by sqrt(3) r ny (ny even): every
    particle has six neighbours at 2 r by the minimum image, across the seams too."""
    r = 0.5
    cell = {"shape": "periodic_box", "min": [0, 0], "max": [2 * r * 9, math.sqrt(3) * r * 8]}
    cp = close_pack(cell, radius=r)
    assert cp.n == 72 and cp.stats.seam_gap == pytest.approx(0.0, abs=1e-12)
    region = make_region(cell)
    i, j = contact_pairs(cp.position, np.full(cp.n, r * 1.01), region.cell)
    d = np.linalg.norm(region.cell.separation(cp.position[j] - cp.position[i]), axis=1)
    assert np.allclose(d, 2 * r, rtol=1e-12, atol=0)
    assert np.all(np.bincount(np.r_[i, j], minlength=cp.n) == 6)
    # by count: the lattice of the nearest count that fits, and the gap it leaves reported
    cp2 = close_pack(cell, count=70)
    assert cp2.n == 72 and cp2.stats.seam_gap == pytest.approx(0.0, abs=1e-12)


def test_close_pack_3d_tiles_the_cell_of_its_own_periods():
    """ABC-stacked layers in a cell of 4 x 4 x 6 periods (ny even, nz a multiple of 3): an fcc
    packing, twelve neighbours at 2 r for every sphere, across every seam."""
    from grfsim.fill.close_pack_periodic import hex_cell_for

    r = 0.5
    lo, hi = hex_cell_for(96, r, dim=3)
    cp = close_pack({"shape": "periodic_box", "min": list(lo), "max": list(hi)}, radius=r)
    cell = make_region({"shape": "periodic_box", "min": list(lo), "max": list(hi)}).cell
    assert cp.stats.seam_gap == pytest.approx(0.0, abs=1e-12) and cp.n == int(np.prod(cp.stats.lattice))
    i, j = contact_pairs(cp.position, np.full(cp.n, r * 1.01), cell)
    d = np.linalg.norm(cell.separation(cp.position[j] - cp.position[i]), axis=1)
    assert np.allclose(d, 2 * r, rtol=1e-12, atol=0)
    assert np.all(np.bincount(np.r_[i, j], minlength=cp.n) == 12)
