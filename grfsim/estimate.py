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

**Memory**: the engine's bytes per particle (``ENGINE_BYTES``, measured 133-170 B in 2D and
174-266 B in 3D by bench/step.py, bench/RESULTS.md), grown with the attraction ratio's share
of neighbours; the fill's cell grid, buffers and host copies; the close pack's lattice; the
test's curves and the cure's history on the host.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from .errors import InputError, LimitError
from .limits import ENV, Limits

# bytes per particle of a simulation (positions, velocities, RK2 stages, neighbour lists, cell
# sort), at the default attraction ratio 1.5: above the measured 170 (2D) and 266 (3D)
ENGINE_BYTES = {2: 256, 3: 512}
FILL_BYTES = 192  # the fill's arrays per particle (device, numpy, the result) with room to grow
FILL_CELLS_MAX = 1 << 26  # the fill's cell grid is coarsened to at most this many int32 cells
FILL_BATCH_BYTES = 48  # per trial of its largest batch (2^20 on the CPU, 2^24 on a GPU; total counting: M + 64)
LATTICE_BYTES = 64  # per lattice point the close pack builds (coordinates, rows, the mask)
CURVE_BYTES = 7 * 32  # per test sample and specimen: seven curves of Python floats
HISTORY_BYTES = 512  # per cure check: one history record
# the dashpot network's decay rate over one pair's (the engine's network_damping_rate with a
# wall, over c_max / m0): measured 4.0-6.6 on GRF and close-pack bodies in 2D and 3D at the
# default attraction ratio 1.5, 14.7 at 3.0 (tests/test_estimate.py); grown as (ratio / 1.5)^(d/2)
NETWORK_FACTOR = 8.0
BLOCKS = 64  # blocks of the rejection sums
PROXY = 65  # particles that stand for the body in the step estimate
N_CAP = float(1 << 62)


@dataclass(frozen=True)
class Estimate:
    """The work of a scene.  ``particles``: the largest body a stage simulates (the fill's,
    or the test's specimens side by side); ``body``: the fill's particles; ``trials``: the
    fill's draws; ``steps``: per stage ('cure', 'settle', 'test'); ``bytes``: the largest
    stage's memory; ``fields``: the scene field that sets each figure (for messages);
    ``dt``: the test's step (non-dimensional) and what limits it.  ``math.inf`` where a
    figure has no bound."""

    particles: float
    body: float
    trials: float = 0.0
    steps: dict[str, float] = field(default_factory=dict)
    bytes: float = 0.0
    fields: dict[str, str] = field(default_factory=dict)
    dt: tuple[float, str] | None = None

    def to_dict(self) -> dict:
        return {"particles": self.particles, "body": self.body, "trials": self.trials, "steps": dict(self.steps),
                "bytes": self.bytes, "fields": dict(self.fields)}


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

    def over(value, limit, what, fld, name):
        if limit is not None and not value <= limit:
            out.append(LimitError(fld, f"about {_fmt(value)} {what}, over the limit of {_fmt(limit)} "
                                       f"({name}, {ENV[name]})", float(value), float(limit)))

    over(est.particles, limits.max_particles, "particles", est.fields.get("particles", "fill"), "max_particles")
    over(est.trials, limits.max_trials, "fill trials", est.fields.get("trials", "fill.max_rejections"), "max_trials")
    for stage, n in est.steps.items():
        over(n, limits.max_steps, f"{stage} steps", est.fields.get(stage, stage), "max_steps")
    over(est.bytes, limits.max_bytes, "bytes of memory", est.fields.get("bytes", "fill"), "max_bytes")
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
        n, trials, fill_bytes = _grf(f, dim, scene.device) if f.radii is None else _grf_sequence(f, dim, scene.device)
        radii = _grf_radii(f, dim, n)
        proxy = _proxy(scene, radii, r_ref=f.r1)
        flds["particles"] = "fill.region"
        flds["trials"] = "fill.max_rejections"
    elif f.method == "close_pack":
        n, r, fill_bytes = _close_pack(f, dim)
        proxy = _proxy(scene, np.full(PROXY, r))
        flds["particles"] = "fill.count" if f.count is not None else "fill.radius"
    else:
        n, proxy = _source_body(scene, body, source)
        flds["particles"] = "fill.from_job" if f.from_job is not None else "fill.path"
    steps, test_n, dt = _steps(scene, n, proxy, flds)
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
    return Estimate(particles=particles, body=n, trials=trials, steps=steps,
                    bytes=max(sim, fill_bytes) + sum(host.values()), fields=flds, dt=dt)


