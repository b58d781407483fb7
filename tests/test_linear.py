"""Linear response (grfsim.linear): the Hessian against the engine's own forces, and the
solver, specimen stiffness and elastic tensor against lattices of known elastic constants."""
import math

import numpy as np
import pytest

import grfsim
from grfsim.fill import grf, make_body
from grfsim.linear import (NotAtBalance, assemble, banded_system, elastic_tensor, linear_isotropic_deviation,
                           linear_response, outer_layer, specimen_stiffness, spring_system)
from grfsim.linear import lattices as L
from grfsim.linear.hessian import vec_type
from grfsim.scene import Cure, Cut


@pytest.fixture(scope="module")
def fill_body():
    """A GRF body straight from its fill (overlaps up to O_max): ~200 particles."""
    f = grf({"shape": "disk", "center": [0.0, 0.0], "radius": 11.0}, 1.0, 0.9975, 0.285, 2000, 0, device="cpu")
    return make_body(f)


@pytest.fixture(scope="module")
def cured_body(fill_body):
    body, info = grfsim.cure(fill_body, Cure(), device="cpu", precision="float64")
    assert info.cured
    return body


def engine_forces(body, x):
    return grfsim.Simulation(body.with_state(x, np.zeros_like(x)), device="cpu", precision="float64").forces()


def test_pair_forces_are_the_engines(fill_body):
    """phi' summed over the pair list is the engine's force on every particle, to rounding:
    same pairs, series rule, edges and cut-off."""
    mine = banded_system(fill_body).force.numpy()
    theirs = engine_forces(fill_body, fill_body.position)
    assert np.abs(mine - theirs).max() <= 1e-12 * np.abs(theirs).max()


@pytest.mark.parametrize("state", ["fill", "cured"])
def test_hessian_is_the_derivative_of_the_engines_force(state, fill_body, cured_body):
    """H v (the assembled BSR matrix) against -(F(x + h v) - F(x - h v)) / 2h of the engine's
    float64 forces.  Error model, h in D0: truncation ~ h^2 |phi'''| / 6 ~ (h beta)^2 / 6
    relative (the erf edges vary on 1 / beta), rounding ~ eps |x| / h (positions of |x| ~ 10 D0
    carry 2e-15 D0).  At h = 1e-6 D0, beta = 50: both ~1e-9 (measured: 4.2e-9 on the fill,
    4.9e-10 cured); h = 1e-5 gives 4.2e-7 and 4.4e-8, the h^2 of truncation.  Tolerance 2e-8."""
    import warp as wp
    import warp.sparse as wsp

    body = fill_body if state == "fill" else cured_body
    s = banded_system(body)
    v = np.random.default_rng(3).standard_normal(body.position.shape)
    y = wp.zeros(body.n, dtype=vec_type(2))
    wsp.bsr_mv(assemble(s), wp.array(v, dtype=vec_type(2)), y)
    Hv = y.numpy()
    h = 1e-6 * 2 * float(np.min(body.radius))
    x = body.position
    fd = -(engine_forces(body, x + h * v) - engine_forces(body, x - h * v)) / (2 * h)
    err = np.abs(fd - Hv).max() / np.abs(Hv).max()
    assert err < 2e-8, err
    # and the check can fail: the transverse term phi'/D matters at a fill's overlaps
    if state == "fill":
        assert np.abs(Hv).max() > 0


def test_hessian_3d():
    """The same in 3D, on overlapping random spheres (the material of test_engine's 3D
    float64 body, so the engine's kernels are shared): pair forces to rounding, H v to the
    central differences' 2e-8."""
    import warp as wp
    import warp.sparse as wsp

    from conftest import random_body_arrays

    x, r = random_body_arrays(150, dim=3, seed=4, packing=0.6)
    body = grfsim.Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5, beta=50.0)
    s = banded_system(body)
    F = engine_forces(body, x)
    assert np.abs(s.force.numpy() - F).max() <= 1e-12 * np.abs(F).max()
    v = np.random.default_rng(5).standard_normal(x.shape)
    y = wp.zeros(body.n, dtype=vec_type(3))
    wsp.bsr_mv(assemble(s), wp.array(v, dtype=vec_type(3)), y)
    h = 1e-6 * 2 * float(np.min(r))
    fd = -(engine_forces(body, x + h * v) - engine_forces(body, x - h * v)) / (2 * h)
    assert np.abs(fd - y.numpy()).max() < 2e-8 * np.abs(y.numpy()).max()


def test_a_body_off_balance_is_refused(fill_body, cured_body):
    """Straight from the fill the overlaps push at ~0.1 k_c D0: refused, with the residual
    and the tolerance named; the cured body passes."""
    with pytest.raises(NotAtBalance) as e:
        linear_response(fill_body)
    msg = str(e.value)
    assert "balance_tol" in msg and "k_c D0" in msg and e.value.residual > 1e-2 > e.value.tolerance
    t = linear_response(cured_body)
    assert t.balance < 1e-4 and np.all(np.isfinite(t.C))


