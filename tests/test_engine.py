"""Engine tests (CPU): each compares with theory or an independent reference."""
import math

import numpy as np
import pytest

import grfsim
from grfsim import Body, InputError, InstabilityError, Simulation
from conftest import lattice_body_arrays, random_body_arrays


def pair_body(D, v_rel=0.0, *, dim=2, k_c=2.0, k_t=0.0, c_c=0.0, c_t=0.0, beta=4000.0, ratio=1.0, r=0.5):
    x = np.zeros((2, dim))
    x[1, 0] = D
    v = np.zeros((2, dim))
    v[0, 0], v[1, 0] = 0.5 * v_rel, -0.5 * v_rel
    return Body(position=x, velocity=v, radius=r, mass=1.0, k_c=k_c, k_t=k_t, c_c=c_c, c_t=c_t, beta=beta,
                attraction_ratio=ratio)


def test_head_on_collision_matches_damped_oscillator():
    """Two equal particles, compression band only, linear spring-dashpot.

    Pair constants are series values: k = k_c/2 = 1, c = c_c/2; reduced mass mu = 1/2.
    Theory: w_n = sqrt(k/mu), zeta = c/(2 sqrt(k mu)), contact time pi/w_d, restitution
    exp(-pi zeta/sqrt(1-zeta^2)), largest overlap v0 exp(-zeta w_n t_m) sin(w_d t_m)/w_d.
    Tolerance 0.5%: the erf band smooths the contact edge over ~1/beta_pair = 5e-4 D0,
    about 1.5% of the 0.035 D0 overlap over a sliver of the contact, and RK2 at 200 steps
    per period has phase error of order (w dt)^2/24 ~ 4e-5; contact crossings are linearly
    interpolated between steps.
    """
    zeta = 0.1
    k, mu = 1.0, 0.5
    c = 2 * zeta * math.sqrt(k * mu)
    v0 = 0.05
    body = pair_body(1.0 + 0.01, v_rel=v0, c_c=2 * c, dim=2)
    sim = Simulation(body, device="cpu", precision="float64", steps_per_period=200)
    rs = 1.0
    times, gaps, vrel = [0.0], [0.01], [-v0]
    for _ in range(400):
        sim.step(1)
        x, v = sim.positions(), sim.velocities()
        times.append(sim.time)
        gaps.append(x[1, 0] - x[0, 0] - rs)
        vrel.append(v[1, 0] - v[0, 0])
    g = np.array(gaps)
    t = np.array(times)
    inside = np.where(g < 0)[0]
    i0, i1 = inside[0], inside[-1]
    t_in = t[i0 - 1] + (t[i0] - t[i0 - 1]) * g[i0 - 1] / (g[i0 - 1] - g[i0])
    t_out = t[i1] + (t[i1 + 1] - t[i1]) * (-g[i1]) / (g[i1 + 1] - g[i1])
    wn = math.sqrt(k / mu)
    wd = wn * math.sqrt(1 - zeta**2)
    tc = math.pi / wd
    e = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    tm = math.atan(math.sqrt(1 - zeta**2) / zeta) / wd
    overlap = v0 * math.exp(-zeta * wn * tm) * math.sin(wd * tm) / wd
    assert abs((t_out - t_in) / tc - 1) < 5e-3
    assert abs(vrel[-1] / v0 / e - 1) < 5e-3
    assert abs(-g.min() / overlap - 1) < 5e-3


def test_momentum_conserved_free_body():
    """Newton's third law: pair forces are computed from both sides bit-for-bit opposite, so a
    free body's momentum changes only by rounding in the per-particle sums."""
    x, r = random_body_arrays(1000, seed=3, packing=0.75)
    rng = np.random.default_rng(3)
    v = rng.normal(0, 0.05, x.shape)
    body = Body(position=x, velocity=v, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5,
                beta=50.0)
    sim = Simulation(body, device="cpu", precision="float64")
    p0 = np.array(sim.diagnostics().momentum)
    scale = float(np.sum(np.pi * r**2 * np.linalg.norm(v, axis=1)))
    ds = sim.run(10_000, sample_every=2_000)
    drift = max(np.linalg.norm(np.array(d.momentum) - p0) for d in ds)
    assert drift < 1e-11 * scale, (drift, scale)
    assert ds[-1].contacts > 0 and sim.rebuilds > 1  # the body did move and touch