# ---- regions ------------------------------------------------------------------------------------
def region_measures(region, scale: float) -> tuple[float, float, callable]:
    """(measure, bounding-box measure, grown(rho)) of a region spec with lengths divided by
    ``scale``; grown(rho) is the measure of the region grown by rho (Steiner's formula; for a
    polygon an upper bound: A + 2 L rho + m pi rho^2, or the grown box if less).  A figure
    past float64's range is math.inf."""
    with np.errstate(all="ignore"):
        area, box, grown = _measures(region, np.float64(scale))

    def grown_by(r):
        with np.errstate(all="ignore"):
            return _real(grown(np.float64(r)))
    return _real(area), _real(box), grown_by


def _real(x) -> float:
    x = float(x)
    return math.inf if math.isnan(x) else x


def _measures(region, scale):
    sh = region.shape
    pi = np.float64(math.pi)

    def L(x):
        return np.float64(x) / scale

    if sh in ("disk", "sphere"):
        a = L(region.radius)
        if sh == "disk":
            return pi * a * a, 4 * a * a, lambda r: pi * (a + r) ** 2
        return 4 / 3 * pi * a**3, 8 * a**3, lambda r: 4 / 3 * pi * (a + r) ** 3
    if sh == "periodic_box":  # a torus: no boundary to grow
        a = np.prod([max(L(h) - L(l), np.float64(0.0)) for l, h in zip(region.min, region.max)])
        return a, a, lambda r: a
    if sh in ("rectangle", "box"):
        e = [max(L(h) - L(l), np.float64(0.0)) for l, h in zip(region.min, region.max)]
        if sh == "rectangle":
            w, h = e
            return w * h, w * h, lambda r: w * h + 2 * (w + h) * r + pi * r * r
        a, b, c = e
        return (a * b * c, a * b * c,
                lambda r: a * b * c + 2 * (a * b + b * c + c * a) * r + pi * (a + b + c) * r * r + 4 / 3 * pi * r**3)
    if sh == "cylinder":
        a, h = L(region.radius), L(region.height)
        return (pi * a * a * h, 4 * a * a * h,
                lambda r: pi * a * a * h + 2 * pi * a * (a + h) * r + pi * (h + pi * a) * r * r + 4 / 3 * pi * r**3)
    v = np.asarray(region.vertices, dtype=np.float64) / scale
    w = np.roll(v, -1, axis=0)
    area = abs(0.5 * np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))
    perim = np.sum(np.hypot(*(w - v).T))
    bw, bh = np.ptp(v, axis=0)
    m = len(v)
    return area, bw * bh, lambda r: min(area + 2 * perim * r + m * pi * r * r, (bw + 2 * r) * (bh + 2 * r))


def _finite_or_inf(x: float) -> float:
    return x if math.isfinite(x) else math.inf


