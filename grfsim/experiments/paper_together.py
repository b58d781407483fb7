"""``grfsim paper`` with its bodies side by side: each stage that steps (the cure, the
settle, each protocol's test) runs every body in one simulation (``Stage.together``,
``grfsim.stages.together``), the default on a GPU, where a thesis-scale body (~4,700
particles) is bound by launches.  The fill, the cut, the force balance and the linear
response stay per body.  Each body's results match its solo run's to rounding
(docs/design.md, "Bodies together")."""
from __future__ import annotations

import time

from ..pipeline import Result, breakdown_row
from ..scene import Scene
from ..stages import BY_NAME, STAGES, Job, Meter, Ticker
from .paper_body import base_document, finish_body


def run_together(jobs: list[dict], device: str) -> list[dict]:
    """The summaries of ``jobs`` (``paper_body.body_job`` records), their stages run together."""
    t0 = time.perf_counter()
    scenes = [Scene.from_dict(base_document(j["scene"])) for j in jobs]
    meter = Meter()  # one for all: the bodies step together

    def ticker(phase):
        return Ticker(meter=meter)

    runs = [Job(s, Result(scene=s, device=device), device, ticker, meter=meter) for s in scenes]
    for stage in STAGES:
        _stage(stage, [r for r in runs if stage.asked(r.scene)], meter)
    results = [r.result for r in runs]
    tests = {}
    for p in jobs[0]["protocols"]:
        doc = jobs[0]["scene"]
        scene = Scene.from_dict({**doc, "test": {**doc["test"], "protocol": p}})
        todo = [Job(scene, Result(scene=scene, device=device, specimens=r.specimens, settled=r.settled), device,
                    ticker, meter=meter) for r in results]
        before, t = meter.totals(), time.perf_counter()
        BY_NAME["test"].together(todo)
        tests[p] = [j.result.test for j in todo]
        _share(results, f"test_{p}_together", time.perf_counter() - t, meter, before, f"test_{p}")
    return [finish_body(j, r, lambda scene, ticker, b=b: tests[scene.test.protocol][b], t0)
            for b, (j, r) in enumerate(zip(jobs, results))]


def _stage(stage, runs: list[Job], meter: Meter) -> None:
    """One stage of every run: together where the stage has an ensemble variant (each body's
    record holds the whole stage's time and breakdown row), else body by body."""
    if not runs:
        return
    if stage.together is None:
        for r in runs:
            before, t = meter.totals(), time.perf_counter()
            stage.run(r)
            meter.close()
            r.result.seconds[stage.name] = time.perf_counter() - t
            _row(r.result, stage.name, r.result.seconds[stage.name], meter, before)
        return
    before, t = meter.totals(), time.perf_counter()
    stage.together(runs)
    _share([r.result for r in runs], stage.name, time.perf_counter() - t, meter, before, stage.name)


def _share(results: list[Result], stage: str, seconds: float, meter: Meter, before: tuple, row: str) -> None:
    meter.close()
    for r in results:
        r.seconds[stage] = seconds
        _row(r, row, seconds, meter, before, together=True)


def _row(res: Result, name: str, seconds: float, meter: Meter, before: tuple, together: bool = False) -> None:
    """The stage's breakdown row (``pipeline.breakdown_row``): the stepping since ``before``;
    ``together``: the whole ensemble's, shared by its bodies."""
    row = breakdown_row(seconds, *(a - b for a, b in zip(meter.totals(), before)))
    res.breakdown.setdefault("stages", {})[name] = {**row, "together": together}