def test_hexagonal_lattice_is_isotropic():
    """Touching equal disks on a hexagonal lattice (every contact at g = 0, pair stiffness
    k = phi''(2r)): C isotropic, nu = 1/3, E = 2k/sqrt(3) for the infinite lattice.  Affine
    displacement is exact for a lattice (every free particle is a centre of inversion), so
    the patch's C is its bonds' virial over its hull, C_inf * N_b A_cell / (3 V): a disk of
    the lattice has its bonds equally in the three directions.  Tolerance: CG's 1e-10."""
    body = L.hex_body(10.0, 0.5, k_c=1.0, k_t=0.5)
    k = L.contact_stiffness(body)
    t = linear_response(body)
    assert t.balance < 1e-13
    assert t.isotropy_index < 1e-9 and t.distance_to_isotropic < 1e-9
    assert np.all(np.abs(t.nu - 1 / 3) < 1e-9)
    n_bonds = len(L.bonds(body.position, 1.0))
    finite = n_bonds * (math.sqrt(3) / 2) / (3 * t.volume)
    assert abs(t.E.mean() / (2 * k / math.sqrt(3) * finite) - 1) < 1e-9
    assert abs(finite - 0.99710) < 1e-5  # the disk's boundary: 0.3% at 367 particles (docs/linear_response.md)


def test_square_lattice_springs():
    """Square lattice (spacing a), nearest springs k1 and diagonal k2, as a plain spring
    network: C12 = C66 = k2, C11 = C22 = k1 + k2 for the infinite lattice; the m x m patch
    has m (m - 1) nearest bonds per axis over its hull (m - 1)^2 a^2, so C11 = k1 m / (m - 1) + k2."""
    m, a, k1, k2 = 13, 0.7, 3.0, 1.25
    x = L.square_patch(m, a)
    near, diag = L.bonds(x, a), L.bonds(x, a * math.sqrt(2))
    s = spring_system(x, np.vstack([near, diag]), np.r_[np.full(len(near), k1), np.full(len(diag), k2)])
    boundary, V = outer_layer(x, 0.5 * a)
    C, its, res = elastic_tensor(s, boundary, V)[:3]
    assert abs(V - ((m - 1) * a) ** 2) < 1e-9
    expect = np.array([[k1 * m / (m - 1) + k2, k2, 0], [k2, k1 * m / (m - 1) + k2, 0], [0, 0, k2]])
    assert np.abs(C - expect).max() < 1e-9 * k1


