"""The guard on the stability map's cases (issue 6; bench/stability.py has the full map):
it fires on the unstable ones, with its message, and on none of the stable ones."""
from __future__ import annotations

import numpy as np
import pytest

from grfsim import CollapseError, InstabilityError, Simulation
from grfsim.fill import grf, make_body


@pytest.fixture(scope="module")
def fill():
    return grf({"shape": "disk", "center": [0, 0], "radius": 14.0}, 1.0, 0.9995, 0.285, 5000, seed=2, device="cpu")


def run(body, spp, steps=3000):
    body, force = body if isinstance(body, tuple) else (body, None)
    sim = Simulation(body, force=force, device="cpu", steps_per_period=spp)
    for _ in range(steps // 100):
        sim.step(100)
        sim.check(sim.diagnostics())
    return sim


@pytest.mark.parametrize("case", ["thesis material", "zero damping", "beta D0 = 1e4"])
def test_stable_cases_stay_quiet_at_the_default(fill, case):
    body = {"thesis material": lambda: make_body(fill),
            "zero damping": lambda: make_body(fill, c_c=0.0, c_t=0.0),
            "beta D0 = 1e4": lambda: make_body(fill, beta=1e4)}[case]()
    E0 = Simulation(body, device="cpu").diagnostics().total
    sim = run(body, 50)
    E = sim.diagnostics().total
    assert np.isfinite(E)
    if case != "zero damping":
        assert E <= E0 + 0.01 * abs(E0)  # damped: the energy only falls
    else:
        # undamped, RK2 is not symplectic: over 60 periods the energy rises (measured 10% of
        # |E| at 50 steps per period, 1.2% at 100, 0.15% at 200: third order), finite and
        # within the guard's allowance; twice the steps must cut the drift by >= 4x
        grow50 = (E - E0) / abs(E0)
        grow100 = (run(body, 100, 6000).diagnostics().total - E0) / abs(E0)
        assert 0 <= grow50 < 0.15 and grow100 < grow50 / 4


def test_zero_damping_too_few_steps_is_caught(fill):
    """Undamped, 10 steps per period is beyond RK2 for this body: the guard stops it and
    says which setting to change."""
    with pytest.raises(InstabilityError, match="steps_per_period"):
        run(make_body(fill, c_c=0.0, c_t=0.0), 10)


def test_attraction_far_above_repulsion_is_caught(fill):
    """k_t = 100 k_c has no equilibrium at contact (particles are pulled through each
    other): at any step the guard stops the run as a collapse, naming k_t."""
    with pytest.raises(CollapseError, match="collapsing.*material.k_t"):
        run(make_body(fill, k_t=100 * 62.83), 50)


def test_a_collapse_is_the_models_not_the_steps(fill):
    """k_t = k_c collapses the body: the guard calls it a collapse at 50 and at 200 steps per
    period, at nearly the same physical time (measured: 4.0 and 4.5 periods), so the step
    is not the cause; and the step stays sound on the way down: the damped body's energy
    only falls (a step too large would make energy), and a collapse is not an instability."""
    body = make_body(fill, k_t=62.83)
    at = []
    for spp in (50, 200):
        sim = Simulation(body, device="cpu", steps_per_period=spp)
        E = [sim.diagnostics().total]
        with pytest.raises(CollapseError) as e:
            for _ in range(60):
                sim.step(100)
                d = sim.diagnostics()
                E.append(d.total)
                sim.check(d)
        assert not isinstance(e.value, InstabilityError)
        at.append(sim.step_count * sim.dt / (2 * np.pi))
        rise = max(E[k] - min(E[:k]) for k in range(1, len(E)))
        assert rise < 1e-3 * abs(E[0]) and E[-1] < E[0] - 0.1 * abs(E[0])  # the energy fell, and only fell
    assert at[0] < 15 and abs(at[1] - at[0]) < 0.3 * at[0]


def test_a_bounded_shrink_is_not_a_collapse(fill):
    """k_t = 0.45 k_c shrinks the body by 10% (radius of gyration) to an equilibrium with
    overlaps up to 52%: 60 periods run quiet."""
    from grfsim.engine import gyration_radius as _gyration_radius
    body = make_body(fill, k_t=0.45 * 62.83)
    sim = run(body, 50, 3000)
    assert _gyration_radius(sim.positions()) < 0.93 * _gyration_radius(body.position)


# ---- every case of the map (bench/stability.py builds them) ----------------------------------
@pytest.fixture(scope="module")
def map_cases():
    import os
    import sys
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "bench"))
    from stability import cases
    return cases()


