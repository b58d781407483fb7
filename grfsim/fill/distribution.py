"""A fill to a target size distribution: the radius sequence GRF places (largest first, as
GRF does), and the distribution it reached beside the target.

A distribution is a **table** of size classes (radii r_k with shares f_k) or a **log-normal**
(median and sigma of ln r, optionally truncated to [min_radius, max_radius]), its shares
counted **by number** or **by volume** (area in 2D).  Its sequence has N particles: ``count``,
or as many as fill ``packing_fraction`` of the region with the distribution's mean particle
volume.  The sequence is the distribution's quantiles in decreasing order,

    table:      N_k = N p_k particles of radius r_k (largest remainders), p_k the number shares
    log-normal: r_i = exp(mu + sigma Phi^-1(q_i)), q_i = q_lo + (q_hi - q_lo)(N - i + 1/2) / N

(i = 1 .. N; mu from the number median, or, by volume, mu = ln(median) - d sigma^2: the
volume-weighted law of a log-normal is log-normal with mu + d sigma^2).  Its empirical law is
the target to within 1 / (2 N) (Kolmogorov distance) when the fill places all of it; a fill
that runs out of rejections first leaves out the smallest particles, and ``report`` says by
how much.  Radii are computed on demand (``first(count)``): no array of N is built.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

from ..errors import InputError

QUANTILES = (0.1, 0.5, 0.9)
MAX_CLASSES = 256  # size classes of a table (the scene's cap)


def _unit(dim: int) -> float:
    return math.pi if dim == 2 else 4.0 / 3.0 * math.pi


@dataclass(frozen=True)
class SizeDistribution:
    """``kind``: "table" | "lognormal"; ``by``: "number" | "volume"; table: ``radii``,
    ``fractions`` (shares, any positive scale); log-normal: ``median`` (of the ``by`` law),
    ``sigma`` (of ln r), ``min_radius``, ``max_radius`` (truncation, optional); ``count`` or
    ``packing_fraction``: the sequence's length.  Lengths are the user's."""

    kind: str
    by: str = "number"
    radii: tuple = ()
    fractions: tuple = ()
    median: float = math.nan
    sigma: float = math.nan
    min_radius: float | None = None
    max_radius: float | None = None
    count: int | None = None
    packing_fraction: float | None = None

    def __post_init__(self):
        f = "fill.radii"
        if self.kind not in ("table", "lognormal"):
            raise InputError(f"{f}.distribution", f"must be 'table' or 'lognormal', got {self.kind!r}")
        if self.by not in ("number", "volume"):
            raise InputError(f"{f}.by", f"must be 'number' or 'volume', got {self.by!r}")
        if (self.count is None) == (self.packing_fraction is None):
            raise InputError(f"{f}.count", "give exactly one of 'count' and 'packing_fraction'")
        if self.count is not None and not (isinstance(self.count, (int, np.integer)) and self.count >= 1):
            raise InputError(f"{f}.count", f"must be an integer >= 1, got {self.count!r}")
        if self.packing_fraction is not None and not (0 < self.packing_fraction <= 1):
            raise InputError(f"{f}.packing_fraction", f"must lie in (0, 1], got {self.packing_fraction}")
        if self.kind == "table":
            r, w = np.asarray(self.radii, np.float64), np.asarray(self.fractions, np.float64)
            if r.ndim != 1 or r.size == 0 or r.size > MAX_CLASSES or r.shape != w.shape:
                raise InputError(f"{f}.radii", f"needs 1 to {MAX_CLASSES} radii and as many fractions")
            if not (np.all(np.isfinite(r)) and np.all(r > 0) and len(np.unique(r)) == r.size):
                raise InputError(f"{f}.radii", "must be distinct finite radii > 0")
            if not (np.all(np.isfinite(w)) and np.all(w >= 0) and w.sum() > 0):
                raise InputError(f"{f}.fractions", "must be finite, >= 0 and not all 0")
        else:
            if not (math.isfinite(self.median) and self.median > 0):
                raise InputError(f"{f}.median", f"must be a finite radius > 0, got {self.median}")
            if not (math.isfinite(self.sigma) and 0 < self.sigma <= 2):
                raise InputError(f"{f}.sigma", f"must lie in (0, 2], got {self.sigma}")
            lo, hi = self.min_radius, self.max_radius
            if lo is not None and not (lo > 0) or hi is not None and not (hi > 0):
                raise InputError(f"{f}.min_radius", "the truncation radii must be > 0")
            if lo is not None and hi is not None and not hi > lo:
                raise InputError(f"{f}.max_radius", f"must exceed min_radius ({lo}), got {hi}")
            a, b = self._bounds()
            if not ndtr(b) - ndtr(a) > 1e-12:
                raise InputError(f"{f}.max_radius", "the truncation leaves none of the distribution")

    # ---- the number law ---------------------------------------------------------------------------
    def mu(self, dim: int) -> float:
        """mu of ln r under the number law."""
        return math.log(self.median) - (dim * self.sigma**2 if self.by == "volume" else 0.0)

    def _bounds(self, dim: int = 3) -> tuple[float, float]:
        """Standardised truncation bounds (a, b) of ln r under the number law."""
        mu = self.mu(dim)
        a = -math.inf if self.min_radius is None else (math.log(self.min_radius) - mu) / self.sigma
        b = math.inf if self.max_radius is None else (math.log(self.max_radius) - mu) / self.sigma
        return a, b

    def classes(self, dim: int) -> tuple[np.ndarray, np.ndarray]:
        """A table's radii in decreasing order and their number shares (summing to 1)."""
        r, w = np.asarray(self.radii, np.float64), np.asarray(self.fractions, np.float64)
        p = w / r**dim if self.by == "volume" else w.copy()
        order = np.argsort(-r, kind="stable")
        return r[order], p[order] / p[order].sum()

    def mean_measure(self, dim: int) -> float:
        """The mean particle area (volume) under the number law."""
        if self.kind == "table":
            r, p = self.classes(dim)
            return _unit(dim) * float(np.sum(p * r**dim))
        mu, s = self.mu(dim), self.sigma
        a, b = self._bounds(dim)
        share = (ndtr(b - dim * s) - ndtr(a - dim * s)) / (ndtr(b) - ndtr(a))
        return _unit(dim) * math.exp(dim * mu + 0.5 * (dim * s) ** 2) * float(share)

    def length(self, measure: float, dim: int) -> int:
        """N, the sequence's length: count, or packing_fraction * measure / the mean measure."""
        if self.count is not None:
            return int(self.count)
        n = self.packing_fraction * measure / self.mean_measure(dim)
        return int(max(1, round(n))) if math.isfinite(n) else 1 << 62

    def sequence(self, measure: float, dim: int) -> "RadiusSequence":
        return RadiusSequence(self, self.length(measure, dim), dim)

    def number_cdf(self, r: np.ndarray, dim: int) -> np.ndarray:
        """The target's number CDF at radii r."""
        r = np.asarray(r, np.float64)
        if self.kind == "table":
            rr, p = self.classes(dim)
            return np.array([float(p[rr <= x].sum()) for x in r.ravel()]).reshape(r.shape)
        a, b = self._bounds(dim)
        with np.errstate(divide="ignore"):
            z = (np.log(r) - self.mu(dim)) / self.sigma
        return np.clip((ndtr(np.clip(z, a, b)) - ndtr(a)) / (ndtr(b) - ndtr(a)), 0.0, 1.0)

    def quantile(self, q: float, dim: int, by: str = "number") -> float:
        """The target's radius at quantile q of its number (or volume) law."""
        if self.kind == "table":
            r, p = self.classes(dim)
            w = p * r**dim if by == "volume" else p
            up = r[::-1]
            c = np.cumsum((w / w.sum())[::-1])
            return float(up[min(int(np.searchsorted(c, q - 1e-12)), len(up) - 1)])
        a, b = self._bounds(dim)
        shift = dim * self.sigma if by == "volume" else 0.0  # the volume law: mu + d sigma^2
        lo, hi = ndtr(a - shift), ndtr(b - shift)
        return float(math.exp(self.mu(dim) + self.sigma * (shift + ndtri(lo + q * (hi - lo)))))


