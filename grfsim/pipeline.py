"""A job: the stages a scene names, run in order, data flowing one way.

    scene -> fill -> body -> cure -> cut -> specimens -> [settle -> linear response]
          -> test -> curves -> isotropy report

``run(scene, device=...)`` returns a ``Result`` holding every intermediate body, the
curves, the linear response, the isotropy table and the quality gates' ``warnings``
(``grfsim.quality``); ``Result.write(path)`` writes the job's HDF5 (and its XDMF
sidecar for ParaView), ``Result.stress_strain()`` the JSON of SPEC section 7.
Stages the scene leaves out are not run and build no kernels.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import quality, stages
from .body import Body
from .device import resolve_device
from .errors import InputError
from .fill import FillStats
from .isotropy import IsotropyReport
from .limits import Limits
from .scene import Scene
from .stages import CURVE_FIELDS, CompressionResult, CureResult, Job, LinearReport, Settled, Ticker


@dataclass
class Result:
    """What a job produced.  Bodies in the user's units; ``bodies`` maps a stage name
    ('fill', 'cure') to the body after it; ``specimens`` are the cut bodies (local frame,
    load along y); ``test`` holds the curves; ``isotropy`` the delta and fabric table."""

    scene: Scene
    device: str
    bodies: dict[str, Body] = field(default_factory=dict)
    fill: FillStats | None = None
    fill_rejections_before: np.ndarray | None = None  # (n,) total rejections before each particle
    cure: CureResult | None = None
    specimens: list[Body] = field(default_factory=list)
    test: CompressionResult | None = None
    isotropy: IsotropyReport | None = None
    linear: LinearReport | None = None
    settled: Settled | None = None  # the specimens settled (shared by the linear stage and a quasi-static test)
    seconds: dict[str, float] = field(default_factory=dict)  # wall time of each stage
    # each stage's seconds, particle-steps and share of the engine's plain step rate, and the
    # job's total (``stage_breakdown``; docs/results.md)
    breakdown: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)  # the quality gates' (grfsim.quality): a result not as promised

    @property
    def body(self) -> Body:
        """The latest whole body (after cure if it ran, else after the fill)."""
        return self.bodies.get("cure") or self.bodies["fill"]

    @property
    def isotropic_deviation(self) -> dict[str, float]:
        return {} if self.isotropy is None else self.isotropy.isotropic_deviation

    def stress_strain(self) -> dict:
        """The stress-strain JSON document (SPEC section 7)."""
        from .provenance import provenance

        prov = provenance()  # the version, commit, packages, host and time; and the scene that ran
        out = {"grfsim_version": prov["grfsim_version"], "provenance": prov, "scene": self.scene.to_dict(),
               "specimens": [], "isotropic_deviation": self.isotropic_deviation, "units": None, "protocol": None,
               "warnings": list(self.warnings), "breakdown": self.breakdown}
        if self.test is None:
            if self.linear is not None:
                out["linear"] = self.linear.to_dict()
            return out
        out["protocol"] = self.test.protocol
        out["units"] = self.test.units
        for c in self.test.specimens:
            out["specimens"].append({"angle": _angle_key_num(c.angle), "n": int(c.n),
                                     **{k: np.asarray(getattr(c, k)).tolist() for k in CURVE_FIELDS}})
        out["windows"] = self.isotropy.to_dict().get("windows") if self.isotropy else None
        out["kinetic_to_work_final"] = self.test.kinetic_to_work_final
        out["kinetic_to_elastic_max"] = self.test.kinetic_to_elastic_max
        if self.linear is not None:
            out["linear"] = self.linear.to_dict()
        return out

    def columns(self) -> dict:
        """The curves of every specimen as one long table of numpy columns (``grfsim.frames``)."""
        from .frames import columns

        return columns(self)

    def to_frame(self):
        """The same table as a pandas DataFrame (needs pandas, an optional dependency)."""
        from .frames import to_frame

        return to_frame(self)

    to_pandas = to_frame

    def write(self, path, xdmf: bool = True) -> None:
        from .results import write_job_result

        write_job_result(path, self, xdmf=xdmf)

    def plot(self, path, title: str | None = None) -> None:
        from .plots import plot_stress_strain

        if self.test is None:
            raise InputError("test", "the scene has no test stage: there is no stress-strain curve to plot")
        plot_stress_strain(path, self.test.specimens, title=title or _title(self), dim=self.body.dim)


def _angle_key_num(a: float):
    return int(a) if float(a).is_integer() else float(a)


def _title(r: Result) -> str:
    f = r.scene.fill
    name = {"grf": "GRF", "close_pack": "CP", "body": "body"}[f.method]
    n = r.body.n
    return f"{name} body, {n} particles, seed {r.scene.seed} ({r.test.protocol} test)"


def run(scene: Scene | dict | str, *, device: str | None = None, body: Body | None = None,
        progress=None, stop=None, limits: Limits | None = None, files=None) -> Result:
    """Run the stages of ``scene`` (a Scene, a dict or a path to TOML/JSON) in order.

    ``body`` starts from a given body instead of the fill (what ``fill.method = 'body'``
    loads).  ``progress(stage, done, total)`` is called as stages advance (stages 'fill',
    'cure', 'settle', 'test'), at least once a second of work; ``stop()`` is polled there and
    a true value cancels the run (raises ``Cancelled``).  ``limits`` bound the work as it
    runs (``LimitError``, ``TimeLimitError``): particles after the fill, each stage's steps, the
    job's wall time.  ``files``: the run folder (``grfsim.runfiles.RunFiles``) the dynamic
    stages write their trajectories and checkpoints to, and resume from."""
    t0 = time.perf_counter()
    if isinstance(scene, dict):
        scene = Scene.from_dict(scene)
    elif not isinstance(scene, Scene):
        scene = Scene.from_file(scene)
    device = resolve_device(device or scene.device)
    res = Result(scene=scene, device=device)
    clock = Ticker(limits=limits, files=files)
    setup = time.perf_counter() - t0  # reading the scene, the device's start

    def ticker(stage):
        def update(done, total):
            if stop is not None and stop():
                raise Cancelled(stage)
            if progress is not None:
                progress(stage, done, total)
        return clock.for_stage(update, stage)

    run_stages(Job(scene, res, device, ticker, body, clock.meter))
    t = time.perf_counter()
    res.warnings = quality.warnings(res)
    gates = time.perf_counter() - t
    res.breakdown["total"] = total_breakdown(res.breakdown["stages"], time.perf_counter() - t0)
    res.breakdown["total"].update(setup_seconds=setup, gates_seconds=gates)
    return res


def run_stages(job: Job) -> None:
    """The stages the job's scene asks for (``stages.STAGES``), in order, each timed, with
    its share of the stepping (``Result.breakdown['stages']``)."""
    meter = job.meter
    rows = job.result.breakdown.setdefault("stages", {})
    for stage in stages.STAGES:
        if stage.asked(job.scene):
            before = meter.totals()
            t = time.perf_counter()
            stage.run(job)
            meter.close()
            seconds = time.perf_counter() - t
            job.result.seconds[stage.name] = seconds
            rows[stage.name] = breakdown_row(seconds, *(a - b for a, b in zip(meter.totals(), before)))


def breakdown_row(seconds: float, particle_steps: int, stepping: float, ideal: float) -> dict:
    """One stage's (or the job's) figures: its wall seconds; the particle-steps it took;
    stepping_seconds, the share of them inside its step calls; rate, particle-steps per wall
    second; plain_rate, the rate its simulations' plain steps reach (``stages.driver.Meter``:
    particle_steps over the seconds they take at it); fraction = rate / plain_rate.  The
    rates are None for a stage that takes no steps."""
    stepped = particle_steps > 0
    return {"seconds": seconds, "particle_steps": int(particle_steps), "stepping_seconds": stepping,
            "rate": particle_steps / seconds if stepped and seconds > 0 else None,
            "plain_rate": particle_steps / ideal if stepped and ideal > 0 else None,
            "fraction": ideal / seconds if stepped and seconds > 0 else None}


def total_breakdown(rows: dict, seconds: float) -> dict:
    """The job's row: its whole wall time (the stages', and reading the scene, the device's
    start and the quality gates), its stages' particle-steps at their plain rates."""
    ps = sum(r["particle_steps"] for r in rows.values())
    stepping = sum(r["stepping_seconds"] for r in rows.values())
    ideal = sum(r["particle_steps"] / r["plain_rate"] for r in rows.values() if r["plain_rate"])
    return breakdown_row(seconds, ps, stepping, ideal)


class Cancelled(Exception):
    """A run stopped at a step boundary because ``stop()`` said so."""

    def __init__(self, stage: str):
        super().__init__(f"canceled during {stage}")
        self.stage = stage
