"""The cure, the settle and the compression test of several bodies in one simulation
(``grfsim.engine.Ensemble``), each body as its own stage would run it alone: its own step,
drag, stop, walls, test duration and samples.  ``grfsim paper`` runs its bodies so on a GPU,
where small bodies are bound by launches.  Results match the solo stages' to rounding
(docs/design.md, "Bodies together")."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..body import Body
from ..errors import InputError
from ..engine import integrators
from ..engine.ensemble import Ensemble
from ..engine.layers import LayerMeans
from ..scene import Cure, Integrator, Test
from .compression import (THESIS_DAMPING_RATIO, CompressionResult, CurveRecorder, Settled, SpecimenFrame,
                          compression_result, loading_duration, loading_walls, resolve_damping, side_by_side,
                          thesis_damping)
from .cure import (CureResult, at_rest, continue_in_float64, cure, cure_method, cure_precision, cure_result, cure_skin,
                   resolve_method, slowest_mode_damping, stalled)
from .driver import Ticker
from .linear import run_linear
from .secants import beside_dynamic
from ..units import units_for


@dataclass
class _Member:
    """What a stage's result reads of its simulation, for one body of an ensemble."""

    units: object
    dt: float  # non-dimensional, its own units
    dt_limited_by: str


def _member(ens: Ensemble, b: int) -> _Member:
    return _Member(ens.member_units[b], ens.choices[b].dt, ens.limited_by[b])


def cure_together(bodies: list[Body], specs: list[Cure], *, integrator: Integrator | None = None,
                  device: str | None = "auto", precision: str = "float32",
                  ticker: Ticker | None = None) -> list[tuple[Body, CureResult]]:
    """``stages.cure`` of each body (its own spec: the damped method, one check_every and
    max_steps for all), in one simulation: a body at rest is held while the others go on.
    A body whose float32 cure stalls is held too and, under precision 'auto', goes on alone
    in float64 (as its solo cure does).  Where a spec's method is (or resolves to) FIRE, or
    a body's precision would differ from the stage's (``cure_precision``), each body is cured
    alone."""
    integrator = integrator or Integrator()
    ticker = ticker or Ticker()
    every, limit = specs[0].check_every, specs[0].max_steps
    specs = [resolve_method(s, b.n) for s, b in zip(specs, bodies)]
    if any(cure_method(s, integrator).minimiser or cure_precision(b, s, precision) != precision
           for s, b in zip(specs, bodies)):  # (an ensemble runs dynamics in one precision: one at a time)
        return [cure(b, s, integrator=integrator, device=device, precision=precision, ticker=ticker)
                for b, s in zip(bodies, specs)]
    if not all(s.method == "damped" and s.check_every == every and s.max_steps == limit for s in specs):
        raise InputError("cure", "bodies cured together need the damped method and one check_every and max_steps")
    ticker.check_steps("cure.max_steps", limit, "the cure")
    zetas = [slowest_mode_damping(b) if s.background_damping == "auto" else float(s.background_damping)
             for b, s in zip(bodies, specs)]
    drags = [2.0 * z * units_for(b).omega0 if s.accelerator == "background" else None
             for b, s, z in zip(bodies, specs, zetas)]
    skins = {cure_skin(s, integrator, integrators.get(integrator.method)) for s in specs}
    if len(skins) > 1:
        raise InputError("cure.skin", "bodies cured together need one skin")
    ens = Ensemble(bodies, drags=drags, device=device, precision=precision, method=integrator.method,
                   steps_per_period=integrator.steps_per_period, skin=skins.pop())
    t0 = time.perf_counter()
    nb = len(bodies)
    histories, reasons, ends = [[] for _ in bodies], ["step_limit"] * nb, [None] * nb

    def record(ds, done):
        residuals = [np.max(np.linalg.norm(f, axis=1)) / (np.max(b.k_c) * u.D0) if f.size else 0.0
                     for f, b, u in zip(ens.member_forces(elastic=True), bodies, ens.member_units)]
        for b, d in enumerate(ds):
            if ens.held[b]:
                continue
            u = ens.member_units[b]
            histories[b].append({"step": done, "kinetic_per_particle": d.kinetic / bodies[b].n / (u.m0 * u.velocity**2),
                                 "max_speed": d.max_speed / u.velocity, "elastic": d.elastic,
                                 "max_force": float(residuals[b])})
            reason = at_rest(histories[b], specs[b]) if done > 0 else None
            if reason is None and done > 0 and precision == "float32" and stalled(histories[b], specs[b]):
                reason = "stalled"
            if reason:
                reasons[b], ends[b] = reason, done
                ens.hold(b)

    record(ens.member_diagnostics(), 0)
    done = 0
    while done < limit and not ens.held.all():
        n = min(every, limit - done)
        ticker.advance(ens, n, done, limit)
        done += n
        ds = ens.member_diagnostics()
        ens.check_members(ds)
        record(ds, done)
        ticker.tick(done, limit)
    seconds = time.perf_counter() - t0
    outs = ens.member_bodies()
    out = [(outs[b], cure_result(body, outs[b], _member(ens, b), reasons[b], ends[b] or done, histories[b],
                                  specs[b], zetas[b], seconds)) for b, body in enumerate(bodies)]
    for _, res in out:
        res.precision = precision
    ticker.done_with(ens)  # (the breakdown's plain step rate: after the results are taken)
    return [continue_in_float64(o, res, spec, integrator, device, ticker) for (o, res), spec in zip(out, specs)]


