"""The Hertz contact law (SPEC section 11, grfsim.laws.hertz) against theory: an undamped
head-on impact of two unlike spheres (contact time and peak overlap), the restitution of a
damped one, the Hessian against central differences of the engine's forces, a compressed
hexagonal lattice's stiffness against k = 2 E* sqrt(R* delta), and a Hertz scene through
every stage in 2D and 3D.  Kernels: float64 on the CPU, few specs."""
import math

import numpy as np
import pytest

import grfsim
from grfsim import InputError, laws
from grfsim.engine import Simulation
from grfsim.laws.hertz import alpha_for, restitution_of

R1, R2 = 0.5, 0.8
E12, NU12 = np.array([1.0e4, 2.5e4]), np.array([0.3, 0.2])


def _pair_constants(dim=3):
    vol = (lambda r: 4.0 / 3.0 * math.pi * r**3) if dim == 3 else (lambda r: math.pi * r**2)
    m1, m2 = vol(R1), vol(R2)
    Es = 1.0 / float(np.sum((1.0 - NU12**2) / E12))
    return m1, m2, Es, R1 * R2 / (R1 + R2), m1 * m2 / (m1 + m2)


def _impact(restitution: float, peak: float = 0.02):
    """Two unlike spheres head on (3D, float64, the default step) at the speed whose peak
    overlap is ``peak`` D0 by theory: (contact time, peak overlap, measured e, theory's
    contact time and peak overlap).  The gap is read every step; contact start and end by
    linear interpolation of its zero crossings, the peak by a parabola through the three
    deepest samples."""
    m1, m2, Es, Rs, mu = _pair_constants()
    v = math.sqrt(peak**2.5 * 16.0 * Es * math.sqrt(Rs) / (15.0 * mu))
    x = np.zeros((2, 3))
    x[1, 0] = R1 + R2 + 0.001
    vel = np.zeros((2, 3))
    vel[0, 0], vel[1, 0] = v * m2 / (m1 + m2), -v * m1 / (m1 + m2)
    body = grfsim.Body(position=x, velocity=vel, radius=np.array([R1, R2]), mass=np.array([m1, m2]), law="hertz",
                       youngs_modulus=E12, poisson_ratio=NU12, restitution=restitution)
    sim = Simulation(body, device="cpu", precision="float64")
    t, g, vr = [], [], []
    for _ in range(2000):
        p, u = sim.positions(), sim.velocities()
        t.append(sim.time)
        g.append(float(np.linalg.norm(p[1] - p[0])) - (R1 + R2))
        vr.append(float(u[1, 0] - u[0, 0]))
        if len(g) > 5 and g[-1] > 0.001 and min(g) < 0:
            break
        sim.step(1)
    t, g = np.array(t), np.array(g)
    inside = np.flatnonzero(g < 0)
    a, b = inside[0], inside[-1]
    t0 = t[a - 1] + (t[a] - t[a - 1]) * g[a - 1] / (g[a - 1] - g[a])
    t1 = t[b] + (t[b + 1] - t[b]) * g[b] / (g[b] - g[b + 1])
    k = int(np.argmin(g))
    y0, y1, y2 = -g[k - 1], -g[k], -g[k + 1]
    deepest = y1 + (y0 - y2) ** 2 / (8.0 * (2.0 * y1 - y0 - y2))
    T_theory = 2.868 * (mu**2 / (Rs * Es**2 * v)) ** 0.2
    d_theory = (15.0 * mu * v**2 / (16.0 * Es * math.sqrt(Rs))) ** 0.4
    return t1 - t0, deepest, vr[-1] / -vr[0], T_theory, d_theory


def test_an_unknown_law_and_bad_hertz_fields_are_refused_naming_the_field():
    with pytest.raises(InputError) as e:
        laws.get("hooke")
    assert e.value.field == "material.law" and "'banded'" in str(e.value) and "'hertz'" in str(e.value)
    x = np.array([[0.0, 0.0], [1.0, 0.0]])
    with pytest.raises(InputError) as e:
        grfsim.Body(position=x, radius=0.5, mass=1.0, k_c=1.0, law="hooke")
    assert e.value.field == "law"
    for field, value, limit in (("poisson_ratio", 0.5, "< 0.5"), ("youngs_modulus", 0.0, "> 0"),
                                ("restitution", 1.5, "<= 1")):
        kw = {"youngs_modulus": 1.0e4, field: value}
        with pytest.raises(InputError) as e:
            grfsim.Body(position=x, radius=0.5, mass=1.0, law="hertz", **kw)
        assert e.value.field == field and limit in str(e.value)
    doc = {"dimension": 2, "fill": {"method": "grf", "region": {"shape": "disk", "radius": 3.0}}}
    for material, field, words in (({"law": "hooke"}, "material.law", "'hertz'"),
                                   ({"law": "hertz"}, "material", "youngs_modulus must be given"),
                                   ({"youngs_modulus": 1.0e4}, "material", "read only by law = 'hertz'")):
        with pytest.raises(InputError) as e:
            grfsim.Scene.from_dict({**doc, "material": material})
        assert e.value.field == field and words in str(e.value), str(e.value)