def _energy_drift(spp, T=30.0):
    x, r = lattice_body_arrays(8, 8, seed=5, jitter=0.05, spacing=1.85)
    rng = np.random.default_rng(5)
    v = rng.normal(0, 0.02, x.shape)
    body = Body(position=x, velocity=v, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, beta=50.0)
    sim = Simulation(body, device="cpu", precision="float64", steps_per_period=spp)
    e0 = sim.diagnostics().total
    steps = int(round(T * sim.units.omega0 / sim.dt))
    d = sim.run(steps, sample_every=steps)[-1]
    return abs(d.total - e0) / (abs(d.kinetic) + 1e-300), d


def test_energy_drift_order_rk2():
    """No damping: RK2's energy error after a fixed time falls at least as dt^2."""
    drifts = [_energy_drift(spp)[0] for spp in (25, 50, 100)]
    orders = [math.log2(drifts[i] / drifts[i + 1]) for i in range(2)]
    assert all(o > 1.8 for o in orders), (drifts, orders)


def test_tensile_band_pulls_and_range_ends():
    k_t = 1.5
    beta = 400.0  # pair beta 200: edges smoothed over ~0.005 D0
    # inside the tensile band: D between r_i + r_j = 1 and R_i + R_j = 1.5
    D = 1.2
    sim = Simulation(pair_body(D, k_t=k_t, ratio=1.5, beta=beta), device="cpu", precision="float64")
    sim.step(1)
    v = sim.velocities()
    a_expected = (k_t / 2) * (D - 1.0) / 1.0  # pair k_t in series, mass 1
    # after one step v ~ a dt (a changes by O(dt^2) over the step)
    a_meas = v[0, 0] / sim.time
    assert v[0, 0] > 0 and v[1, 0] < 0
    assert abs(a_meas / a_expected - 1) < 1e-3
    # outside the attraction range plus 6/beta_pair the force is exactly zero
    sim = Simulation(pair_body(1.5 + 6 / 200 + 1e-3, k_t=k_t, ratio=1.5, beta=beta), device="cpu",
                     precision="float64")
    sim.step(5)
    assert np.all(sim.velocities() == 0.0)


def test_skin_does_not_change_results():
    x, r = random_body_arrays(300, seed=7, packing=0.7)
    body = Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5, beta=50.0)
    a = Simulation(body, device="cpu", precision="float64", skin=0.05)
    b = Simulation(body, device="cpu", precision="float64", skin=0.8)
    a.step(300)
    b.step(300)
    assert a.rebuilds > b.rebuilds >= 1
    np.testing.assert_allclose(a.positions(), b.positions(), rtol=0, atol=1e-9)


def test_captured_graphs_replay_the_same_steps():
    """Steps replayed from captured graphs (the GPU path; Warp records CPU graphs too) equal
    plain launches bit for bit, with rebuilds and a moving wall that reads the device clock."""
    from grfsim import Wall
    x, r = random_body_arrays(300, seed=7, packing=0.7)
    body = Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5, beta=50.0)
    top = float(np.max(x[:, 1] + r))
    walls = [Wall(point=(0.0, top), normal=(0.0, -1.0), velocity=(0.0, -0.01))]
    runs = []
    for graphs in (False, True):
        sim = Simulation(body, walls=walls, device="cpu", graphs=graphs)
        sim.step(137)
        sim.step(263)
        d = sim.diagnostics()
        runs.append((sim.positions(), sim.t, sim.rebuilds, d.wall_forces, sim.integrator.captured))
    (xa, ta, ra, fa, ga), (xb, tb, rb, fb, gb) = runs
    assert ga == 0 and gb >= 1 and ra >= 2
    assert np.array_equal(xa, xb) and ta == tb and ra == rb
    assert fa == fb and abs(fa[0][1]) > 0  # the wall met the body


