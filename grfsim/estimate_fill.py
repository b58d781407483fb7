"""The fill's share of the work estimate (``grfsim.estimate``, whose docstring gives the
bounds): the GRF particle and trial bounds (a geometric series of radii
or a size distribution's sequence) and the close pack's count, each with the fill's bytes."""
from __future__ import annotations

import math

import numpy as np

from .regions import region_measures


FILL_BYTES = 192  # the fill's arrays per particle (device, numpy, the result) with room to grow
FILL_CELLS_MAX = 1 << 26  # the fill's cell grid is coarsened to at most this many int32 cells
FILL_BATCH_BYTES = 48  # per trial of its largest batch (2^20 on the CPU, 2^24 on a GPU; total counting: M + 64)
LATTICE_BYTES = 64  # per lattice point the close pack builds (coordinates, rows, the mask)
BLOCKS = 64  # blocks of the rejection sums
N_CAP = float(1 << 62)
PROXY = 65  # particles that stand for the body in the step estimate


def _finite_or_inf(x: float) -> float:
    return x if math.isfinite(x) else math.inf


# ---- GRF ----------------------------------------------------------------------------------------
def grf_estimate(f, dim: int, device: str) -> tuple[float, float, float]:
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

    # steps i in [a, b) place particles of radius r_i >= radius(b - 1) with >= a placed: their
    # zones hold at least Lambda(a, radius(b - 1)), so g_i >= g of that
    n, trials = _steps_and_trials(
        f, n_geom,
        low=lambda e: p(e[:-1], radius(np.maximum(e[1:] - 1.0, 0.0))),
        at=lambda n: float(p(np.array([n], dtype=np.float64), radius(n))[0]),
        high=lambda e: p(e[1:], radius(e[:-1])))
    if f.sampling == "region":
        trials /= min(1.0, area / box) if box > 0 else 0.0
    cells = min(box / (2.0 * s) ** dim, FILL_CELLS_MAX) if math.isfinite(box) else FILL_CELLS_MAX
    fill_bytes += 4.0 * cells + FILL_BYTES * n
    return n, trials, fill_bytes


def size_distribution_estimate(f, dim: int, device: str) -> tuple[float, float, float]:
    """(particles, trials, fill bytes) of a fill to a size distribution (``fill.radii``): at
    most the sequence's N; below it, the bounds of ``grf_estimate`` with every radius taken as the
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

    n, trials = _steps_and_trials(f, min(n_geom, N), low=lambda e: p(e[:-1]), at=lambda n: float(p(n)),
                                  high=lambda e: p(e[1:]))
    if f.sampling == "region":
        trials /= min(1.0, area / box) if box > 0 else 0.0
    cells = min(box / (2.0 * s) ** dim, FILL_CELLS_MAX) if math.isfinite(box) else FILL_CELLS_MAX
    return n, trials, FILL_BATCH_BYTES * batch + 4.0 * cells + FILL_BYTES * n


def _steps_and_trials(f, cap: float, low, at, high) -> tuple[float, float]:
    """(particles, trials) of a GRF fill from its acceptance bounds, at most ``cap`` particles:
    ``low(edges)`` and ``high(edges)`` bound each block's acceptance from below and above
    (edges: (BLOCKS + 1,) step counts), ``at(n)`` is the acceptance at step n.  A "total"
    count stops once the expected rejections, summed, pass M; a per-step count once a step's
    chance of M + 1 rejections in a row passes one half (and 64 steps more)."""
    M = float(f.max_rejections)
    if f.rejection_count == "total":
        def rejections(n: float) -> float:
            edges = np.floor(np.linspace(0.0, n, BLOCKS + 1))
            pi = low(edges)
            with np.errstate(divide="ignore", over="ignore"):
                g = np.where(pi > 0, (1.0 - pi) / pi, np.inf)
            return float(np.sum(np.diff(edges) * g))

        n = _largest(lambda n: rejections(n) <= M, cap)
        return n, M + n + 1.0
    threshold = -math.expm1(math.log(0.5) / (M + 1.0))
    n = min(_largest(lambda n: at(n) > threshold, cap) + 64.0, cap)
    trials = math.inf
    if math.isfinite(n):
        edges = np.floor(np.linspace(0.0, n, BLOCKS + 1))
        with np.errstate(divide="ignore", over="ignore"):
            per = np.minimum(1.0 / high(edges), M + 1.0)
        trials = float(np.sum(np.diff(edges) * per)) + M + 1.0
    return n, trials


def proxy_radii(f, dim: int, n: float) -> np.ndarray:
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
def close_pack_estimate(f, dim: int) -> tuple[float, float, float]:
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
