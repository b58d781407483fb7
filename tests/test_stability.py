"""The guard on the stability map's cases (issue 6; bench/stability.py has the full map):
it fires on the unstable ones, with its message, and on none of the stable ones."""
from __future__ import annotations

import numpy as np
import pytest

from grfsim import InstabilityError, Simulation
from grfsim.fill import grf, make_body


@pytest.fixture(scope="module")
def fill():
    return grf({"shape": "disk", "center": [0, 0], "radius": 14.0}, 1.0, 0.9995, 0.285, 5000, seed=2, device="cpu")


def run(body, spp, steps=3000):
    sim = Simulation(body, device="cpu", steps_per_period=spp)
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
    other): at any step the guard stops the run rather than returning garbage."""
    with pytest.raises(InstabilityError):
        run(make_body(fill, k_t=100 * 62.83), 50)
