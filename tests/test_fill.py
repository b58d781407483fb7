"""GRF fill tests (CPU): exactness against a plain one-at-a-time loop, geometry, RSA limits."""
import importlib
import math

import numpy as np
import pytest

from grfsim import InputError
from grfsim.fill import close_pack, grf, make_body, radii_table, trial_points, trial_points_device
from grfsim.regions import make_region
from grf_reference import reference_grf


def reference(region, r1, alpha, o_max, M, seed, counting="total", sampling="bbox"):
    """The one-at-a-time loop's (positions, radii, rejections before each)."""
    ref = reference_grf(region, o_max, M, seed, r1=r1, alpha=alpha, rejection_count=counting, sampling=sampling)
    return ref.position, ref.radius, ref.rejections_before


CASES = [
    # region, r1, alpha, o_max, M, seed, counting, sampling
    ({"shape": "disk", "center": [0, 0], "radius": 12.0}, 1.0, 0.999925, 0.285, 300, 0, "total", "bbox"),
    ({"shape": "disk", "center": [0, 0], "radius": 12.0}, 1.0, 0.999925, 0.285, 300, 1, "total", "bbox"),
    ({"shape": "rectangle", "min": [0, 0], "max": [20, 10]}, 1.0, 0.99, 0.1, 500, 7, "total", "bbox"),
    ({"shape": "rectangle", "min": [0, 0], "max": [20, 10]}, 1.0, 0.99, 0.1, 50, 7, "consecutive", "bbox"),
    ({"shape": "polygon", "vertices": [[0, 0], [16, 0], [16, 16], [8, 6], [0, 16]]}, 1.0, 0.995, 0.2, 400, 3,
     "total", "region"),
    ({"shape": "sphere", "center": [0, 0, 0], "radius": 5.0}, 1.0, 0.99, 0.3, 300, 2, "total", "bbox"),
    ({"shape": "box", "min": [0, 0, 0], "max": [6, 5, 4]}, 1.0, 0.995, 0.0, 300, 4, "total", "bbox"),
    ({"shape": "cylinder", "center": [0, 0], "radius": 4.0, "height": 6.0}, 1.0, 0.99, 0.2, 300, 5, "total",
     "region"),
    # radii falling fast (1% a particle): in-batch neighbours' radii must be the exact ones
    ({"shape": "rectangle", "min": [0, 0], "max": [12, 12]}, 1.0, 0.99, 0.3, 2000, 8, "total", "bbox"),
    ({"shape": "rectangle", "min": [0, 0], "max": [12, 12]}, 1.0, 0.95, 0.3, 400, 3, "total", "bbox"),
]


def test_device_stream_is_the_numpy_stream():
    lo, hi = np.array([-3.0, 1.0, 0.5]), np.array([7.0, 2.5, 9.0])
    a = trial_points(42, 1000, 5000, lo, hi)
    b = trial_points_device(42, 1000, 5000, lo, hi, device="cpu")
    assert np.array_equal(a, b)
    assert np.all((a >= lo) & (a <= hi))


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]['shape']}-{c[6]}-{c[7]}-s{c[5]}")
def test_batched_fill_equals_one_at_a_time_loop(case):
    spec, r1, alpha, o_max, M, seed, counting, sampling = case
    region = make_region(spec)
    ref_pos, ref_rad, ref_rej = reference(region, r1, alpha, o_max, M, seed, counting, sampling)
    assert len(ref_rad) > 10
    # (batch, accepts): adaptive, the GPU's default cap, odd fixed sizes, one at a time, and
    # batches far larger than their accept cap (many candidates near each other); trials
    # evaluated in cell order (the CPU's default) and in stream order (the GPU's), by turns
    parallel = 0
    shapes = ((None, 512), (None, 16384), (None, 8), (37, 5), (1, 1), (64, 64), (4096, 300))
    for i, (batch, accepts) in enumerate(shapes):
        f = grf(region, r1, alpha, o_max, M, seed, rejection_count=counting, sampling=sampling, device="cpu",
                batch=batch, batch_accepts=accepts, cell_order=i % 2 == 0)
        assert f.n == len(ref_rad), (batch, f.n, len(ref_rad))
        assert np.array_equal(f.position, ref_pos)
        assert np.array_equal(f.radius, ref_rad)
        assert np.array_equal(f.rejections_before, ref_rej)  # the acceptance curve's data
        parallel += f.stats.parallel_batches
    assert parallel > 0  # the parallel path ran
    if counting == "total":
        assert f.stats.k_final == M