def test_fcc_lattice_springs_3d():
    """Face-centred cubic, nearest springs k (cube edge c): C11 = 2k/c, C12 = C44 = k/c for the
    infinite lattice.  The cube patch: cubic symmetry (C11 = C22 = C33, C44 = C55 = C66),
    the Cauchy relation C12 = C44 of central forces, and C equal to the bond sum
    (1/V) sum k L^2 n n n n computed here independently."""
    c, k, m = 1.0, 2.0, 4
    g = np.stack(np.meshgrid(*[np.arange(m + 1)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    x = (g[:, None, :] + basis[None]).reshape(-1, 3) * c
    x = x[np.all(x <= m * c + 1e-9, axis=1)]
    p = L.bonds(x, c / math.sqrt(2))
    s = spring_system(x, p, k)
    boundary, V = outer_layer(x, 0.6 * c)
    C, its, res = elastic_tensor(s, boundary, V)[:3]
    d = x[p[:, 1]] - x[p[:, 0]]
    ln = np.linalg.norm(d, axis=1)
    nn = d / ln[:, None]
    idx = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
    born = np.array([[np.sum(k * ln**2 * nn[:, i] * nn[:, j] * nn[:, q] * nn[:, r]) for q, r in idx]
                     for i, j in idx]) / V
    assert np.abs(C - born).max() < 1e-9 * k / c
    assert abs(C[0, 0] - C[1, 1]) < 1e-9 and abs(C[0, 0] - C[2, 2]) < 1e-9
    assert abs(C[0, 1] - C[3, 3]) < 1e-9 and abs(C[3, 3] - C[5, 5]) < 1e-9
    assert abs(C[0, 0] / C[0, 1] - 2) < 0.35  # -> 2 as the patch grows (surface bonds)


def _chain(n, k_c=1.0, k_t=0.5):
    x = np.column_stack([np.zeros(n), np.arange(n, dtype=float)])
    return grfsim.Body(position=x, radius=0.5, mass=1.0, k_c=k_c, k_t=k_t, beta=50.0)


def test_chain_between_platens():
    """A column of n touching disks (diameter 1): glued ends hold one disk each, the n - 1
    bonds in series give S = n k / (n - 1) (stress = force / width 1, strain = closure /
    height n); the dynamic test's walls add a spring k_c at each end: S = n / ((n - 1) / k +
    2 / k_c).  Exact, to CG's tolerance."""
    n = 9
    body = _chain(n, k_c=1.5)
    k = L.contact_stiffness(body)
    g = specimen_stiffness(body, platen="glued")
    assert (g.bottom, g.top, g.width, g.height) == (1, 1, 1.0, float(n))
    assert abs(g.stiffness / (n * k / (n - 1)) - 1) < 1e-9
    w = specimen_stiffness(body, platen="wall_springs")
    assert abs(w.stiffness / (n / ((n - 1) / k + 2 / 1.5)) - 1) < 1e-9
    assert abs(w.platen_force[0] + w.platen_force[1]) < 1e-9 * abs(w.platen_force[0])


def _angle_spread(width, radius):
    body = L.hex_body(radius, 0.5)
    specs = grfsim.cut(body, Cut(angles=[float(a) for a in range(0, 91, 5)], width=width, height=2 * width))
    return {s.meta["angle"]: specimen_stiffness(s).stiffness for s in specs}


def test_hexagonal_specimens_at_every_angle():
    """Specimens of the hexagonal body cut at 0, 5, ..., 90 degrees (width W, height 2W,
    incommensurate with the lattice so that no centre sits on a cut edge):
    - the lattice's symmetries map some angles onto others (mirror at 30, rotation by 60):
      those pairs agree to rounding and CG's tolerance (1e-9);
    - the rest differ only through the specimen's discrete boundary: its width and height
      are defined to about half a spacing a at each of its four sides, so the spread
      (max - min) / mean is bounded by a/W + a/H = 1.5 a/W, and it halves as W doubles
      (measured: 1.31 a/W at W = 12.3a, 1.21 a/W at 24.3a)."""
    small = _angle_spread(12.3, 20.0)
    large = _angle_spread(24.3, 30.0)
    for S in (small, large):
        for a, b in [(0, 60), (30, 90), (5, 55), (5, 65), (10, 50), (10, 70), (15, 45), (15, 75), (20, 40),
                     (20, 80), (25, 35), (25, 85)]:
            assert abs(S[a] / S[b] - 1) < 1e-9, (a, b)
    spread = {}
    for W, S in ((12.3, small), (24.3, large)):
        v = np.array(list(S.values()))
        spread[W] = (v.max() - v.min()) / v.mean()
        assert spread[W] < 1.5 / W, (W, spread[W])
    assert spread[24.3] < 0.6 * spread[12.3]
    dev = linear_isotropic_deviation(large)
    assert max(dev.values()) < 100 * 1.5 / 24.3


def test_close_pack_pairs_agree_to_rounding():
    """The CP body (grfsim.fill.close_pack, make_body's material): its specimens at 0 and 60
    degrees, and at 30 and 90, are images of each other under the lattice's rotation by 60
    degrees, so their linear stiffnesses agree to rounding (measured: 7e-15, 2e-14)."""
    from grfsim.fill import close_pack

    body = make_body(close_pack({"shape": "disk", "center": [0.0, 0.0], "radius": 20.0}, radius=0.5))
    specs = grfsim.cut(body, Cut(angles=[0.0, 30.0, 60.0, 90.0], width=12.3, height=24.6))
    S = {s.meta["angle"]: specimen_stiffness(s).stiffness for s in specs}
    assert abs(S[0.0] / S[60.0] - 1) < 1e-11 and abs(S[30.0] / S[90.0] - 1) < 1e-11
    assert abs(S[0.0] / S[30.0] - 1) > 1e-3  # the two families differ (the cut's boundary)


def test_linear_isotropic_deviation():
    """Eq. 14 on lines sigma = S eps: each sample gives the same 2|S_r - S_av| / (S_r + S_av)."""
    d = linear_isotropic_deviation({0: 1.0, 30: 2.0, 60: 3.0})
    assert d[30] == 0.0 and abs(d[0] - 200 * 1 / 3) < 1e-12 and abs(d[60] - 200 * 1 / 5) < 1e-12
    with pytest.raises(grfsim.InputError):
        linear_isotropic_deviation({0: 1.0, 30: -1.0})


def test_the_three_solvers_agree():
    """The Warp CG (the GPU path), SciPy's and the host one give the same stiffness."""
    body = L.hex_body(4.2, 0.5)
    spec = grfsim.cut(body, Cut(angles=[5.0], width=3.3, height=6.6))[0]
    a, b, c = (specimen_stiffness(spec, method=m) for m in ("warp", "scipy", "host"))
    assert abs(a.stiffness / c.stiffness - 1) < 1e-8 and abs(b.stiffness / c.stiffness - 1) < 1e-8
    assert max(a.residual, b.residual, c.residual) < 1e-9 and c.iterations > 5


def test_inputs_are_checked():
    body = _chain(5)
    with pytest.raises(grfsim.InputError, match="platen"):
        specimen_stiffness(body, platen="soft")
    with pytest.raises(grfsim.InputError, match="layer"):
        specimen_stiffness(body, layer=10.0)
    with pytest.raises(grfsim.InputError, match="balance_tol"):
        specimen_stiffness(body, balance_tol=-1.0)
    with pytest.raises(grfsim.InputError, match="position"):
        linear_response(body)  # a line of particles has no area
    with pytest.raises(grfsim.InputError, match="method"):
        specimen_stiffness(body, method="lu")