class RadiusSequence:
    """The N radii of a distribution in fill order (decreasing), made on demand:
    ``first(count)`` gives the first min(count, N) of them."""

    def __init__(self, dist: SizeDistribution, n: int, dim: int):
        self.dist, self.n, self.dim = dist, int(n), dim
        if dist.kind == "table":
            r, p = dist.classes(dim)
            raw = self.n * p
            k = np.floor(raw).astype(np.int64)
            short = self.n - int(k.sum())
            k[np.argsort(-(raw - k), kind="stable")[:short]] += 1  # largest remainders
            self._radii, self._ends = r, np.cumsum(k)

    def __len__(self) -> int:
        return self.n

    def first(self, count: int) -> np.ndarray:
        return self._at(np.arange(int(min(count, self.n)), dtype=np.int64))

    def last(self) -> float:
        return float(self._at(np.array([self.n - 1]))[0])

    def at(self, i: np.ndarray) -> np.ndarray:
        """The radii at positions i (0-based, < N) of the sequence."""
        return self._at(np.asarray(i, dtype=np.int64))

    def _at(self, i: np.ndarray) -> np.ndarray:
        """The radii of positions i (0-based) of the sequence."""
        if self.dist.kind == "table":
            return self._radii[np.searchsorted(self._ends, i, side="right")]
        d = self.dist
        a, b = d._bounds(self.dim)
        lo, hi = ndtr(a), ndtr(b)
        q = lo + (hi - lo) * (self.n - i.astype(np.float64) - 0.5) / self.n
        return np.exp(d.mu(self.dim) + d.sigma * ndtri(q))


