"""Every stage bounded while it runs: progress (so cancel) about every half second of work,
step counts and particle counts refused at run time, the job's wall time."""
import time

import numpy as np
import pytest

import grfsim
from grfsim.errors import LimitError, TimeLimitError
from grfsim.limits import Limits
from grfsim.pipeline import Cancelled
from grfsim.stages import Ticker
from grfsim.stages.driver import TICK_SECONDS
from pathlib import Path

TINY = Path(__file__).resolve().parents[1] / "examples" / "tiny.toml"


class SlowSim:
    """A stand-in simulation whose steps take 2 ms each."""

    def __init__(self):
        self.steps = 0

    def step(self, m):
        time.sleep(0.002 * m)
        self.steps += m


def test_ticker_splits_long_intervals_into_ticks():
    """3,000 steps of 2 ms (6 s) between two samples: progress comes at least every second
    (chunks of about TICK_SECONDS), and every step is taken."""
    seen = []
    t = Ticker(lambda done, total: seen.append((time.perf_counter(), done)))
    sim = SlowSim()
    t0 = time.perf_counter()
    t.advance(sim, 3000, 0, 3000)
    times = [t0] + [s[0] for s in seen] + [time.perf_counter()]
    assert sim.steps == 3000 and len(seen) >= 5
    assert max(np.diff(times)) < 2 * TICK_SECONDS + 0.5
    assert [d for _, d in seen] == sorted(d for _, d in seen) and seen[-1][1] < 3000


def test_a_stop_request_cancels_within_a_stage():
    """stop() polled at the ticks: the cure stops long before its 20,000 steps."""
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] > 2

    with pytest.raises(Cancelled):
        grfsim.run(grfsim.Scene.from_file(TINY), device="cpu", stop=stop)


def test_step_limit_refuses_a_stage_before_it_runs():
    with pytest.raises(LimitError) as e:
        grfsim.run(grfsim.Scene.from_file(TINY), device="cpu", limits=Limits(max_steps=10_000))
    assert e.value.field == "cure.max_steps" and e.value.limit == 10_000
    doc = grfsim.Scene.from_file(TINY).to_dict()
    doc["cure"]["max_steps"] = 5000
    doc["test"]["wall_speed"] = 1e-6  # walls this slow would take far more steps than allowed
    with pytest.raises(LimitError) as e:
        grfsim.run(doc, device="cpu", limits=Limits(max_steps=200_000))
    assert e.value.field == "test" and e.value.estimate > 200_000


def test_particle_limit_stops_the_fill():
    with pytest.raises(LimitError) as e:
        grfsim.run(grfsim.Scene.from_file(TINY), device="cpu", limits=Limits(max_particles=50))
    assert e.value.field == "fill" and e.value.limit == 50


def test_wall_time_limit_ends_the_job():
    with pytest.raises(TimeLimitError) as e:
        grfsim.run(grfsim.Scene.from_file(TINY), device="cpu", limits=Limits(max_seconds=0.0))
    assert e.value.limit == 0.0