@pytest.mark.parametrize("case", [CASES[0], CASES[2], CASES[5], CASES[9]], ids=lambda c: f"{c[0]['shape']}-s{c[5]}")
def test_the_fills_tail_cut_short_of_the_stop_is_exact(case, monkeypatch):
    """The batches that end the fill short of the stop (cut to the rejections left, some
    ending with k exactly M) give the one-at-a-time loop's particles: at small M the cut
    only happens with the candidate threshold at 0."""
    fill_mod = importlib.import_module("grfsim.fill.grf")
    spec, r1, alpha, o_max, M, seed, counting, sampling = case
    region = make_region(spec)
    ref_pos, ref_rad, ref_rej = reference(region, r1, alpha, o_max, M, seed, counting, sampling)
    monkeypatch.setattr(fill_mod, "TAIL_CANDIDATES", 0)
    f = grf(region, r1, alpha, o_max, M, seed, rejection_count=counting, sampling=sampling, device="cpu")
    assert np.array_equal(f.position, ref_pos) and np.array_equal(f.rejections_before, ref_rej)
    assert f.stats.k_final == M


def test_thesis_figure3_parameters_small_M():
    region = make_region({"shape": "disk", "center": [0, 0], "radius": 20.0})
    ref_pos, ref_rad, _ = reference(region, 1.0, 0.999925, 0.285, 1000, 11)
    f = grf(region, 1.0, 0.999925, 0.285, 1000, 11, device="cpu")
    assert np.array_equal(f.position, ref_pos) and np.array_equal(f.radius, ref_rad)
    assert f.stats.rn_over_r1 == pytest.approx(0.999925 ** (f.n - 1))


@pytest.mark.parametrize("spec", [c[0] for c in CASES[::2]], ids=lambda s: s["shape"])
def test_overlap_bound_and_centres_in_region(spec):
    region = make_region(spec)
    o_max = 0.25
    f = grf(region, 1.0, 0.995, o_max, 2000, 9, device="cpu")
    assert np.all(region.contains(f.position))
    d = np.linalg.norm(f.position[:, None, :] - f.position[None, :, :], axis=-1)
    rs = f.radius[:, None] + f.radius[None, :]
    iu = np.triu_indices(f.n, 1)
    overlap = 1.0 - d[iu] / rs[iu]
    assert overlap.max() <= o_max + 1e-12


def test_radii_follow_alpha():
    r = radii_table(2.0, 0.5, 5)
    assert r.tolist() == [2.0, 1.0, 0.5, 0.25, 0.125]


def test_same_seed_same_body_different_seed_different_body():
    spec = {"shape": "disk", "center": [0, 0], "radius": 10.0}
    a = grf(spec, 1.0, 0.999, 0.2, 500, 5, device="cpu")
    b = grf(spec, 1.0, 0.999, 0.2, 500, 5, device="cpu")
    c = grf(spec, 1.0, 0.999, 0.2, 500, 6, device="cpu")
    assert np.array_equal(a.position, b.position)
    assert a.n != c.n or not np.array_equal(a.position, c.position)


def _rsa(dim, L, M, seed):
    """Coverage of RSA in a square (cube) of side L, counted over centres more than 2 r from
    the walls against the inner area (removes the wall effect).  Total rejection counting."""
    spec = {"shape": "rectangle", "min": [0, 0], "max": [L, L]} if dim == 2 else \
        {"shape": "box", "min": [0, 0, 0], "max": [L, L, L]}
    f = grf(spec, 1.0, 1.0, 0.0, M, seed, device="cpu")
    inner = np.all((f.position > 2.0) & (f.position < L - 2.0), axis=1)
    vol = np.pi if dim == 2 else 4 / 3 * np.pi
    return inner.sum() * vol / (L - 4.0) ** dim


