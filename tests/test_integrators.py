"""Velocity Verlet and FIRE beside RK2 (CPU): each against theory."""
import math

import numpy as np
import pytest

from grfsim import Body, BandedForce, Simulation, stages
from grfsim.engine import network_frequency
from grfsim.scene import Cure
from conftest import random_body_arrays


def pair_body(D, v_rel=0.0, *, k_c=2.0, k_t=0.0, c_c=0.0, beta=4000.0, ratio=1.0):
    x = np.zeros((2, 2))
    x[1, 0] = D
    v = np.zeros((2, 2))
    v[0, 0], v[1, 0] = 0.5 * v_rel, -0.5 * v_rel
    return Body(position=x, velocity=v, radius=0.5, mass=1.0, k_c=k_c, k_t=k_t, c_c=c_c, c_t=0.0, beta=beta,
                attraction_ratio=ratio)


@pytest.mark.parametrize("spp", [10, 50])
def test_velocity_verlet_conserves_its_shadow_energy(spp):
    """Undamped, one linear spring about contact (k_t = k_c, as in the RK2 amplification
    test): velocity Verlet conserves E~ = mu v^2 / 2 + k g^2 (1 - (w h)^2 / 4) / 2 exactly (a
    symplectic map's invariant of the linear oscillator), so the energy stays within
    (w h)^2 / 4 of its start over any number of periods, where RK2's grows as
    (1 + (w h)^4 / 4) per step."""
    k, mu = 1.0, 0.5
    sim = Simulation(pair_body(1.1, k_c=2.0, k_t=2.0, ratio=2.0), device="cpu", precision="float64",
                     steps_per_period=spp, method="velocity_verlet")
    wh = 2 * math.pi / spp

    def energies():
        x, v = sim.positions(), sim.velocities()
        g, vr = x[1, 0] - x[0, 0] - 1.0, v[1, 0] - v[0, 0]
        return 0.5 * mu * vr**2 + 0.5 * k * g**2, 0.5 * mu * vr**2 + 0.5 * k * g**2 * (1 - wh**2 / 4)

    E0, S0 = energies()
    worst = 0.0
    for _ in range(200):  # 200 x 10 periods
        sim.step(10 * spp)
        E, S = energies()
        assert S / S0 == pytest.approx(1.0, abs=1e-10)
        worst = max(worst, abs(E / E0 - 1))
    assert worst <= wh**2 / 4 * (1 + 1e-6)


def test_velocity_verlet_collision_matches_the_damped_oscillator():
    """The head-on collision of tests/test_engine.py with velocity Verlet (the dashpot sees
    the half-step velocity): contact time and restitution of the damped oscillator, to 0.5%
    at 200 steps per period."""
    zeta, k, mu, v0 = 0.1, 1.0, 0.5, 0.05
    c = 2 * zeta * math.sqrt(k * mu)
    sim = Simulation(pair_body(1.01, v_rel=v0, c_c=2 * c), device="cpu", precision="float64",
                     steps_per_period=200, method="velocity_verlet")
    t, g, vr = [0.0], [0.01], [-v0]
    for _ in range(400):
        sim.step(1)
        x, v = sim.positions(), sim.velocities()
        t.append(sim.time)
        g.append(x[1, 0] - x[0, 0] - 1.0)
        vr.append(v[1, 0] - v[0, 0])
    t, g = np.array(t), np.array(g)
    inside = np.where(g < 0)[0]
    i0, i1 = inside[0], inside[-1]
    t_in = t[i0 - 1] + (t[i0] - t[i0 - 1]) * g[i0 - 1] / (g[i0 - 1] - g[i0])
    t_out = t[i1] + (t[i1 + 1] - t[i1]) * (-g[i1]) / (g[i1 + 1] - g[i1])
    wd = math.sqrt(k / mu) * math.sqrt(1 - zeta**2)
    e = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert abs((t_out - t_in) / (math.pi / wd) - 1) < 5e-3
    assert abs(vr[-1] / v0 / e - 1) < 5e-3


def test_velocity_verlet_keeps_momentum_and_its_accelerations_through_rebuilds():
    """A free damped body: momentum conserved to rounding, and the accelerations carried from
    step to step follow the re-sorted state (a stale one would break the conservation)."""
    x, r = random_body_arrays(400, seed=3, packing=0.75)
    v = np.random.default_rng(3).normal(0, 0.05, x.shape)
    body = Body(position=x, velocity=v, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5,
                beta=50.0)
    sim = Simulation(body, device="cpu", precision="float64", method="velocity_verlet")
    p0 = np.array(sim.diagnostics().momentum)
    ds = sim.run(4000, sample_every=1000)
    scale = float(np.sum(np.pi * r**2 * np.linalg.norm(v, axis=1)))
    assert sim.rebuilds > 2
    assert max(np.linalg.norm(np.array(d.momentum) - p0) for d in ds) < 1e-11 * scale


def test_fire_step_stays_within_the_networks_stability_bound():
    x, r = random_body_arrays(300, seed=5, packing=0.8)
    body = Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, beta=50.0)
    sim = Simulation(body, device="cpu", precision="float64", method="fire")
    w = network_frequency(body, sim.units, sim.force)
    assert sim.integrator.dt_max <= 0.9 * 2.0 / w + 1e-15
    assert sim.integrator.dt_max <= 10 * 2 * math.pi / 50 + 1e-15


