"""``grfsim paper`` with its bodies side by side: each stage that steps (the cure, the
settle, each protocol's test) runs every body in one simulation (``grfsim.stages.together``),
the default on a GPU, where a thesis-scale body (~4,700 particles) is bound by launches.
The fill, the cut, the force balance and the linear response stay per body.  Each body's
results match its solo run's to rounding (docs/design.md, "Bodies together")."""
from __future__ import annotations

import time

from .. import isotropy, stages
from .paper_body import base_document, finish_body
from ..pipeline import Result, fill_stage, linear_stage
from ..scene import Scene
from ..stages import Ticker
from ..stages.together import compression_together, cure_together, settle_together


def run_together(jobs: list[dict], device: str) -> list[dict]:
    """The summaries of ``jobs`` (``paper_body.body_job`` records), their stages run together."""
    t0 = time.perf_counter()
    scenes = [Scene.from_dict(base_document(j["scene"])) for j in jobs]
    results = [Result(scene=s, device=device) for s in scenes]
    bodies = [fill_stage(s, r, None, device, Ticker()) for s, r in zip(scenes, results)]
    kw = dict(integrator=scenes[0].integrator, device=device, precision=scenes[0].precision)
    t = time.perf_counter()
    for r, (body, cure) in zip(results, cure_together(bodies, [s.cure for s in scenes], **kw)):
        r.cure, r.bodies["cure"] = cure, body
    _share(results, "cure", time.perf_counter() - t)
    for s, r in zip(scenes, results):
        r.specimens = stages.cut(r.body, s.cut)
    t = time.perf_counter()
    for r, settled in zip(results, settle_together([r.specimens for r in results], **kw)):
        r.settled = settled
    for s, r in zip(scenes, results):
        linear_stage(s, r, device, Ticker(), kw)
        r.isotropy = isotropy.report(None, r.body, r.specimens)
    _share(results, "linear", time.perf_counter() - t)
    tests = {}
    for p in jobs[0]["protocols"]:
        doc = jobs[0]["scene"]
        spec = Scene.from_dict({**doc, "test": {**doc["test"], "protocol": p}}).test
        t = time.perf_counter()
        tests[p] = compression_together([r.specimens for r in results], spec,
                                        settled=[r.settled for r in results], **kw)
        _share(results, f"test_{p}_together", time.perf_counter() - t)
    return [finish_body(j, r, lambda scene, b=b: tests[scene.test.protocol][b], t0)
            for b, (j, r) in enumerate(zip(jobs, results))]


def _share(results: list[Result], stage: str, seconds: float) -> None:
    """A stage run together: each body's record holds the whole stage's time."""
    for r in results:
        r.seconds[stage] = seconds
