"""The fill stage: a scene's fill (GRF or close pack) and the body derived from it."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from ..body import Body
from ..contacts import contacts_per_particle
from ..errors import InputError, LimitError
from ..fill import Fill, close_pack, grf, make_body
from ..fill.properties import material_args
from ..fill.distribution import report as distribution_report
from ..regions import make_region
from ..h5body import write_body
from ..scene import Scene
from .driver import Ticker
from .protocol import Job


def fill(scene: Scene, device: str | None = None, progress=None, ticker: Ticker | None = None) -> tuple[Fill, Body]:
    """Run the scene's fill (GRF or close pack) and derive the body's properties (SPEC
    section 4).  ``progress(k, M)`` after each batch of trials."""
    spec = scene.fill
    if spec.method == "body":
        raise ValueError("fill.method 'body' has no fill to run: load the body instead")
    ticker = ticker or Ticker(progress)
    limits = ticker.limits
    region = make_region(spec.region.model_dump())
    if spec.method == "grf":
        dist = spec.distribution()  # a target size distribution (grfsim.fill.distribution), or None
        seq = dist.sequence(region.measure, region.dim) if dist is not None else None
        f = grf(region, spec.r1, spec.alpha, spec.o_max, spec.max_rejections, scene.seed,
                rejection_count=spec.rejection_count, sampling=spec.sampling,
                device=device or scene.device, progress=ticker.tick, max_particles=limits.max_particles, radii=seq)
        if dist is not None:
            f.stats = replace(f.stats, distribution=distribution_report(dist, f.radius, len(seq), region.dim,
                                                                        region.measure))
    else:
        f = close_pack(region, radius=spec.radius, count=spec.count, max_particles=limits.max_particles)
    m = scene.material
    body = make_body(f, **material_args(m), r_ref=getattr(spec, "r1", None))
    f.stats = replace(f.stats, contacts_per_particle=contacts_per_particle(body))
    body.meta["fill"] = f.stats
    return f, body


def run_fill(job: Job) -> None:
    """The job's first body: the one given (``job.body``), the one ``fill.path`` names, or the
    scene's fill; its statistics on the result."""
    scene, res, body = job.scene, job.result, job.body
    ticker = job.ticker("fill")
    if body is None and scene.fill.method == "body":
        if scene.fill.path is None:
            raise InputError("fill.from_job", "a body from an earlier job is resolved by the job service, "
                                              "not by grfsim.run: pass body=... or fill.path")
        from ..h5body import load_body

        body = load_body(scene.fill.path)
    if body is not None:
        if body.dim != scene.dimension:
            raise InputError("dimension", f"the scene is {scene.dimension}D but the starting body is {body.dim}D")
        cap = ticker.limits.max_particles
        if cap is not None and body.n > cap:
            raise LimitError("fill", f"the starting body holds {body.n} particles, over the limit of {cap}",
                             body.n, cap)
    else:
        f, body = fill(scene, device=job.device, ticker=ticker)
        res.fill = f.stats
        res.fill_rejections_before = f.rejections_before
    res.bodies["fill"] = body


def write_fill_stats(g, stats, rejections_before=None) -> None:
    """A fill's statistics (``FillStats``) as attributes, its acceptance curve and the
    rejections before each particle as datasets."""
    stats = stats.to_dict() if hasattr(stats, "to_dict") else stats
    for k, v in stats.items():
        if isinstance(v, (int, float, str, np.integer, np.floating)):
            g.attrs[k] = v
        elif k in ("distribution", "lattice"):  # a size distribution's report; a periodic pack's lattice
            g.attrs[k] = json.dumps(v)
    curve = stats.get("acceptance_curve")
    if curve:
        c = g.create_group("acceptance_curve")
        c.create_dataset("rejections", data=np.asarray(curve["rejections"], dtype=np.int64))
        c.create_dataset("accepted", data=np.asarray(curve["accepted"], dtype=np.int64))
    if rejections_before is not None:
        g.create_dataset("rejections_before", data=np.asarray(rejections_before, dtype=np.int64))


def write_fill(f, res) -> None:
    """/fill: the body after the fill, and the fill's statistics where it ran."""
    g = f.create_group("fill")
    write_body(g.create_group("particles"), res.bodies["fill"])
    if res.fill is not None:
        write_fill_stats(g, res.fill, res.fill_rejections_before)


def fill_line(res) -> str:
    return f"n = {res.fill.n}, packing fraction {res.fill.packing_fraction:.4f}" if res.fill else ""


def fill_summary(res) -> dict | None:
    return {"n": res.fill.n, "packing_fraction": res.fill.packing_fraction} if res.fill else None