def ks_distance(dist: SizeDistribution, r: np.ndarray, dim: int) -> float:
    """sup |F_placed - F_target| of the number CDFs (``r`` sorted): class by class for a table,
    at both sides of every jump of the placed particles' CDF for a log-normal."""
    n = r.size
    if dist.kind == "table":
        radii, p = dist.classes(dim)
        up = radii[::-1]
        got = np.searchsorted(r, up, side="right") / n
        return float(np.max(np.abs(got - np.cumsum(p[::-1]))))
    F = dist.number_cdf(r, dim)
    hi = np.arange(1, n + 1) / n
    return float(np.max(np.maximum(np.abs(hi - F), np.abs(hi - 1.0 / n - F))))


def report(dist: SizeDistribution, placed: np.ndarray, sequence_length: int, dim: int, measure: float) -> dict:
    """The distribution reached beside the target: for the number and the volume law the
    radii at QUANTILES (target, achieved), the Kolmogorov distance between the placed
    particles' number CDF and the target's, the particles placed of the sequence, and the
    packing fraction reached against the sequence's own."""
    r = np.sort(np.asarray(placed, np.float64))
    n = r.size
    out = {"kind": dist.kind, "by": dist.by, "sequence": int(sequence_length), "placed": int(n),
           "complete": bool(n == sequence_length), "quantiles": {}}
    for law in ("number", "volume"):
        w = r**dim if law == "volume" else np.ones(n)
        c = np.cumsum(w) / w.sum() if n else np.zeros(0)
        rows = {}
        for q in QUANTILES:
            got = float(r[min(int(np.searchsorted(c, q - 1e-12)), n - 1)]) if n else math.nan
            rows[f"d{int(round(100 * q))}"] = {"target": dist.quantile(q, dim, law), "achieved": got}
        out["quantiles"][law] = rows
    out["ks_number"] = ks_distance(dist, r, dim) if n else math.nan
    unit = _unit(dim)
    out["packing_fraction"] = float(unit * np.sum(r**dim) / measure)
    out["target_packing_fraction"] = float(dist.mean_measure(dim) * sequence_length / measure)
    return out