MAP_STABLE = ["default (thesis material)", "stiffness ratio 1e6, no tension", "beta D0 = 1000",
              "beta D0 = 10000", "beta D0 = 10, no tension", "radius ratio 100", "O_max = 0.9 at fill",
              "zero damping", "k_t = 0.45 k_c", "k_t = 10 k_c, attraction ratio 1.05",
              "k_t = 100 k_c, attraction ratio 1.05", "pulled apart, undamped, beta D0 = 50",
              "pulled apart, undamped, beta D0 = 10000", "hard core, sharp edge (beta D0 = 1e3), undamped"]
# the model has no equilibrium: the guard calls each a collapse, at every step (bench/stability.py)
MAP_COLLAPSE = ["stiffness ratio 1e6", "beta D0 = 1", "beta D0 = 10", "beta D0 = 1, no tension", "k_t = k_c / 2",
                "k_t = k_c",
                "k_t = 100 k_c"]


@pytest.mark.parametrize("case", MAP_STABLE)
def test_every_stable_case_of_the_map_stays_quiet(map_cases, case):
    body = map_cases[case]
    steps = 300 if case.startswith("O_max") else 1500  # 253 neighbours each: the slow one
    sim = run(body, 50, steps)
    assert np.isfinite(sim.diagnostics().total)


@pytest.mark.parametrize("case,spp", [("zero damping", 10), ("zero damping", 20),
                                      ("pulled apart, undamped, beta D0 = 50", 20),
                                      ("pulled apart, undamped, beta D0 = 10000", 20),
                                      ("hard core, sharp edge (beta D0 = 1e3), undamped", 10),
                                      ("hard core, sharp edge (beta D0 = 1e3), undamped", 20)])
def test_every_unstable_case_of_the_map_is_caught(map_cases, case, spp):
    with pytest.raises(InstabilityError) as e:  # the step, not the model (a CollapseError is not one)
        run(map_cases[case], spp, 3000)
    assert "Change:" in str(e.value)  # the message says what to change


@pytest.mark.parametrize("case", MAP_COLLAPSE)
def test_every_collapsing_case_of_the_map_is_called_a_collapse(map_cases, case):
    with pytest.raises(CollapseError) as e:
        run(map_cases[case], 50, 6000)
    assert "smaller step does not help" in str(e.value) and "Change:" in str(e.value)


def test_damping_bound_follows_a_densifying_body(map_cases, monkeypatch):
    """The radius-ratio-100 body (particles 0.1 to 10, overlapping up to 92% at the start)
    rearranges and gains dashpots: its network's decay rate times the start's step climbs
    from 1.5 past RK2's limit of 2 by step ~10,000.  Rebuilds bound it again as the lists
    grow and shorten the step: the run stays stable; without the refresh the guard stops it
    (measured at step 12,600)."""
    import grfsim.engine.timestep as timestep
    body = map_cases["radius ratio 100"]
    sim = run(body, 50, 13000)
    assert sim.damping_refreshes >= 3 and sim.effective_steps_per_period > 1.5 * 464  # measured 786
    monkeypatch.setattr(timestep, "DAMPING_REFRESH_GROWTH", float("inf"))
    with pytest.raises(InstabilityError):
        run(body, 50, 13000)


# ---- band edges: the slope bound and the dt rule built on it ----------------------------------
def _pair_force(D, rs, Rs, beta, laws, edges):
    """Independent numpy evaluation of the banded force of one pair (user units):
    f = sum_r k_r g band_r, band_r = (erf(beta (D - e_r)) - erf(beta (D - e_r+1))) / 2."""
    from math import erf
    verf = np.vectorize(erf)
    g = D - rs
    E = [verf(beta * (D - e)) for e in edges]
    return sum(k * g * 0.5 * (E[i] - E[i + 1]) for i, k in enumerate(laws))