# ---- GRF ----------------------------------------------------------------------------------------
def _grf(f, dim: int, device: str) -> tuple[float, float, float]:
    """(particles, trials, fill bytes) of a GRF fill (see the module)."""
    s = 1.0 - f.o_max
    kappa = math.pi if dim == 2 else 4.0 / 3.0 * math.pi
    area, box, grown = region_measures(f.region, f.r1)
    area, box = _finite_or_inf(area), _finite_or_inf(box)
    big = _finite_or_inf(grown(2.0 * s))
    lna = math.log(f.alpha)
    batch = float(1 << 20 if device == "cpu" else 1 << 24)
    if f.rejection_count == "total":
        batch = min(batch, f.max_rejections + 64.0)
    fill_bytes = FILL_BATCH_BYTES * batch
    if not (math.isfinite(big) and area > 0):
        return math.inf, math.inf, math.inf
    nu = min(1.0, area / box) if f.sampling == "bbox" else 1.0
    n_geom = _grf_geometric(_finite_or_inf(grown(s)), kappa, s, dim, lna)

    def p(i: np.ndarray, rho: np.ndarray) -> np.ndarray:
        """Acceptance bound with i particles placed and the zones of a particle of radius rho
        (r1 units; arrays of one shape)."""
        lam = np.zeros(np.shape(i))
        for k in range(dim + 1):
            lam += math.comb(dim, k) * rho ** (dim - k) * _power_sum(i, k, lna)
        with np.errstate(over="ignore", under="ignore"):
            return nu * np.exp(-kappa * s**dim * lam / big)

    def radius(i):  # of the particle placed when i are placed (r1 units)
        with np.errstate(under="ignore"):
            return np.exp(np.asarray(i, dtype=np.float64) * lna)

    M = float(f.max_rejections)
    if f.rejection_count == "total":
        def rejections(n: float) -> float:
            # steps i in [a, b) place particles of radius r_i >= radius(b - 1) with >= a placed:
            # their zones hold at least Lambda(a, radius(b - 1)), so g_i >= g of that
            edges = np.floor(np.linspace(0.0, n, BLOCKS + 1))
            pi = p(edges[:-1], radius(np.maximum(edges[1:] - 1.0, 0.0)))
            with np.errstate(divide="ignore", over="ignore"):
                g = np.where(pi > 0, (1.0 - pi) / pi, np.inf)
            return float(np.sum(np.diff(edges) * g))

        n = _largest(lambda n: rejections(n) <= M, n_geom)
        trials = M + n + 1.0
    else:
        threshold = -math.expm1(math.log(0.5) / (M + 1.0))
        first = _largest(lambda n: float(p(np.array([n], dtype=np.float64), radius(n))[0]) > threshold, n_geom)
        n = min(first + 64.0, n_geom)
        trials = math.inf
        if math.isfinite(n):
            edges = np.floor(np.linspace(0.0, n, BLOCKS + 1))
            with np.errstate(divide="ignore", over="ignore"):
                per = np.minimum(1.0 / p(edges[1:], radius(edges[:-1])), M + 1.0)
            trials = float(np.sum(np.diff(edges) * per)) + M + 1.0
    if f.sampling == "region":
        trials /= min(1.0, area / box) if box > 0 else 0.0
    cells = min(box / (2.0 * s) ** dim, FILL_CELLS_MAX) if math.isfinite(box) else FILL_CELLS_MAX
    fill_bytes += 4.0 * cells + FILL_BYTES * n
    return n, trials, fill_bytes


def _grf_sequence(f, dim: int, device: str) -> tuple[float, float, float]:
    """(particles, trials, fill bytes) of a fill to a size distribution (``fill.radii``): at
    most the sequence's N; below it, the bounds of ``_grf`` with every radius taken as the
    sequence's smallest r_min for the zones and the disjoint balls (which makes each bound
    larger) and its largest r1 for the region's growth."""
    from .fill.distribution import SizeDistribution  # noqa: F401  (f.distribution() builds one)

    s = 1.0 - f.o_max
    kappa = math.pi if dim == 2 else 4.0 / 3.0 * math.pi
    area0, _, _ = region_measures(f.region, 1.0)
    seq = f.distribution().sequence(area0, dim)
    N = float(len(seq))
    rho = seq.last() / f.r1  # r_min in r1 units
    area, box, grown = region_measures(f.region, f.r1)
    area, box = _finite_or_inf(area), _finite_or_inf(box)
    big = _finite_or_inf(grown(2.0 * s))
    batch = float(1 << 20 if device == "cpu" else 1 << 24)
    if f.rejection_count == "total":
        batch = min(batch, f.max_rejections + 64.0)
    if not (math.isfinite(big) and area > 0 and rho > 0):
        return min(N, math.inf), math.inf, math.inf
    nu = min(1.0, area / box) if f.sampling == "bbox" else 1.0
    n_geom = math.floor(_finite_or_inf(grown(s)) / (kappa * (s * rho) ** dim)) if math.isfinite(grown(s)) else math.inf

    def p(i):
        with np.errstate(over="ignore", under="ignore"):
            return nu * np.exp(-kappa * s**dim * np.asarray(i, np.float64) * (2.0 * rho) ** dim / big)

    M = float(f.max_rejections)
    cap = min(n_geom, N)
    if f.rejection_count == "total":
        def rejections(n: float) -> float:
            edges = np.floor(np.linspace(0.0, n, BLOCKS + 1))
            pi = p(edges[:-1])
            with np.errstate(divide="ignore", over="ignore"):
                g = np.where(pi > 0, (1.0 - pi) / pi, np.inf)
            return float(np.sum(np.diff(edges) * g))

        n = _largest(lambda n: rejections(n) <= M, cap)
        trials = M + n + 1.0
    else:
        threshold = -math.expm1(math.log(0.5) / (M + 1.0))
        n = min(_largest(lambda n: float(p(n)) > threshold, cap) + 64.0, cap)
        trials = math.inf
        if math.isfinite(n):
            edges = np.floor(np.linspace(0.0, n, BLOCKS + 1))
            with np.errstate(divide="ignore", over="ignore"):
                per = np.minimum(1.0 / p(edges[1:]), M + 1.0)
            trials = float(np.sum(np.diff(edges) * per)) + M + 1.0
    if f.sampling == "region":
        trials /= min(1.0, area / box) if box > 0 else 0.0
    cells = min(box / (2.0 * s) ** dim, FILL_CELLS_MAX) if math.isfinite(box) else FILL_CELLS_MAX
    return n, trials, FILL_BATCH_BYTES * batch + 4.0 * cells + FILL_BYTES * n