def settle_together(specimen_sets: list[list[Body]], relax: Cure | None = None, *,
                    integrator: Integrator | None = None, device: str | None = "auto", precision: str = "float32",
                    ticker: Ticker | None = None) -> list[Settled]:
    """``stages.settle`` of each body's specimens, in one simulation."""
    sides = [side_by_side(s) for s in specimen_sets]
    specs = [resolve_damping(relax or Cure(), s) for s in specimen_sets]
    cured = cure_together([b for b, _ in sides], specs, integrator=integrator, device=device, precision=precision,
                          ticker=ticker)
    return [Settled(body, offsets, result, list(s))
            for (body, result), (_, offsets), s in zip(cured, sides, specimen_sets)]


def compression_together(specimen_sets: list[list[Body]], spec: Test, *, integrator: Integrator | None = None,
                   device: str | None = "auto", precision: str = "float32", settled: list | None = None,
                   ticker: Ticker | None = None) -> list[CompressionResult]:
    """``stages.compression_test`` of each body's specimens (all of one protocol), in one
    simulation: each body's walls close over its own duration, sampled on its own schedule."""
    if spec.platen != "walls":
        raise InputError("test.platen", f"{spec.platen!r} platens are tested one body at a time (not together): "
                                        "run the bodies apart, or use test.platen = 'walls'")
    integrator = integrator or Integrator()
    ticker = ticker or Ticker()
    sets = [list(s) for s in specimen_sets]
    if spec.protocol == "thesis":
        sets = [[thesis_damping(x, THESIS_DAMPING_RATIO) for x in s] for s in sets]
        settled = None
    elif spec.settles and settled is None:
        settled = settle_together(sets, integrator=integrator, device=device, precision=precision, ticker=ticker)
    plans = [_plan(s, spec, None if settled is None else settled[k]) for k, s in enumerate(sets)]
    ens = Ensemble([p["body"] for p in plans], walls=[p["walls"] for p in plans],
                   wall_groups=[p["groups"] for p in plans], device=device, precision=precision,
                   method=integrator.method, steps_per_period=integrator.steps_per_period, skin=integrator.skin)
    first = ens.member_diagnostics()
    for k, p in enumerate(plans):
        p["steps"] = int(math.ceil(p["duration"] / ens.body_dt[k]))
        ticker.check_steps("test", p["steps"], f"the {spec.protocol} test")
        p["every"] = max(1, p["steps"] // spec.samples)
        p["dt"] = ens.body_dt[k]
        p["rec"] = CurveRecorder(p["specimens"], p["offsets"], p["frames"], p["walls"], first[k].elastic)
    layers = _layer_means(ens, plans)
    t0 = time.perf_counter()
    _run_tests(ens, plans, layers, ticker)
    seconds = time.perf_counter() - t0
    out = [compression_result(spec, _member(ens, k), p["body"], p["rec"], p["steps"], p["every"], p["relax"],
                              p["duration"], p["walls"], seconds) for k, p in enumerate(plans)]
    ticker.done_with(ens)  # (the breakdown's plain step rate: after the results are taken)
    return out


def _plan(specimens: list[Body], spec: Test, settled: Settled | None) -> dict:
    """One body's test, as ``compression_test`` lays it out."""
    if settled is None:
        body, offsets = side_by_side(specimens)
        relax = None
    else:
        body, offsets, relax = settled.body, settled.offsets, settled.result
    frames = [SpecimenFrame.of(body.position[offsets[g]:offsets[g + 1]], s) for g, s in enumerate(specimens)]
    duration = loading_duration(spec, body, [F.y_top - F.y_bot for F in frames])
    walls = [w for F in frames for w in loading_walls(body, F.y_bot, F.y_top, spec.strain, duration)]
    groups = np.concatenate([np.full(s.n, g, dtype=np.int32) for g, s in enumerate(specimens)])
    return {"body": body, "offsets": offsets, "relax": relax, "frames": frames, "duration": duration,
            "walls": walls, "groups": groups, "specimens": specimens, "done": 0, "reset": False}


def _layer_means(ens: Ensemble, plans: list[dict]) -> LayerMeans:
    """Every body's strain layers in one ``LayerMeans`` (body k's are ``p["layers"]`` of its
    means), each in its body's length unit."""
    sets, scale = [], []
    for k, p in enumerate(plans):
        own = p["rec"].layer_sets(int(ens.offsets[k]))
        p["layers"] = slice(len(sets), len(sets) + len(own))
        sets += own
        scale += [ens.member_units[k].D0] * len(own)
    return LayerMeans(ens, sets, scale)


def _run_tests(ens: Ensemble, plans: list[dict], layers: LayerMeans, ticker: Ticker) -> None:
    """Step the ensemble from event to event: a body's last step of an interval is taken
    after its walls' force sums are reset (the sample's wall forces are that step's, as
    ``sampled_run(last_step_alone=True)`` takes them), then it is sampled; a body whose test
    is done is held."""
    total = max(p["steps"] for p in plans)
    step = 0
    while not ens.held.all():
        events = []
        for k, p in enumerate(plans):
            if ens.held[k]:
                continue
            at = _next_sample(p)
            events.append(at - 1 if not p["reset"] else at)
        nxt = min(events)
        if nxt > step:
            # steps that end only in a reset of some walls' sums are queued, not waited for
            sampled = any(p["reset"] and nxt == _next_sample(p) for k, p in enumerate(plans) if not ens.held[k])
            ticker.advance(ens, nxt - step, step, total, wait=sampled)
            step = nxt
        due = []
        for k, p in enumerate(plans):
            if ens.held[k]:
                continue
            at = _next_sample(p)
            if not p["reset"] and step == at - 1:
                ens.reset_member_walls(k)
                p["reset"] = True
            elif p["reset"] and step == at:
                due.append(k)
        if due:
            _sample(ens, plans, layers, due)
            ticker.tick(step, total)


def _next_sample(p: dict) -> int:
    """The step of a body's next sample: an interval on, or its last step."""
    return p["done"] + min(p["every"], p["steps"] - p["done"])


def _sample(ens: Ensemble, plans: list[dict], layers: LayerMeans, due: list[int]) -> None:
    ds = ens.member_diagnostics(due)
    means = layers.means()
    ens.check_members(ds, due)
    for k, d in zip(due, ds):
        p = plans[k]
        p["done"] = _next_sample(p)
        p["reset"] = False
        if ens.body_dt[k] != p["dt"]:  # its damping bound shortened dt: run to the same end time
            p["dt"] = ens.body_dt[k]
            p["steps"] = p["done"] + max(0, int(math.ceil((p["duration"] - ens.times[k]) / p["dt"])))
        p["rec"].sample(d, means[p["layers"]])
        if p["done"] >= p["steps"]:
            ens.hold(k)


# ---- the ensemble variants of the pipeline's stages (grfsim.stages.STAGES) --------------------------
def cure_jobs(jobs: list) -> None:
    """The cure of every job (``grfsim.stages.Job``) in one simulation."""
    done = cure_together([j.result.body for j in jobs], [j.scene.cure for j in jobs], ticker=jobs[0].ticker("cure"),
                         **jobs[0].kw)
    for j, (body, result) in zip(jobs, done):
        j.result.cure, j.result.bodies["cure"] = result, body


def linear_jobs(jobs: list) -> None:
    """The settle of every job's specimens in one simulation; the balance and the linear
    response per job."""
    settling = [j for j in jobs if j.scene.linear.specimens and j.result.specimens and j.result.settled is None]
    if settling:
        for j, settled in zip(settling, settle_together([j.result.specimens for j in settling],
                                                        ticker=settling[0].ticker("settle"), **settling[0].kw)):
            j.result.settled = settled
    for j in jobs:
        run_linear(j)


def test_jobs(jobs: list) -> None:
    """Every job's test (one protocol, walls) in one simulation."""
    results = [j.result for j in jobs]
    tests = compression_together([r.specimens for r in results], jobs[0].scene.test, ticker=jobs[0].ticker("test"),
                                 settled=[r.settled for r in results] if all(r.settled for r in results) else None,
                                 **jobs[0].kw)
    for j, r, t in zip(jobs, results, tests):
        r.test = t
        if r.linear is not None and r.linear.specimens:
            beside_dynamic(r.linear, t, j.scene.test.strain)