def test_fire_cure_reaches_force_balance():
    """FIRE brings an overlapping body to force balance: the largest force on a particle,
    evaluated afresh on the body it returns (float64, undamped), is under the tolerance."""
    x, r = random_body_arrays(300, seed=5, packing=0.8)
    body = Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.0, c_t=0.0, beta=50.0)
    spec = Cure(method="fire", force_tolerance=1e-7, ke_tolerance=1e-14, max_steps=20_000, check_every=100)
    out, res = stages.cure(body, spec, device="cpu", precision="float64")
    assert res.cured and res.reason == "tolerance" and res.method == "fire"
    check = Simulation(out, force=BandedForce.bilinear().without_damping(), device="cpu", precision="float64")
    fmax = float(np.max(np.linalg.norm(check.forces(), axis=1))) / (62.8 * check.units.D0)
    assert fmax < 1e-7 and res.max_force == pytest.approx(fmax, rel=1e-6, abs=1e-12)
    assert res.history[-1]["max_force"] < 1e-7


def test_velocity_verlet_chain_stress_matches_its_springs():
    """The sharp-band chain of tests/test_pipeline.py compressed with velocity Verlet: the
    stress is k eps_wall / 2 (springs in series), to 2%."""
    from grfsim.scene import Integrator
    from grfsim.scene import Test as TestSpec
    from test_pipeline import chain

    res = stages.compression_test([chain(12, 0.5, 40.0, 1e4)], TestSpec(strain=0.01, samples=40, settle=False),
                                  integrator=Integrator(method="velocity_verlet"), device="cpu")
    c = res.specimens[0]
    e, s = np.asarray(c.strain_wall), np.asarray(c.stress)
    late = e > 0.004
    np.testing.assert_allclose(s[late], 40.0 * e[late] / 2, rtol=0.02)
    assert res.kinetic_to_work_final < 0.01


@pytest.mark.parametrize("method", ["rk2", "velocity_verlet"])
def test_each_pair_once_gives_the_two_sided_sums_bit_for_bit(method, monkeypatch):
    """A pair's force written once and gathered with its sign is exactly what each particle
    computed from its own side (the pair vector, distance and law are antisymmetric or
    symmetric in IEEE arithmetic), summed in the same order: the same steps bit for bit,
    with rebuilds, a moving wall and captured graphs, and with the pair pass spread over 3
    threads a particle (a GPU's small bodies)."""
    from grfsim.engine import neighbors
    from grfsim import Wall
    x, r = random_body_arrays(300, seed=7, packing=0.7)
    v = np.random.default_rng(1).normal(0, 0.05, x.shape)
    body = Body(position=x, velocity=v, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5,
                beta=50.0)
    walls = [Wall(point=(0.0, float(np.max(x[:, 1] + r))), normal=(0.0, -1.0), velocity=(0.0, -0.01))]
    runs = []
    for once, graphs, lanes in ((False, False, None), (True, False, None), (True, True, None), (True, True, 3)):
        monkeypatch.setattr(neighbors, "PAIR_LANES", lanes)
        sim = Simulation(body, walls=walls, device="cpu", method=method, pair_once=once, graphs=graphs)
        assert not once or sim.lists.pair_lanes == (lanes or 1)
        sim.step(150)
        d = sim.diagnostics()
        runs.append((sim.positions(), sim.velocities(), d.wall_forces, d.elastic, sim.rebuilds, sim.forces()))
    for other in runs[1:]:
        assert all(np.array_equal(a, b) for a, b in zip(runs[0], other))
    assert runs[0][4] > 2 and abs(runs[0][2][0][1]) > 0


def test_each_pair_once_is_chosen_by_device_size_and_edge_sharpness(monkeypatch):
    """On the CPU each pair once, except where every edge is sharp (erf cut to +-1 for nearly
    every pair: cheap pairs, the two-sided sums faster) unless the erf is not cut; on CUDA
    only below PAIR_ONCE_CUDA_BELOW particles, its pair pass over more threads the fewer the
    particles (one on the CPU)."""
    from grfsim.engine import neighbors, simulation
    from grfsim.engine.simulation import SHARP_EDGES_BETA_D0, pair_once_default
    assert pair_once_default("cpu", 50.0) and pair_once_default("cpu")
    assert not pair_once_default("cpu", SHARP_EDGES_BETA_D0)
    assert pair_once_default("cpu", 1e7, erf_tails="none") and pair_once_default("cpu", 1e7, erf_tails="zero")
    monkeypatch.setattr(simulation, "PAIR_ONCE_CUDA_BELOW", 100_000)
    assert pair_once_default("cuda:0", 50.0, n=20_000) and not pair_once_default("cuda:0", 50.0, n=100_000)
    assert not pair_once_default("cuda:0", 50.0) and not pair_once_default("cuda:0", 1e7, n=10**7)
    monkeypatch.setattr(simulation, "PAIR_ONCE_CUDA_BELOW", 0)
    assert not pair_once_default("cuda:0", 50.0, n=10)
    lanes = [neighbors.pair_lanes_for("cuda:0", n) for n in (10, 10_000, 30_000, 60_000, 100_000, 10**6)]
    assert lanes == [8, 8, 8, 4, 2, 1] and neighbors.pair_lanes_for("cpu", 10) == 1
    body = Body(position=np.array([[0.0, 0.0], [1.9, 0.0]]), velocity=np.zeros((2, 2)), radius=np.ones(2), mass=1.0,
                k_c=62.8, k_t=0.0, c_c=0.0, c_t=0.0, beta=1e7)
    assert not Simulation(body, device="cpu").lists.pair_once