def test_wall_force_sums_do_not_depend_on_how_the_steps_are_split():
    """The walls' force sums stay on the device until a mean is asked for: 400 steps taken
    as one call, or as 137 + 263, or 40 calls of 10, give the same mean force bit for bit;
    a reset between calls starts the sum afresh on the device (the mean after it is that of
    the steps after it alone, as a fresh sum of those steps gives)."""
    from grfsim import Wall
    x, r = random_body_arrays(300, seed=7, packing=0.7)
    body = Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5, beta=50.0)
    top = float(np.max(x[:, 1] + r))
    walls = [Wall(point=(0.0, top), normal=(0.0, -1.0), velocity=(0.0, -0.01)),
             Wall(point=(0.0, float(np.min(x[:, 1] - r))), normal=(0.0, 1.0))]
    means = []
    for split in ([400], [137, 263], [10] * 40):
        sim = Simulation(body, walls=walls, device="cpu")
        for m in split:
            sim.step(m)
        means.append(sim.diagnostics().wall_forces)
    assert means[0] == means[1] == means[2] and abs(means[0][0][1]) > 0
    a, b = Simulation(body, walls=walls, device="cpu"), Simulation(body, walls=walls, device="cpu")
    a.step(300)
    a.reset_wall_forces()
    a.step(100)
    b.step(300)
    b.diagnostics()  # (its mean so far read and dropped: the next mean starts here)
    b.step(100)
    assert a.diagnostics().wall_forces == b.diagnostics().wall_forces


def test_one_pass_rebuild_equals_count_then_fill():
    """Rebuilds that query the grid once (room from the last count, padded) give the very
    same steps as count-then-fill, and a particle outgrowing its room falls back to one more
    fill into room of its full count (taken by the overflowed fill)."""
    x, r = random_body_arrays(300, seed=7, packing=0.7)
    body = Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5, beta=50.0)
    a = Simulation(body, device="cpu", one_pass=False)
    b = Simulation(body, device="cpu")
    a.step(200)
    a.rebuild()  # the same rebuilds in both: a rebuild re-sorts, and sums change order
    a.step(100)
    b.step(200)
    before = b.lists.overflows
    b.lists.struct.count.zero_()  # as if every particle had had no neighbour: room 2, most overflow
    b.rebuild()
    assert b.lists.overflows == before + 1
    b.step(100)
    assert b.lists.one_pass_builds >= 2 and a.lists.one_pass_builds == 0
    assert b.rebuilds == a.rebuilds
    assert np.array_equal(a.positions(), b.positions())
    assert a.n_pairs_listed == b.n_pairs_listed
    da, db = a.diagnostics(), b.diagnostics()
    assert da.contacts == db.contacts and da.elastic == db.elastic  # padding is no contact, no energy


def test_2d_and_3d_agree_on_a_planar_problem():
    x, r = random_body_arrays(200, seed=9, packing=0.7)
    kw = dict(radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5, beta=50.0)
    b2 = Body(position=x, **kw)
    b3 = Body(position=np.c_[x, np.zeros(len(x))], **kw)
    s2 = Simulation(b2, device="cpu", precision="float64")
    s3 = Simulation(b3, device="cpu", precision="float64")
    s2.step(200)
    s3.step(200)
    p3 = s3.positions()
    assert np.all(p3[:, 2] == 0)
    np.testing.assert_allclose(s2.positions(), p3[:, :2], rtol=0, atol=1e-9)


@pytest.mark.parametrize("field,kwargs", [
    ("radius", dict(radius=-1.0)),
    ("attraction_radius", dict(attraction_radius=[0.5, 0.5])),
    ("mass", dict(mass=0.0)),
    ("position", dict(position=[[0.0, 0.0], [np.nan, 1.0]])),
    ("position", dict(position=np.zeros((0, 2)))),
    ("k_c", dict(k_c=-1.0)),
    ("beta", dict(beta=0.0)),
])
def test_bad_body_input_names_the_field(field, kwargs):
    base = dict(position=[[0.0, 0.0], [3.0, 0.0]], radius=1.0, mass=1.0, k_c=1.0)
    base.update(kwargs)
    with pytest.raises(InputError) as e:
        Body(**base)
    assert e.value.field == field


