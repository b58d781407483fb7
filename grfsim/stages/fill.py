"""The fill stage: a scene's fill (GRF or close pack) and the body derived from it."""
from __future__ import annotations

from dataclasses import replace

from ..body import Body
from ..contacts import contacts_per_particle
from ..fill import Fill, close_pack, grf, make_body
from ..fill.properties import material_args
from ..fill.distribution import report as distribution_report
from ..regions import make_region
from ..scene import Scene
from .driver import Ticker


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