def test_alpha_gives_the_requested_restitution_in_the_impact_equation():
    for e in (0.3, 0.7, 0.95):
        assert restitution_of(alpha_for(e)) == pytest.approx(e, abs=1e-8)
    assert alpha_for(1.0) == 0.0


def test_undamped_head_on_impact_of_unlike_spheres_follows_hertz_theory():
    T, deepest, e, T_theory, d_theory = _impact(1.0)
    assert T == pytest.approx(T_theory, rel=0.01)  # measured: -7e-4
    assert deepest == pytest.approx(d_theory, rel=0.01)  # measured: -3e-4
    assert e == pytest.approx(1.0, abs=2e-3)  # RK2 keeps the energy of one impact to 1e-4 here


def test_damped_impact_restitution_is_the_requested_one():
    T, deepest, e, T_theory, _ = _impact(0.7)
    assert e == pytest.approx(0.7, abs=0.01)  # measured: 0.698
    assert deepest < 0.02 and T > T_theory  # the dashpot shortens the overlap, lengthens the contact


def _hertz_body(x, r, cell=None):
    return grfsim.Body(position=x, radius=r, mass=1.0, law="hertz", youngs_modulus=np.linspace(1.0e4, 2.0e4, len(x)),
                       poisson_ratio=0.3, cell=cell)


def test_hessian_is_the_derivative_of_the_engine_forces():
    from grfsim.linear import banded_system
    from grfsim.linear.lattices import hex_patch

    x = hex_patch(1, 0.96) + 0.01 * np.random.default_rng(3).standard_normal((7, 2))
    r = np.linspace(0.49, 0.51, 7)

    def forces(p):
        return Simulation(_hertz_body(p, r), device="cpu", precision="float64").forces(elastic=True)

    s = banded_system(_hertz_body(x, r))
    n, dim = x.shape
    H = np.zeros((n * dim, n * dim))
    for i, j, K in zip(s.pi.numpy(), s.pj.numpy(), s.blocks.numpy()):
        for a, b, sign in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
            H[a * dim:(a + 1) * dim, b * dim:(b + 1) * dim] += sign * K
    F0 = forces(x)
    assert s.n_pairs == 12 and np.abs(s.force.numpy() - F0).max() < 1e-10 * np.abs(F0).max()
    h = 1e-6
    FD = np.zeros_like(H)
    for k in range(n * dim):
        xp, xm = x.copy(), x.copy()
        xp.flat[k] += h
        xm.flat[k] -= h
        FD[:, k] = -(forces(xp) - forces(xm)).ravel() / (2.0 * h)
    assert np.abs(H - FD).max() < 1e-6 * np.abs(H).max()  # measured: 3e-8


def test_compressed_hex_lattice_stiffness_is_two_e_star_sqrt_r_star_delta():
    """A periodic hexagonal lattice at spacing a < 2r (overlap delta = 2r - a) under isotropic
    strain: sigma = (3 / 2A) f a I per particle area A = sqrt(3)/2 a^2, f = -F the pair force,
    so d sigma_xx / d eps = C11 + C12 = (3 / 2A)(k a^2 + F a) with k = 2 E* sqrt(R* delta)."""
    from grfsim.linear.lattices import hex_cell
    from grfsim.linear.periodic import bulk_tensor, pressure

    a, r, E, nu = 0.98, 0.5, 1.0e4, 0.25
    x, cell = hex_cell(4, 4, a)
    body = grfsim.Body(position=x, radius=r, mass=1.0, law="hertz", youngs_modulus=E, poisson_ratio=nu, cell=cell)
    T = bulk_tensor(body, balance_tol=1e-6)
    C = np.asarray(T.C)
    Es, Rs, delta = 0.5 * E / (1.0 - nu**2), r / 2.0, 2.0 * r - a
    k = 2.0 * Es * math.sqrt(Rs * delta)
    F = 4.0 / 3.0 * Es * math.sqrt(Rs) * delta**1.5
    A = math.sqrt(3.0) / 2.0 * a * a
    # (measured: 4e-10 and 3e-8; delta = 0.02 is a small difference of the lattice's lengths)
    assert C[0, 0] + C[0, 1] == pytest.approx(1.5 / A * (k * a * a + F * a), rel=1e-6)
    assert pressure(T.stress) == pytest.approx(1.5 * F * a / A, rel=1e-6)
    assert C[0, 0] - C[0, 1] == pytest.approx(2.0 * C[2, 2], rel=1e-6)  # a hexagonal lattice is isotropic


def _compressed_cell(dim: int):
    """A periodic close pack compressed to 0.98 of its spacing (overlaps 0.02 D0): a Hertz
    body has no attraction, so a free body would fly apart; the cell holds it in compression."""
    from grfsim.cell import Cell
    from grfsim.fill.close_pack_periodic import lattice_points, periods

    r = 0.5
    nodes = (12, 14) if dim == 2 else (5, 4, 6)
    L = periods(r, dim) * np.array(nodes) * 0.98
    return lattice_points(np.zeros(dim), r, nodes) * 0.98, Cell((0.0,) * dim, tuple(L)), r