def test_rsa_limit_2d():
    """alpha = 1, O_max = 0: random sequential addition of equal disks, whose jamming coverage
    is 0.547.  Feder's law: the shortfall falls as t^(-1/2), t = trials x disk area / box area.
    At M = 1e7 in a 100 x 100 box (t ~ 3100) it is ~0.003; with ~1700 inner disks the seed
    scatter is ~0.001 (seen over seeds 0-2: 0.5458-0.5478).  Allowance: -0.009 / +0.009."""
    phi_small = _rsa(2, 100.0, 100_000, 0)
    phi = _rsa(2, 100.0, 10_000_000, 0)
    assert phi_small < phi
    assert 0.538 < phi < 0.556, phi


def test_rsa_limit_3d():
    """Equal spheres: jamming coverage 0.384, approached as t^(-1/3) (slowly): at M = 8e6 in
    a 20^3 box (t ~ 4200) the shortfall is ~0.01, and ~400 inner spheres scatter by ~0.005
    (seeds 0-2: 0.372-0.382).  Allowance: -0.029 / +0.004."""
    phi_small = _rsa(3, 20.0, 100_000, 0)
    phi = _rsa(3, 20.0, 8_000_000, 0)
    assert phi_small < phi
    assert 0.355 < phi < 0.388, phi


@pytest.mark.parametrize("kw,field", [
    (dict(alpha=0.0), "fill.alpha"), (dict(alpha=1.5), "fill.alpha"), (dict(o_max=1.0), "fill.o_max"),
    (dict(o_max=-0.1), "fill.o_max"), (dict(r1=0.0), "fill.r1"), (dict(max_rejections=-1), "fill.max_rejections"),
    (dict(r1=20.0), "fill.region"),
])
def test_bad_fill_parameters(kw, field):
    args = dict(region={"shape": "disk", "center": [0, 0], "radius": 10.0}, r1=1.0, alpha=0.999, o_max=0.2,
                max_rejections=100)
    args.update(kw)
    with pytest.raises(InputError) as e:
        grf(**args, device="cpu")
    assert e.value.field == field


@pytest.mark.parametrize("verts,match", [
    ([[0, 0], [1, 1], [2, 2]], "no area"),
    ([[0, 0], [6, 0], [0, 4], [3, 6]], "self-intersecting"),
    ([[0, 0], [4, 0]], "at least 3"),
    ([[0, 0], [4, 0], [4, 0], [0, 4]], "repeated"),
])
def test_bad_polygons(verts, match):
    with pytest.raises(InputError, match=match):
        make_region({"shape": "polygon", "vertices": verts})


def test_close_pack_count_and_spacing():
    cp = close_pack({"shape": "disk", "center": [0, 0], "radius": 30.0}, count=2000)
    assert abs(cp.n - 2000) <= 0.02 * 2000
    r = cp.stats.radius
    d = np.linalg.norm(cp.position[:, None] - cp.position[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    assert np.allclose(d.min(axis=1), 2 * r)


def test_make_body_properties():
    f = grf({"shape": "disk", "center": [0, 0], "radius": 10.0}, 1.0, 0.99, 0.2, 200, 0, device="cpu")
    b = make_body(f, density=2.0, k_c=10.0, k_t=5.0)
    mid = f.n // 2
    m = 2.0 * np.pi * f.radius**2
    assert np.allclose(b.masses(), m)
    assert b.c_c == pytest.approx(2 * math.sqrt(10.0 * m[mid]))
    b2 = make_body(f, k_c=10.0, stiffness_law="proportional_to_mass")
    assert np.allclose(np.asarray(b2.k_c), 10.0 * f.radius**2 / f.radius.max() ** 2)