@pytest.mark.parametrize("beta", [1.0, 50.0, 1e4])
def test_band_slope_bound_holds_and_is_tight_for_the_bilinear_model(fill, beta):
    from grfsim.bands import BandedForce
    from grfsim.engine import band_slope_bound, band_slope_ratio
    from grfsim.units import units_for
    body = make_body(fill, beta=beta)
    u = units_for(body)
    r = float(np.max(body.radius))
    rs, Rs = 2 * r, 2 * 1.5 * r
    kc, kt = 62.83 / 2, 20.94 / 2  # series values of equal particles
    pb = beta / 2 / u.D0  # pair beta (series), per length
    D = np.linspace(0.3 * rs, Rs + 8 / pb, 400_001)
    f = _pair_force(D, rs, Rs, pb, [kc, kt], [0.0, rs, Rs])
    slope = np.max(np.gradient(f, D)) / u.stiffness
    bound = band_slope_bound(body, BandedForce.bilinear(), u)
    assert slope <= bound
    if beta >= 50:  # (a wide band smears the laws together: its slope is far under max k)
        assert bound <= 1.6 * slope  # an upper bound, not a wild one: no beta growth in the bilinear model
    assert band_slope_ratio(body, BandedForce.bilinear(), u) == 1.0  # so the thesis's step rule stands


def test_band_slope_rule_keeps_a_sharp_stiffening_edge_stable(fill, monkeypatch):
    """A hard core (10x stiffer inside 10% overlap) with a sharp edge, undamped: the force
    steps up across the edge, a slope ~ beta.  The rule on the thesis's omega0 alone, even
    counting the core's k (157 steps per its period), blows up; the band-slope rule runs."""
    import grfsim.engine.timestep as S
    from grfsim.bands import CONTACT, ATTRACTION, ZERO, Band, BandedForce, Edge
    core = Edge("contact", 0.9)
    force = BandedForce((Band(ZERO, core, 10 * 62.83), Band(core, CONTACT, "k_c"), Band(CONTACT, ATTRACTION, "k_t")))
    f = grf({"shape": "disk", "center": [0, 0], "radius": 14.0}, 1.0, 0.9995, 0.15, 5000, seed=2, device="cpu")
    body = make_body(f, beta=1e3, c_c=0.0, c_t=0.0)
    sim = Simulation(body, force=force, device="cpu")
    assert sim.dt_limited_by == "band slope" and sim.effective_steps_per_period > 300
    for _ in range(20):
        sim.step(100)
        sim.check(sim.diagnostics())
    monkeypatch.setattr(S, "band_slope_ratio", lambda *a: 1.0)  # the rule off
    with pytest.raises(InstabilityError):
        bad = Simulation(body, force=force, device="cpu", steps_per_period=157)
        for _ in range(30):
            bad.step(100)
            bad.check(bad.diagnostics())


def test_sharp_bilinear_bands_under_load_stay_stable(fill):
    """Pulled apart (an expansion velocity field, undamped), pairs cross the attraction
    edge: at beta D0 = 1e4 the run stays within the guard at the default and its energy
    error is that of a smooth band within 2x (the edge softens: no beta-stiff mode)."""
    errs = {}
    for beta in (50.0, 1e4):
        b = make_body(fill, beta=beta, c_c=0.0, c_t=0.0)
        b = b.with_state(b.position, 0.05 * (b.position - b.position.mean(axis=0)))
        sim = Simulation(b, device="cpu")
        assert sim.dt_limited_by == "stiffness"
        E0 = sim.diagnostics().total
        for _ in range(10):
            sim.step(100)
            sim.check(sim.diagnostics())
        errs[beta] = abs(sim.diagnostics().total - E0) / abs(E0)
    assert errs[1e4] < 2 * errs[50.0] + 1e-3