def test_specimens_side_by_side_keep_the_law():
    from grfsim.engine.ensemble import concat

    x, cell, r = _compressed_cell(2)
    a = grfsim.Body(position=x[:5], radius=r, mass=1.0, law="hertz", youngs_modulus=1.0e4, restitution=0.5)
    b = grfsim.Body(position=x[5:9], radius=r, mass=1.0, law="hertz", youngs_modulus=2.0e4, restitution=0.5)
    both = concat([a, b])
    assert both.law == "hertz" and both.restitution == 0.5 and np.allclose(both.youngs_modulus, [1e4] * 5 + [2e4] * 4)
    with pytest.raises(InputError) as e:
        concat([a, grfsim.Body(position=x[5:9], radius=r, mass=1.0, k_c=1.0)])
    assert e.value.field == "bodies"


@pytest.mark.filterwarnings("error::RuntimeWarning")  # (a banded dashpot bound taken on a Hertz body warns)
@pytest.mark.parametrize("dim", [2, 3])
def test_a_hertz_scene_runs_every_stage(dim, tmp_path):
    """cure (FIRE), cut, the linear stage (the bulk tensor) and the test; the job's HDF5 body
    keeps its law.  (A cut specimen, free, relaxes to zero overlap when it settles: its linear
    stiffness is 0, so the linear stage's specimens are left out.)"""
    from grfsim.results import load_body

    x, cell, r = _compressed_cell(dim)
    m = math.pi * r * r if dim == 2 else 4.0 / 3.0 * math.pi * r**3
    mat = {"law": "hertz", "youngs_modulus": 1.0e4, "poisson_ratio": 0.3, "restitution": 0.5}
    body = grfsim.Body(position=x, radius=r, mass=m, cell=cell, **mat)
    w, h = float(cell.lengths[0]) * 0.5, float(cell.lengths[1]) * 0.8
    scene = {"dimension": dim, "device": "cpu", "seed": 1, "fill": {"method": "body", "path": "given.h5"},
             "material": mat, "cure": {"method": "fire", "max_steps": 5000},
             "cut": {"angles": [0], "width": w, "height": h, **({"depth": w} if dim == 3 else {})},
             "linear": {"specimens": False}, "test": {"strain": 0.05, "samples": 10}}
    res = grfsim.run(scene, body=body)
    assert res.cure.cured and res.body.law == "hertz" and res.specimens[0].law == "hertz"
    t = res.linear.tensor
    assert t.periodic and t.bulk > 0 and t.shear > 0
    assert np.max(res.test.specimens[0].stress) > 0
    res.write(tmp_path / "job.h5")
    b = load_body(tmp_path / "job.h5")
    assert b.law == "hertz" and b.youngs_modulus == 1.0e4 and b.restitution == 0.5


def test_the_estimate_takes_the_step_from_the_hertz_law():
    """The work estimate's stand-in body is a Hertz body: its test step is the stiffness
    rule's 2 pi / 50 (omega0 built on k(delta_ref); no band slope, no c_c dashpot), and a
    damped one's dashpot bound alpha(e) dt stays under 1."""
    from grfsim.estimate import estimate
    from grfsim.scene import Scene

    for e in (1.0, 0.3):
        s = Scene.from_dict({"dimension": 2, "device": "cpu",
                             "material": {"law": "hertz", "youngs_modulus": 1.0e4, "restitution": e},
                             "fill": {"method": "close_pack", "region": {"shape": "disk", "radius": 8.0}, "radius": 0.5},
                             "cut": {"angles": [0], "width": 4.0, "height": 8.0}, "test": {"strain": 0.01, "samples": 10}})
        est = estimate(s)
        assert est.dt == (pytest.approx(2.0 * math.pi / 50.0), "stiffness")
        assert 0 < est.steps["test"] < math.inf


def test_the_contact_count_asks_the_law():
    """grfsim.contacts (the fabric tensors' contacts) takes its rule from the law: a periodic
    hexagonal lattice 1% of D0 apart is in contact by the banded rule (a gap under one band
    width, 2% of D0 at beta D0 = 50), not by the Hertz one (an overlap); 2% compressed, both."""
    from grfsim.contacts import contacts_per_particle
    from grfsim.linear.lattices import hex_cell

    for a, hertz, banded in ((1.01, 0.0, 6.0), (0.98, 6.0, 6.0)):
        x, cell = hex_cell(6, 6, a)
        h = grfsim.Body(position=x, radius=0.5, mass=1.0, law="hertz", youngs_modulus=1e4, poisson_ratio=0.25, cell=cell)
        b = grfsim.Body(position=x, radius=0.5, mass=1.0, k_c=1.0, k_t=1.0, cell=cell)
        assert (contacts_per_particle(h), contacts_per_particle(b)) == (hertz, banded)
