"""The stage protocol: what a stage declares once, so that the pipeline (``grfsim.run``),
the job's HDF5 (``grfsim.results``), the work estimate (``grfsim.estimate``), the command
line's summary and the job service loop over ``grfsim.stages.STAGES`` instead of naming
each stage.

A stage is a ``Stage`` record: its name, whether a scene asks for it, its run on a ``Job``
(which stores its typed result on the job's ``Result``), and, where it has them, its HDF5
writer, its steps for the estimate, its ensemble variant (several bodies' stage in one
simulation), its progress phases, its line in the command line's summary and its headline
figures in the service's summary."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple

from .driver import Meter, Ticker


@dataclass(frozen=True)
class Stage:
    """One stage of the pipeline.

    name: its key in ``Result.seconds`` and ``Result.breakdown`` (and, for the stages with a
    scene section, that section's name); asked(scene): whether the scene runs it; run(job):
    runs it, storing its result on ``job.result`` (the attribute ``record`` names: a typed
    record with ``to_dict``); write(h5 file, result): its HDF5 group; steps(scene, inputs):
    its share of the estimate, {stage key: ``Steps``} (``inputs``: an ``EstimateInputs``);
    together(jobs): its run on several jobs at once (one simulation,
    ``grfsim.stages.together``), None where each job runs alone; phases(scene): the progress
    phases it reports, [(name, weight)] (the service's progress); line(result): its figures
    on the command line's summary; summary(result): its headline figures in the service's
    summary (a dict, or None); read(h5 file, name, out): its group read back into
    ``grfsim.results.read_job_result``'s plain data (None: ``results.read_group``, its body
    and its JSON report)."""

    name: str
    asked: Callable
    run: Callable
    record: str | None = None
    write: Callable | None = None
    steps: Callable | None = None
    together: Callable | None = None
    phases: Callable = lambda scene: ()
    line: Callable | None = None
    summary: Callable | None = None
    read: Callable | None = None

    def ran(self, result) -> bool:
        """Whether ``result`` holds this stage's record (a stage without one: always)."""
        if self.record is None:
            return True
        v = getattr(result, self.record, None)
        return v is not None and not (isinstance(v, list) and not v)


@dataclass
class Job:
    """What a stage's run reads and writes: the scene, the result it fills in (a
    ``grfsim.Result``), the device, the starting body (``body=``: instead of the fill) and
    ``ticker(phase)``, the job's ``Ticker`` for a progress phase, which records its stepping
    on ``meter``."""

    scene: object
    result: object
    device: str
    ticker: Callable[[str], Ticker]
    body: object = None
    meter: Meter | None = None  # the job's stepping (the tickers' meter; the stage breakdown)

    @property
    def kw(self) -> dict:
        """The keywords every dynamic stage takes: integrator, device, precision."""
        s = self.scene
        return dict(integrator=s.integrator, device=self.device, precision=s.precision)


class Steps(NamedTuple):
    """A stage's share of the estimate: ``count`` steps a run (at most), set by the scene's
    ``field``; ``runs`` such runs (the linear stage: its settle and two FIRE balances);
    ``samples``: the samples a run takes at most (its trajectory's frames), None for none."""

    count: float
    field: str
    runs: int = 1
    samples: float | None = None


@dataclass
class EstimateInputs:
    """What a stage's estimate reads beside its scene: ``n``, the body's particles; ``proxy``,
    the stand-in body (None or an exception where there is none); ``test_steps(scene,
    proxy)``, the engine's step rule over a test's loading, (steps, (dt, limited by)); ``dt``:
    set by the stage that takes a step there."""

    n: float
    proxy: object
    test_steps: Callable
    dt: tuple | None = None

    @property
    def usable(self) -> bool:
        import math

        return self.proxy is not None and not isinstance(self.proxy, Exception) and math.isfinite(self.n)


def always(scene) -> bool:
    return True
