"""Whether a body's tensor measures the body or a few particles in it (grfsim.linear.soft_spot):
the figures of a non-affine field, a sound lattice left alone, a planted crack found where it
is and flagged, and the quality gate's sentence."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from grfsim import quality
from grfsim.linear import lattices as L
from grfsim.linear.hessian import spring_system
from grfsim.linear.response import elastic_tensor, outer_layer, soft_spot_check
from grfsim.linear.soft_spot import SPOT_CHECK_SHARE, SPOT_FRACTION, least_normal_stiffness, soft_spot
from grfsim.linear.tensor import isotropy


def test_figures_of_an_even_and_of_a_concentrated_field():
    rng = np.random.default_rng(0)
    n = 1000
    x = rng.random((n, 2)) * 50
    free = np.ones(n, bool)
    free[:100] = False  # an outer layer: never part of the spot
    even = soft_spot(np.full(n, 2.0), free, x, affine=1.0)
    assert even.particles == round(SPOT_FRACTION * 900) == 9
    assert abs(even.share - 9 / 900) < 1e-12 and abs(even.participation - 1) < 1e-12 and not even.checked
    a = np.full(n, 1e-3)
    a[[500, 501, 502]] = 10.0
    x[[500, 501, 502]] = [[10, 10], [12, 10], [11, 13]]
    spot = soft_spot(a, free, x, affine=1.0)
    assert abs(spot.share - (30 + 6e-3) / (30 + 897e-3)) < 1e-12 and spot.checked
    assert abs(spot.participation - (30 + 897e-3) ** 2 / (900 * (300 + 897e-6))) < 1e-12
    # the spot's 9 particles: the three, and six of the even rest (the last six by a stable sort)
    top = np.r_[np.flatnonzero(free)[np.argsort(a[free], kind="stable")[-9:]]]
    assert set(top) >= {500, 501, 502}
    assert np.allclose(spot.centre, x[top].mean(axis=0))
    # a relaxation at the solver's rounding is no relaxation
    assert soft_spot(np.full(n, 1e-20) * (1 + rng.random(n)), free, x, affine=1.0).share == 0.0


def _lattice_tensor(k):
    x = L.hex_disk(12.0, 1.0)
    p = L.bonds(x, 1.0)
    s = spring_system(x, p, k(x, p))
    boundary, V = outer_layer(x, 1.0)
    solves = elastic_tensor(s, boundary, V)
    return isotropy(0.5 * (solves.C + solves.C.T))["spread"], soft_spot_check(s, boundary, V, solves)


def test_a_sound_lattice_has_no_spot_and_a_crack_is_found_and_flagged():
    """A hexagonal spring lattice relaxes affinely: nothing to check.  Cut it by a crack three
    bonds long (the bonds across it 1e-4 as stiff) off the centre: the crack raises the
    isotropy index to a few percent, its tip particles carry over SPOT_CHECK_SHARE of the
    non-affine displacement, and holding them affine takes the index back under half."""
    index, spot = _lattice_tensor(lambda x, p: np.ones(len(p)))
    assert index < 1e-9 and spot.share == 0.0 and not spot.checked and not spot.flagged

    def cracked(x, p):
        a, b = x[p[:, 0]], x[p[:, 1]]
        across = ((a[:, 1] - 0.4) * (b[:, 1] - 0.4) < 0) & (np.abs(0.5 * (a[:, 0] + b[:, 0]) - 5.0) < 1.5)
        return np.where(across, 1e-4, 1.0)

    index, spot = _lattice_tensor(cracked)
    assert index > 0.02
    assert spot.share > SPOT_CHECK_SHARE and spot.flagged
    assert spot.isotropy_index_held < 0.5 * index
    assert np.linalg.norm(np.asarray(spot.centre) - [5.0, 0.4]) < 1.5  # at the crack
    assert abs(spot.least_normal_stiffness - 1e-4) < 1e-12  # the cut bonds (k 1e-4 of the largest)


def test_least_normal_stiffness_of_the_pairs_at_a_spot():
    """n . K n of the pairs touching the spot: a pair on a band's descending edge (negative
    normal stiffness, tangential stiffness aside) is the least; pairs away from it do not count."""
    x = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [5.0, 5.0], [6.0, 5.0]])
    pi, pj = np.array([0, 1, 3]), np.array([1, 2, 4])
    blocks = np.array([np.diag([0.5, 9.0]), np.diag([9.0, -0.3]), np.diag([-7.0, 0.0])])
    assert least_normal_stiffness(pi, pj, blocks, x, np.array([1])) == -0.3  # pair 1-2 lies along y
    assert least_normal_stiffness(pi, pj, blocks, x, np.array([0])) == 0.5
    assert least_normal_stiffness(pi, pj, blocks, x, np.array([2, 3])) == -7.0


def test_the_gate_names_the_spot_and_both_indices():
    _, spot = _lattice_tensor(lambda x, p: np.where(np.abs(0.5 * (x[p[:, 0], 0] + x[p[:, 1], 0]) - 5) < 1.5,
                                                    np.where((x[p[:, 0], 1] - 0.4) * (x[p[:, 1], 1] - 0.4) < 0,
                                                             1e-4, 1.0), 1.0))
    linear = SimpleNamespace(tensor=SimpleNamespace(soft_spot=spot, isotropy_index=0.0412))
    w = quality.tensor_warning(linear)
    assert w.startswith("linear: ") and "4.12%" in w and f"{100 * spot.isotropy_index_held:.3g}%" in w
    assert "descending edge" not in w  # the crack's bonds are weak, not softening
    spot.least_normal_stiffness = -0.381
    assert "descending edge: normal stiffness -0.381 k_c" in quality.tensor_warning(linear)
    spot.flagged = False
    assert quality.tensor_warning(linear) is None
    assert quality.tensor_warning(SimpleNamespace(tensor=None)) is None and quality.tensor_warning(None) is None


def test_a_periodic_cell_is_checked_too():
    """The bulk tensor of a periodic hexagonal spring lattice relaxes affinely (nothing to
    check); cut by a crack three bonds long it is flagged, the spot at the crack, and
    holding it (no non-affine displacement) takes the index back under half."""
    from grfsim.linear.periodic import periodic_soft_spot, periodic_tensor
    x, cell = L.hex_cell(20, 24)
    p = L.periodic_bonds(x, cell, 1.0)
    a = x[p[:, 0]]
    d = cell.separation(x[p[:, 1]] - a)
    across = ((a[:, 1] - 10.2) * (a[:, 1] + d[:, 1] - 10.2) < 0) & (np.abs(a[:, 0] + 0.5 * d[:, 0] - 10.0) < 1.5)
    for k, cracked in ((np.ones(len(p)), False), (np.where(across, 1e-4, 1.0), True)):
        s = spring_system(x, p, k, cell=cell)
        out = periodic_tensor(s)
        spot = periodic_soft_spot(s, out)
        index = isotropy(0.5 * (out["C_raw"] + out["C_raw"].T))["spread"]
        if not cracked:
            assert index < 1e-9 and spot.share == 0.0 and not spot.flagged
            continue
        assert index > 0.02 and spot.flagged and spot.isotropy_index_held < 0.5 * index
        assert np.linalg.norm(np.asarray(spot.centre) - [10.0, 10.2]) < 1.5
        assert abs(spot.least_normal_stiffness - 1e-4) < 1e-12
