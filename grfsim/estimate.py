"""The work a scene asks for, estimated before any work is done (no fill, no Warp, a fixed
number of float operations whatever the scene's size), and checked against ``Limits``.

    est = estimate(scene)          # Estimate: particles, trials, steps per stage, bytes
    check(scene, limits)           # raises LimitError(field, message, estimate, limit)

Every figure is meant to be at or above what the run will do, so that a job the check
accepts stays inside its limits; the stages check the true counts again as they run.

**GRF particles.**  Particle i has radius r_i = r1 alpha^(i-1); a trial centre is rejected
within s (r_i + r_new) of a placed centre i (s = 1 - O_max), or outside the region.  Two
bounds, the smaller is the estimate:

- *Geometric* (a hard bound): the balls of radius s r_i about the centres are disjoint
  (D_ij >= s (r_i + r_j)) and lie in the region grown by s r1, so
  kappa s^d sum_i r_i^d <= |R + B(s r1)| (kappa = pi in 2D, 4 pi / 3 in 3D).  With alpha = 1 it
  bounds n at |R + B(s r1)| / (kappa (s r1)^d); with alpha < 1 the sum converges and bounds n only
  when its limit, kappa (s r1)^d / (1 - alpha^d), exceeds the grown region.
- *Rejection budget* (the fill stops after M = max_rejections): with n - 1 particles placed and
  radii no smaller than rho = r_n, the rejection zones hold Lambda = kappa s^d sum_j (r_j + rho)^d
  and lie in the region grown by 2 s r1 (measure V).  A trial is accepted with probability at
  most p = nu exp(-Lambda / V) (nu: the region's share of its bounding box when trials are drawn
  in the box): exp(-Lambda / V) is the vacancy of zones of that measure placed at random
  (Boolean model), and a fill's centres, kept apart, overlap their zones less than random ones
  do, so they leave less room.  Total counting: the expected rejections before the n-th
  acceptance are sum_i (1 - p_i) / p_i, taken here from below (a step sum over 64 blocks of an
  increasing function); the estimate is the largest n whose expected rejections fit in M.
  Consecutive counting: the fill stops at a particle count where M + 1 rejections in a row
  become likely; the estimate is the first n with (1 - p_n)^(M+1) >= 1/2, plus 64 (passing each
  later count has chance <= 1/2).  tests/test_estimate.py checks both against real fills.

**Trials** (the fill's draws): total counting, M + n + 1 (every trial is an acceptance or a
counted rejection); consecutive, the expected sum_i min(1 / p_i, M + 1) from above; with
``sampling = 'region'`` draws outside the region are extra, 1 / nu of the trials.

**Close pack.**  By radius: the hexagonal (fcc in 3D) Voronoi cells of the kept centres are
disjoint and lie in the region grown by their circumradius (2 r / sqrt 3; sqrt 2 r), so
n <= |R + B(c r)| / cell (2 sqrt 3 r^2; 4 sqrt 2 r^3).  By count: the count plus twice the
boundary's share of that bound (the radius search lands within one boundary row of it).

**Steps.**  The cure runs at most ``cure.max_steps``; the settle before a quasi-static test, a
default cure's ``max_steps``.  The test runs ``loading_duration`` (stages) over the engine's
step: dt = 2 pi / steps_per_period / omega0, omega0 = sqrt(2 k_max / m0) with the wall contact
(SPEC section 2), shortened by the band-slope ratio, by the damping rule rate dt <= 1 (rate =
c_max / m0) and by the network-damping rule net dt <= 1.5, net taken as NETWORK_FACTOR times
the pair rate (the engine finds it by power iteration on the body, which the estimate does
not have; the factor is measured, and above every body measured).  The body is represented by 65 particles
with the fill's radii (smallest r_n of the particle estimate) and the scene's material.

**Memory**: the engine's bytes per particle (``ENGINE_BYTES``, measured 176-353 B in 2D and
253-676 B in 3D by bench/step.py, from both sides of the lists to each pair once,
bench/RESULTS.md), grown with the attraction ratio's share
of neighbours; the fill's cell grid, buffers and host copies; the close pack's lattice; the
test's curves and the cure's history on the host.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from .errors import InputError, LimitError
from .estimate_fill import PROXY, close_pack_estimate, grf_estimate, proxy_radii, size_distribution_estimate
from .limits import ENV, Limits
from .regions import region_measures

# bytes per particle of a simulation (positions, velocities, RK2 stages, neighbour lists, cell
# sort, each pair once's half list and pair buffer), at the default attraction ratio 1.5:
# above the measured 309-353 (2D) and 676 (3D) with each pair once, 176 and 253 without
ENGINE_BYTES = {2: 384, 3: 768}
CURVE_BYTES = 7 * 32  # per test sample and specimen: seven curves of Python floats
HISTORY_BYTES = 512  # per cure check: one history record
# the dashpot network's decay rate over one pair's (the engine's network_damping_rate with a
# wall, over c_max / m0): measured 4.0-6.6 on GRF and close-pack bodies in 2D and 3D at the
# default attraction ratio 1.5, 14.7 at 3.0 (tests/test_estimate.py); grown as (ratio / 1.5)^(d/2)
NETWORK_FACTOR = 8.0


@dataclass(frozen=True)
class Estimate:
    """The work of a scene.  ``particles``: the largest body a stage simulates (the fill's,
    or the test's specimens side by side); ``body``: the fill's particles; ``trials``: the
    fill's draws; ``steps``: per stage ('cure', 'settle', 'test'); ``bytes``: the largest
    stage's memory; ``fields``: the scene field that sets each figure (for messages);
    ``dt``: the test's step (non-dimensional) and what limits it; ``causes``: per figure,
    what sets it where that is not its field (for messages).  ``math.inf`` where a figure has
    no bound."""

    particles: float
    body: float
    trials: float = 0.0
    steps: dict[str, float] = field(default_factory=dict)
    bytes: float = 0.0
    fields: dict[str, str] = field(default_factory=dict)
    dt: tuple[float, str] | None = None
    causes: dict[str, str] = field(default_factory=dict)
    output_bytes: float = 0.0  # the trajectory's ([output]): frames of every dynamic stage, uncompressed

    def to_dict(self) -> dict:
        return {"particles": self.particles, "body": self.body, "trials": self.trials, "steps": dict(self.steps),
                "bytes": self.bytes, "fields": dict(self.fields), "output_bytes": self.output_bytes}


def check(scene, limits: Limits | None, *, body=None, source=None) -> Estimate:
    """``estimate`` and raise ``LimitError`` for the first figure over its limit (particles,
    trials, steps of each stage, bytes).  ``limits`` None: nothing is checked."""
    est = estimate(scene, body=body, source=source)
    for err in violations(est, limits):
        raise err
    return est


def violations(est: Estimate, limits: Limits | None) -> list[LimitError]:
    """One LimitError per figure of ``est`` over its limit."""
    if limits is None:
        return []
    out = []

    def over(value, limit, what, fld, name, cause=None):
        if limit is not None and not value <= limit:
            why = f"; {cause}" if cause else ""
            out.append(LimitError(fld, f"about {_fmt(value)} {what}, over the limit of {_fmt(limit)} "
                                       f"({name}, {ENV[name]}){why}", float(value), float(limit)))

    over(est.particles, limits.max_particles, "particles", est.fields.get("particles", "fill"), "max_particles")
    over(est.trials, limits.max_trials, "fill trials", est.fields.get("trials", "fill.max_rejections"), "max_trials")
    for stage, n in est.steps.items():
        over(n, limits.max_steps, f"{stage} steps", est.fields.get(stage, stage), "max_steps", est.causes.get(stage))
    over(est.bytes, limits.max_bytes, "bytes of memory", est.fields.get("bytes", "fill"), "max_bytes")
    over(est.output_bytes, limits.max_output_bytes, "bytes of trajectory", "output.every", "max_output_bytes",
         "take frames less often (output.every)")
    return out


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "unbounded (no finite bound)"
    return f"{x:.3g}" if x >= 1e6 else f"{int(math.ceil(x))}"


# ---- the estimate ---------------------------------------------------------------------------------
def estimate(scene, *, body=None, source=None) -> Estimate:
    """The work ``scene`` (a ``grfsim.Scene``) asks for.  A scene that starts from a body
    (``fill.method = 'body'``) needs it: ``body`` (a ``grfsim.Body``) or ``source`` (the
    earlier job's scene and particle count, ``(scene, n)``, the job service's view)."""
    dim = scene.dimension
    f = scene.fill
    flds = {}
    trials, fill_bytes = 0.0, 0.0
    if f.method == "grf":
        bounds = grf_estimate if f.radii is None else size_distribution_estimate
        n, trials, fill_bytes = bounds(f, dim, scene.device)
        radii = proxy_radii(f, dim, n)
        proxy = _proxy(scene, radii, r_ref=f.r1)
        flds["particles"] = "fill.region"
        flds["trials"] = "fill.max_rejections"
    elif f.method == "close_pack":
        n, r, fill_bytes = close_pack_estimate(f, dim)
        proxy = _proxy(scene, np.full(PROXY, r))
        flds["particles"] = "fill.count" if f.count is not None else "fill.radius"
    else:
        n, proxy = _source_body(scene, body, source)
        flds["particles"] = "fill.from_job" if f.from_job is not None else "fill.path"
    steps, test_n, dt, plans = _steps(scene, n, proxy, flds)
    particles = max(n, test_n)
    if test_n > n:
        flds["particles"] = "cut.angles"
    sim = particles * ENGINE_BYTES[dim] * max(1.0, (scene.material.attraction_ratio / 1.5) ** dim)
    host = {}  # what the stages keep on the host beside the simulation
    if scene.cure is not None:
        host["cure.check_every"] = (scene.cure.max_steps / scene.cure.check_every + 1) * HISTORY_BYTES
    if scene.test is not None and scene.cut is not None:
        host["test.samples"] = min(scene.test.samples, steps.get("test", 0.0) + 1) * len(scene.cut.angles) * CURVE_BYTES
    flds["bytes"] = max([(sim, flds["particles"]), (fill_bytes, "fill.region")] + [(v, k) for k, v in host.items()])[1]
    causes = {"test": _smallest_cause(f, proxy, n)} if f.method == "grf" and "test" in steps else {}
    return Estimate(particles=particles, body=n, trials=trials, steps=steps,
                    bytes=max(sim, fill_bytes) + sum(host.values()), fields=flds, dt=dt,
                    causes={k: v for k, v in causes.items() if v},
                    output_bytes=trajectory_bytes(scene, plans, n, test_n))


FRAME_VECTORS = 3  # a frame's per-particle rows: position, velocity, force (float64)


def trajectory_bytes(scene, plans: dict, n: float, test_n: float) -> float:
    """The trajectory's size, uncompressed: a frame is taken at a sample, at most one every
    ``output.every`` steps, and at each run's start and end, so a stage's run writes at most
    min(steps / every, samples) + 2 frames of FRAME_VECTORS float64 rows a particle.
    ``plans``: each stage's ``stages.Steps`` (its steps, runs and samples)."""
    out = scene.output
    if out is None or (out.every is None and out.every_seconds is None):
        return 0.0
    total = 0.0
    for plan in plans.values():
        if plan.samples is None:  # (a share with no trajectory)
            continue
        frames = min(plan.samples, plan.count / out.every if out.every is not None else math.inf) + 2
        total += plan.runs * frames * max(n, test_n) * scene.dimension * 8 * FRAME_VECTORS
    return total


def _smallest_cause(f, proxy, n: float) -> str | None:
    """Why a GRF body's test takes so many steps when its smallest particle sets the step: the
    radius the series reaches (the step shrinks with the particle, dt ~ sqrt(m / k))."""
    if proxy is None or isinstance(proxy, Exception):
        return None
    r = np.asarray(proxy.radius, dtype=np.float64)
    r_min, r_max = float(np.min(r)), float(np.max(r))
    if not r_min < 0.1 * r_max:
        return None
    series = "the series r1 alpha^(i-1)" if f.radii is None else "the size distribution's sequence"
    return (f"the smallest particle sets the step: {series} reaches r_n = {r_min:.3g} (r1 = {r_max:.3g}) by the "
            f"fill's estimate of {_fmt(n)} particles, and a particle's step shrinks with its size; bound the "
            "series: fewer particles (fill.max_rejections, a smaller region), fill.alpha nearer 1, or fill.radii "
            "with a min_radius")


def _source_body(scene, body, source):
    """(particles, proxy body) of a scene that starts from a body."""
    if body is not None:
        idx = np.unique(np.r_[np.linspace(0, body.n - 1, PROXY).astype(int), np.argmin(body.radius),
                              np.argmax(body.radius)])
        from .stages import subset

        keep = np.zeros(body.n, dtype=bool)
        keep[idx] = True
        return float(body.n), subset(body, keep, body.position[keep], body.velocity[keep], {})
    if source is None:
        return math.inf, None
    src_scene, n = source
    radii = proxy_radii(src_scene.fill, src_scene.dimension, n) if src_scene.fill.method == "grf" else \
        np.full(PROXY, close_pack_estimate(src_scene.fill, src_scene.dimension)[1])
    return float(n), _proxy(src_scene, radii, r_ref=getattr(src_scene.fill, "r1", None))


def _proxy(scene, radii: np.ndarray, r_ref: float | None = None):
    """A small body with the given radii (fill order) and the scene's material, made by the
    fill's own rule (make_body): it stands for the body in the step estimate."""
    from .fill import make_body
    from .fill.properties import material_args

    m = scene.material
    radii = np.maximum(np.asarray(radii, dtype=np.float64), np.finfo(np.float64).tiny)
    pos = np.zeros((len(radii), scene.dimension))
    pos[:, 0] = np.cumsum(2.0 * radii)  # apart (only the material matters)
    try:
        with np.errstate(all="ignore"):
            return make_body(SimpleNamespace(position=pos, radius=radii, stats={}), **material_args(m), r_ref=r_ref)
    except InputError as e:  # masses or constants past float64's range: no step estimate
        return e


# ---- steps ------------------------------------------------------------------------------------------
def _steps(scene, n: float, proxy, flds: dict) -> tuple[dict, float, tuple | None, dict]:
    """(steps per stage, particles of the test's body, (test dt, what limits it), each
    stage's ``Steps`` by key): each stage's own share (``Stage.steps``), in the pipeline's
    order."""
    from .stages import STAGES, EstimateInputs

    inputs = EstimateInputs(n=n, proxy=proxy, test_steps=_test_steps)
    steps, plans = {}, {}
    for stage in STAGES:
        if stage.steps is not None and stage.asked(scene):
            for key, plan in stage.steps(scene, inputs).items():
                steps[key], flds[key], plans[key] = plan.count, plan.field, plan
    cut = scene.cut
    if scene.test is None or cut is None:
        return steps, 0.0, None, plans
    share = cut.width * cut.height * ((cut.depth or cut.width) if scene.dimension == 3 else 1.0)
    test_n = n * min(1.0, share / _body_measure(scene, n, proxy if inputs.usable else None)) * len(cut.angles) \
        if math.isfinite(n) else n
    return steps, test_n, inputs.dt, plans


def _body_measure(scene, n, proxy) -> float:
    """The body's area or volume: the region's, or for a body from an earlier job the
    particles' own (from the stand-in body's radii)."""
    f = scene.fill
    if f.method in ("grf", "close_pack"):
        return max(region_measures(f.region, 1.0)[0], 1e-300)
    r = np.asarray(proxy.radius) if proxy is not None else np.ones(1)
    unit = math.pi if scene.dimension == 2 else 4.0 / 3.0 * math.pi
    return max(float(n) * unit * float(np.mean(r ** scene.dimension)), 1e-300)  # the particles' own measure


def _test_steps(scene, proxy) -> tuple[float, tuple]:
    """Steps of the compression test and its step (non-dimensional, limited by)."""
    from . import laws
    from .engine import band_slope_ratio
    from .stages import THESIS_DAMPING_RATIO, loading_duration, thesis_damping
    from .units import units_for

    test, cut = scene.test, scene.cut
    body = proxy
    if test.protocol == "thesis":  # the thesis code's damping
        body = thesis_damping(body, THESIS_DAMPING_RATIO)
    with np.errstate(all="ignore"):
        heights = [cut.height + 2.0 * float(np.max(body.radius))]
        duration = loading_duration(test, body, heights)
        u = units_for(body, [None])  # the walls: rigid, the particle's k_c
        force = laws.of(body).default_force(body)
        dt, limited = 2.0 * math.pi / scene.integrator.steps_per_period, "stiffness"
        ratio = band_slope_ratio(body, force, u)
        if ratio > 1.0 + 1e-9:
            dt, limited = dt / math.sqrt(ratio), "band slope"
        c_max = max(float(np.max(body.material(c))) for c in ("c_c", "c_t") if c == "c_c" or c in force.fields)
        rate = max(c_max / u.damping, laws.of(body).damping_rate(body, force, u))  # masses in m0 are >= 1
        if rate * dt > 1.0:
            dt, limited = 1.0 / rate, "damping"
        if rate > 0 and rate * dt > 0.05:
            net = NETWORK_FACTOR * max(1.0, scene.material.attraction_ratio / 1.5) ** (scene.dimension / 2) * rate
            if net * dt > 1.5:
                dt, limited = 1.5 / net, "damping"
        t_end = duration * u.omega0
        total = math.ceil(t_end / dt) if math.isfinite(t_end / dt) else math.inf
    if not (total >= 0):
        total = math.inf
    return float(total), (dt, limited)