def _grf_radii(f, dim: int, n: float) -> np.ndarray:
    """PROXY radii spread over the fill's first n particles (fill order)."""
    if f.radii is None:
        return _fill_radii(f.r1, f.alpha, n)
    seq = f.distribution().sequence(region_measures(f.region, 1.0)[0], dim)
    last = min(n, float(len(seq))) - 1.0 if math.isfinite(n) else float(len(seq)) - 1.0
    return seq.at(np.unique(np.linspace(0.0, max(last, 0.0), PROXY).astype(np.int64)))


def _grf_geometric(grown: float, kappa: float, s: float, dim: int, lna: float) -> float:
    """The hard bound on n from the disjoint balls of radius s r_i (r1 units)."""
    if not math.isfinite(grown):
        return math.inf
    unit = kappa * s**dim
    if lna == 0.0:
        return math.floor(grown / unit)
    c = grown * -math.expm1(dim * lna) / unit  # 1 - alpha^(d n) <= c
    if c >= 1.0:
        return math.inf
    return math.floor(math.log1p(-c) / (dim * lna))


def _power_sum(i: np.ndarray, k: int, lna: float) -> np.ndarray:
    """sum_{j < i} alpha^(k j), for an array of counts i."""
    if k == 0 or lna == 0.0:
        return i.astype(np.float64)
    return np.expm1(k * lna * i) / math.expm1(k * lna)


def _largest(ok, cap: float) -> float:
    """The largest integer n in [1, cap] with ok(n) (ok true up to some n, then false), or
    cap if ok holds throughout (math.inf for no bound below 2^62)."""
    top = min(cap, N_CAP)
    if top < 1:
        return max(cap, 0.0)
    if ok(top):
        return cap if top == N_CAP else top
    lo, hi = 1.0, top  # ok(lo) assumed (one particle needs no rejection budget)
    for _ in range(128):  # bisection; past 2^53 floats are coarser than 1, so it also stops on no progress
        mid = math.floor(lo + (hi - lo) / 2)
        if hi - lo <= 1 or mid in (lo, hi):
            break
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def _fill_radii(r1: float, alpha: float, n: float) -> np.ndarray:
    """PROXY radii spread over a GRF fill of n particles, in fill order."""
    last = (min(n, N_CAP) - 1.0) if math.isfinite(n) else N_CAP
    idx = np.linspace(0.0, max(last, 0.0), PROXY)
    with np.errstate(under="ignore"):
        return r1 * np.exp(idx * math.log(alpha))


# ---- close pack ------------------------------------------------------------------------------------
def _close_pack(f, dim: int) -> tuple[float, float, float]:
    """(particles, radius, bytes) of a close pack."""
    cell = 2.0 * math.sqrt(3.0) if dim == 2 else 4.0 * math.sqrt(2.0)  # per r^d
    circ = 2.0 / math.sqrt(3.0) if dim == 2 else math.sqrt(2.0)  # Voronoi circumradius per r
    if f.radius is not None:
        r = f.radius
        area, box, grown = region_measures(f.region, r)
        n = _finite_or_inf(grown(circ) / cell)
        points = _finite_or_inf(box) / cell
    else:
        frac = 0.9069 if dim == 2 else 0.7405
        area, box, grown = region_measures(f.region, 1.0)
        unit = math.pi if dim == 2 else 4.0 / 3.0 * math.pi
        r = (frac * area / (f.count * unit)) ** (1.0 / dim)
        if not (math.isfinite(r) and r > 0):
            return math.inf, 0.0, math.inf
        area_r, box_r, grown_r = region_measures(f.region, r)
        edge = max(grown_r(circ) - area_r, 0.0) / cell
        n = f.count + 2.0 * edge + 1.0
        if f.region.shape == "periodic_box":  # the lattice that tiles the cell best, within 2% of the count
            from .fill.close_pack_periodic import COUNT_TOLERANCE

            n = f.count * (1.0 + COUNT_TOLERANCE) + 3.0
        points = _finite_or_inf(box_r) * 2**dim / cell  # the search tries radii down to half the guess
    return n, r, _finite_or_inf(points) * LATTICE_BYTES