@pytest.mark.parametrize("spp", [0, -5, float("nan"), float("inf")])
def test_bad_time_step_names_the_field(spp):
    with pytest.raises(InputError, match="steps_per_period"):
        Simulation(pair_body(2.0), device="cpu", steps_per_period=spp)


def test_two_particles_at_the_same_point_is_a_clear_error():
    with pytest.raises(InstabilityError, match="same centre"):
        Simulation(pair_body(0.0), device="cpu")


def _finite_or_clear(body, **kw):
    try:
        sim = Simulation(body, device="cpu", **kw)
        ds = sim.run(300, sample_every=50)
    except InstabilityError as e:
        assert "Change:" in str(e)
        return None
    assert all(np.isfinite(d.total) for d in ds)
    assert np.all(np.isfinite(sim.positions()))
    return ds


def test_extreme_stiffness_ratio():
    x, r = lattice_body_arrays(6, 6, seed=1)
    k = np.where(np.arange(len(r)) % 2 == 0, 1.0, 1e6)
    _finite_or_clear(Body(position=x, radius=r, mass=np.pi * r**2, k_c=k, k_t=k / 3, c_c=0.1, c_t=0.1, beta=50.0))


def test_extreme_band_sharpness():
    x, r = lattice_body_arrays(6, 6, seed=1)
    _finite_or_clear(Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.1, c_t=0.1,
                          beta=1e4))


def test_extreme_radius_ratio():
    x, r = lattice_body_arrays(6, 6, seed=1)
    x = np.vstack([x, [[5 * 1.9 + 2.0 + 50.0, 2.5 * 1.9]]])
    r = np.append(r, 50.0)  # ratio 50-100 to the others, just touching the edge of the lattice
    ds = _finite_or_clear(Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.1, c_t=0.1,
                               beta=50.0))
    assert ds is None or ds[-1].contacts >= 0


def test_unstable_step_is_caught_with_advice():
    """At 3 steps per period an undamped overlapping body blows up: the guard must say so."""
    x, r = random_body_arrays(100, seed=2, packing=0.9)
    body = Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, beta=50.0)
    sim = Simulation(body, device="cpu", steps_per_period=3)
    with pytest.raises(InstabilityError) as e:
        sim.run(2000, sample_every=10)
    assert "steps per period" in str(e.value) and "steps_per_period" in str(e.value)


def test_float32_default_and_auto_device():
    sim = Simulation(pair_body(2.0))
    assert sim.precision == "float32" and sim.device == grfsim.resolve_device("auto")


@pytest.mark.parametrize("spp", [50, 200])
def test_undamped_energy_grows_by_rk2s_own_amplification(spp):
    """An undamped pair with k_t = k_c is one linear spring about contact (the bands' erf
    terms at r_i + r_j cancel; the other edges are far away).  One Heun step multiplies a
    linear oscillator's state by 1 + hA + (hA)^2 / 2, so its energy by exactly
    |1 + i w h - (w h)^2 / 2|^2 = 1 + (w h)^4 / 4 with w h = 2 pi / steps_per_period: the
    energy climb of undamped bodies in the stability map is this, not an instability."""
    k, mu = 1.0, 0.5  # series k_c / 2 and the reduced mass
    body = pair_body(1.1, k_c=2.0, k_t=2.0, ratio=2.0)
    sim = Simulation(body, device="cpu", precision="float64", steps_per_period=spp)
    wh = 2 * math.pi / spp
    assert sim.dt == pytest.approx(wh)  # omega0 = sqrt(k / mu): the pair's own frequency

    def energy():
        x, v = sim.positions(), sim.velocities()
        g, vr = x[1, 0] - x[0, 0] - 1.0, v[1, 0] - v[0, 0]
        return 0.5 * mu * vr**2 + 0.5 * k * g**2

    E0, steps = energy(), 20 * spp
    sim.step(steps)
    assert energy() / E0 == pytest.approx((1 + wh**4 / 4) ** steps, rel=1e-9)


