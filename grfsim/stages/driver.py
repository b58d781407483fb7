"""What a job's stages share while they run (``grfsim.engine.sampling.sampled_run`` is the
loop): a ``Ticker`` carries a stage's progress callback (through which the job's stop check
cancels), the job's limits and its clock.  Its ``advance`` takes the steps between two
samples in chunks short enough that progress comes about every ``TICK_SECONDS`` (splitting
steps between samples changes no result: the skin rule counts steps, not calls, and no sum
is read inside a chunk).
"""
from __future__ import annotations

import math
import time

import warp as wp

from ..errors import GrfsimError, LimitError, TimeLimitError
from ..limits import Limits

TICK_SECONDS = 0.5
# the plain step rate: a block of plain steps on a stage's own simulation once the stage is
# done with it, of PLAIN_SHARE of the steps it took (in whole graphs of PLAIN_BLOCK steps),
# within [PLAIN_BLOCK, PLAIN_MAX] steps and never more than the stage took
PLAIN_SHARE, PLAIN_BLOCK, PLAIN_MAX = 0.02, 64, 4096


def _synchronize(sim) -> None:
    device = getattr(sim, "device", None)
    if device is not None:
        wp.synchronize_device(device)


class Meter:
    """A job's stepping, for the stage breakdown: the particle-steps its stages took in
    ``Ticker.advance`` and the seconds they spent there, and each simulation's plain step
    rate.  ``plain(sim)``, once a stage is done with ``sim``, times a block of plain steps
    on it (its results already taken: the steps change nothing returned) and counts the
    seconds its particle-steps would have taken at that rate (``ideal``); a simulation never
    timed so counts at its own stepping's rate (``close``)."""

    def __init__(self):
        self.particle_steps = 0
        self.stepping = 0.0  # seconds inside the stages' step calls
        self.ideal = 0.0  # seconds the particle-steps take at their simulations' plain rates
        self.open = {}  # id(sim) -> [steps, particle-steps, seconds] not yet timed plain

    def stepped(self, sim, steps: int, seconds: float) -> None:
        rec = self.open.setdefault(id(sim), [0, 0, 0.0])
        n = getattr(sim, "n", 0)  # (a stand-in without particles counts its seconds only)
        rec[0] += steps
        rec[1] += n * steps
        rec[2] += seconds
        self.particle_steps += n * steps
        self.stepping += seconds

    def plain(self, sim) -> None:
        """Time ``sim``'s plain steps (a block after the stage's last) and close its record."""
        rec = self.open.pop(id(sim), None)
        if rec is None or rec[0] == 0:
            return
        n = min(rec[0], PLAIN_MAX, max(PLAIN_BLOCK, PLAIN_BLOCK * math.ceil(PLAIN_SHARE * rec[0] / PLAIN_BLOCK)))
        try:
            _synchronize(sim)
            t = time.perf_counter()
            sim.step(n)
            _synchronize(sim)
            seconds = time.perf_counter() - t
        except GrfsimError:  # (a stopped body's further steps are not the stage's): its own rate stands
            seconds = 0.0
        self.ideal += rec[0] * seconds / n if seconds > 0 else rec[2]  # its steps at the plain block's pace

    def close(self) -> None:
        """Every simulation not timed plain counts at its stepping's own rate."""
        for rec in self.open.values():
            self.ideal += rec[2]
        self.open.clear()

    def totals(self) -> tuple[int, float, float]:
        return self.particle_steps, self.stepping, self.ideal


class Ticker:
    """``progress(done, total)`` (may raise to cancel); ``limits.max_seconds`` bounds the wall
    time since ``start`` (a job's start: one clock for all its stages)."""

    def __init__(self, progress=None, limits: Limits | None = None, start: float | None = None, files=None,
                 stage: str | None = None, meter: Meter | None = None):
        self.progress = progress
        self.meter = meter or Meter()  # one for the job: its stages' stepping (the breakdown)
        self.files, self.stage = files, stage  # the job's run folder (grfsim.runfiles.RunFiles) or None
        self.limits = limits or Limits()
        self.start = time.perf_counter() if start is None else start
        self.rate = None  # seconds per step seen so far

    def for_stage(self, progress, stage: str | None = None) -> "Ticker":
        """The same job clock, limits and run folder, another stage's progress."""
        return Ticker(progress, self.limits, self.start, self.files, stage, self.meter)

    def stage_files(self, name: str, sim, host=None):
        """The run folder's files of this stage (``grfsim.runfiles.StageFiles``), or None
        without a run folder."""
        return None if self.files is None else self.files.stage(self.stage or name, sim, host)

    def tick(self, done: int, total: int) -> None:
        elapsed = time.perf_counter() - self.start
        if self.limits.max_seconds is not None and elapsed > self.limits.max_seconds:
            raise TimeLimitError(elapsed, self.limits.max_seconds)
        if self.progress is not None:
            self.progress(done, total)

    def check_steps(self, field: str, steps: int, what: str) -> None:
        """Refuse a stage that would take more steps than the limit, before it runs."""
        cap = self.limits.max_steps
        if cap is not None and steps > cap:
            raise LimitError(field, f"{what} would take {steps} steps, over the limit of {cap} steps per stage",
                             steps, cap)

    def done_with(self, sim) -> None:
        """The stage is done with ``sim`` (its results taken): its plain step rate
        (``Meter.plain``)."""
        self.meter.plain(sim)

    def advance(self, sim, n: int, done: int, total: int, wait: bool = True) -> None:
        """``sim.step(n)`` in chunks of about TICK_SECONDS, ticking between them (the tick
        after the last chunk is the caller's).  ``wait=False``: the last chunk's steps are
        queued, not waited for (the next call that waits counts their seconds): for steps
        that nothing is read after, so the GPU is not left idle while the host goes on."""
        left = int(n)
        while left > 0:
            m = 1 if self.rate is None else max(1, min(left, int(TICK_SECONDS / max(self.rate, 1e-12))))
            t = time.perf_counter()
            sim.step(m)
            waits = wait or left > m
            if waits:
                _synchronize(sim)  # (the GPU's steps land in the time they are counted in)
            seconds = time.perf_counter() - t
            if waits:
                self.rate = seconds / m
            self.meter.stepped(sim, m, seconds)
            left -= m
            if left > 0:
                self.tick(done + n - left, total)