# ---- a body from an earlier job -------------------------------------------------------------------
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
    radii = _grf_radii(src_scene.fill, src_scene.dimension, n) if src_scene.fill.method == "grf" else \
        np.full(PROXY, _close_pack(src_scene.fill, src_scene.dimension)[1])
    return float(n), _proxy(src_scene, radii, r_ref=getattr(src_scene.fill, "r1", None))


def _proxy(scene, radii: np.ndarray, r_ref: float | None = None):
    """A small body with the given radii (fill order) and the scene's material, made by the
    fill's own rule (make_body): it stands for the body in the step estimate."""
    from .fill import make_body

    m = scene.material
    radii = np.maximum(np.asarray(radii, dtype=np.float64), np.finfo(np.float64).tiny)
    pos = np.zeros((len(radii), scene.dimension))
    pos[:, 0] = np.cumsum(2.0 * radii)  # apart (only the material matters)
    try:
        with np.errstate(all="ignore"):
            return make_body(SimpleNamespace(position=pos, radius=radii, stats={}), density=m.density, k_c=m.k_c,
                             k_t=m.k_t, c_c=m.c_c, c_t=m.c_t, beta=m.beta, attraction_ratio=m.attraction_ratio,
                             stiffness_law=m.stiffness_law, r_ref=r_ref)
    except InputError as e:  # masses or constants past float64's range: no step estimate
        return e


# ---- steps ------------------------------------------------------------------------------------------
def _steps(scene, n: float, proxy, flds: dict) -> tuple[dict, float, tuple | None]:
    """(steps per stage, particles of the test's body, (test dt, what limits it))."""
    steps = {}
    if scene.cure is not None:
        steps["cure"] = float(scene.cure.max_steps)
        flds["cure"] = "cure.max_steps"
    if scene.linear is not None:
        from .scene import Cure

        # the linear stage's settle and its FIRE balance: each a cure of the default limit
        steps["linear"] = float(Cure().max_steps)
        flds["linear"] = "linear"
    test, cut = scene.test, scene.cut
    if test is None or cut is None:
        return steps, 0.0, None
    if test.settles:
        from .scene import Cure

        steps["settle"] = float(Cure().max_steps)
        flds["settle"] = "test.settle"
    usable = proxy is not None and not isinstance(proxy, Exception) and math.isfinite(n)
    share = cut.width * cut.height * ((cut.depth or cut.width) if scene.dimension == 3 else 1.0)
    test_n = n * min(1.0, share / _body_measure(scene, n, proxy if usable else None)) * len(cut.angles) \
        if math.isfinite(n) else n
    if not usable:
        steps["test"] = math.inf
        flds["test"] = "fill"
        return steps, test_n, None
    total, dt = _test_steps(scene, proxy)
    steps["test"] = total
    flds["test"] = "test.wall_speed" if test.wall_speed is not None else "integrator.steps_per_period"
    return steps, test_n, dt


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
    from .bands import BandedForce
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
        force = BandedForce.bilinear(tension=body.has_tension)
        damped = any(np.any(np.asarray(body.material(c)) > 0) for c in ("c_c", "c_t"))
        if not damped:
            force = force.without_damping()
        dt, limited = 2.0 * math.pi / scene.integrator.steps_per_period, "stiffness"
        ratio = band_slope_ratio(body, force, u)
        if ratio > 1.0 + 1e-9:
            dt, limited = dt / math.sqrt(ratio), "band slope"
        c_max = max(float(np.max(body.material(c))) for c in ("c_c", "c_t") if c == "c_c" or c in force.fields)
        rate = c_max / u.damping  # masses in m0 are >= 1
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