def test_erf_tail_cuts_change_nothing():
    """Skipping erf where it rounds to +-1 (every edge: the CPU default; the edge at D = 0
    only; none: the CUDA default) gives the same steps: erfc(6) = 2e-17 is below half a
    float64 ulp of 1, so in float64 the three agree to rounding of the sums."""
    x, r = random_body_arrays(200, seed=3, packing=0.75)
    body = Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5, beta=50.0,
                attraction_ratio=1.5)
    out = {}
    for mode in ("all", "zero", "none"):
        sim = Simulation(body, device="cpu", precision="float64", erf_tails=mode)
        assert sim.spec.erf_tails == mode
        sim.step(300)
        out[mode] = sim.positions()
    scale = float(np.max(np.abs(out["none"])))
    for mode in ("all", "zero"):
        assert np.max(np.abs(out[mode] - out["none"])) < 1e-12 * scale
    with pytest.raises(InputError, match="erf_tails"):
        Simulation(body, device="cpu", erf_tails="some")


def test_diagnostics_split_over_lanes_give_the_same_sums(monkeypatch):
    """The diagnostics kernel with each particle's pairs split over several threads (a GPU's
    DIAGNOSTIC_LANES) gives the one-thread sums: the same kinetic energy, momentum, speed,
    contacts and closest pair, the elastic energy to rounding (its partial sums differ)."""
    from grfsim.engine import diagnostics as dg

    x, r = random_body_arrays(300, seed=7, packing=0.7)
    body = Body(position=x, radius=r, mass=np.pi * r**2, k_c=62.8, k_t=20.9, c_c=0.5, c_t=0.5, beta=50.0)
    walls = [grfsim.Wall(point=[0.0, float(x[:, 1].min())], normal=[0.0, 1.0], stiffness=62.8)]
    sim = Simulation(body, walls=walls, device="cpu", precision="float64")
    sim.step(50)
    one = sim.diagnostics()
    gap = sim._min_gap
    monkeypatch.setattr(dg, "lanes_for", lambda device, n: 3)
    split = sim.diagnostics()
    assert (split.kinetic, split.momentum, split.max_speed, split.contacts) == \
        (one.kinetic, one.momentum, one.max_speed, one.contacts)
    assert sim._min_gap == gap and one.contacts > 0
    assert split.elastic == pytest.approx(one.elastic, rel=1e-12, abs=0)


def test_diagnostic_lanes_by_particle_count(monkeypatch):
    """On a GPU the diagnostics take as many lanes a particle as bring the threads to about
    LANE_THREADS (a power of two up to MAX_LANES), one from ONE_LANE_FROM particles; the CPU
    always takes one."""
    from grfsim.engine import diagnostics as dg

    assert [dg.lanes_for("cuda:0", n) for n in (1, 10_000, 50_000, 99_999, 100_000, 5_000_000)] == [16, 16, 4, 2, 1, 1]
    assert dg.lanes_for("cpu", 10) == 1
    monkeypatch.setattr(dg, "DIAGNOSTIC_LANES", 4)
    assert dg.lanes_for("cuda:0", 5_000_000) == 4 and dg.lanes_for("cpu", 10) == 1


def test_host_buffer_reads_the_array_and_follows_its_shape():
    """engine.readback: a read gives the array's values; a buffer kept on an owner is made
    again for an array of another shape (on the CPU the read is the array itself)."""
    import warp as wp

    from grfsim.engine import readback

    class Owner:
        pass

    o = Owner()
    a = wp.array(np.arange(6, dtype=np.float64), dtype=wp.float64, device="cpu")
    np.testing.assert_array_equal(readback.read(o, "_b", a), np.arange(6.0))
    first = o._b
    b = wp.array(np.arange(4, dtype=np.float64) * 2, dtype=wp.float64, device="cpu")
    np.testing.assert_array_equal(readback.read(o, "_b", b), np.arange(4.0) * 2)
    assert o._b is not first and o._b.fits(b) and not o._b.fits(a)
