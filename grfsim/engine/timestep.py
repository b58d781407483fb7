"""The step size (SPEC section 2 and docs/accuracy.md): the thesis's rule, shortened where
band edges make the force stiffer than its k's or where dashpots decay faster than RK2 can
follow.  Pure functions of a body, its force, units and walls (non-dimensional time)."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

from ..bands import BandedForce
from .. import laws
from ..body import Body
from ..laws.banded import band_slope_bound  # noqa: F401  (grfsim.engine.band_slope_bound)
from ..kernels.spec import BAND_TAIL
from ..pairs import contact_pairs
from ..units import Units

SAMPLE_LIMIT = 200_000  # particles the network damping estimate looks at
DAMPING_REFRESH_GROWTH = 1.1  # listed pairs grown by this factor since the last bound: bound it again
# RK2 is stable for overdamped decay only while rate * dt <= 2: a pair's rate keeps rate * dt
# <= 1, the network's (contacts grow under load) rate * dt <= 1.5
PAIR_RATE_DT, NETWORK_RATE_DT = 1.0, 1.5


@dataclass(frozen=True)
class StepChoice:
    """dt (non-dimensional), what set it ('stiffness', 'band slope' or 'damping'), the band
    slope ratio, and the dashpot network's decay-rate bound (None where damping is too weak
    to matter); network_pending: the bound is due but left to the caller (``with_network``:
    a simulation on a GPU takes it from its lists)."""

    dt: float
    limited_by: str
    band_slope_ratio: float
    network_damping_rate: float | None
    network_pending: bool = False


def largest_damping_rate(body: Body, force: BandedForce, units: Units, walls, drag: float) -> float:
    """Largest velocity-decay rate (non-dimensional).  A pair dashpot decays the relative
    velocity at c_ij (1/m_i + 1/m_j) <= (c_max / 2)(2 / m0) = c_max / m0 (series values are
    at most half the larger constant); a wall contact at c_iw / m_i <= c_max / m0."""
    rate = max(drag, laws.of(body).damping_rate(body, force, units))
    for name in ("c_c", "c_t"):
        if name in force.fields or (name == "c_c" and walls):
            rate = max(rate, float(np.max(np.asarray(body.material(name), dtype=np.float64) / units.damping)))
    return rate


def choose_dt(body: Body, force: BandedForce, units: Units, walls=(), steps_per_period: float = 50.0,
              drag: float = 0.0, defer_network: bool = False) -> StepChoice:
    """dt_bar = 2 pi / steps_per_period, then: the band-slope bound (a force stiffer than the
    thesis's omega0 assumes shortens dt by the square root of the ratio), a pair's dashpot
    (rate * dt <= 1), and the dashpot network's fastest mode (rate * dt <= 1.5).  ``drag``:
    the background drag rate, non-dimensional."""
    dt = 2.0 * math.pi / steps_per_period
    limited_by = "stiffness"
    slope = band_slope_ratio(body, force, units)
    if slope > 1.0 + 1e-9:  # (not for a rounding of the two bounds' common part)
        dt /= math.sqrt(slope)
        limited_by = "band slope"
    rate = largest_damping_rate(body, force, units, walls, drag)
    if rate * dt > PAIR_RATE_DT:
        dt = PAIR_RATE_DT / rate
        limited_by = "damping"
    choice = StepChoice(dt=dt, limited_by=limited_by, band_slope_ratio=slope, network_damping_rate=None)
    if rate > 0 and rate * dt > 0.05 and laws.of(body).NETWORK_DAMPING:
        if defer_network:
            return dataclasses.replace(choice, network_pending=True)
        return with_network(choice, network_damping_rate(body, units, force, walls) + drag)
    return choice


def with_network(choice: StepChoice, network: float) -> StepChoice:
    """``choice`` with the dashpot network's bound ``network`` (drag included): rate * dt
    within NETWORK_RATE_DT."""
    dt, _, shortened = shortened_for(network, choice.dt, network)
    return StepChoice(dt=dt, limited_by="damping" if shortened else choice.limited_by,
                      band_slope_ratio=choice.band_slope_ratio, network_damping_rate=network)


def refreshed_damping(body: Body, force: BandedForce, units: Units, walls, drag: float, dt: float,
                      rate: float) -> tuple[float, float, bool]:
    """The network bound again on a body as it stands now: (dt, rate, shortened)."""
    return shortened_for(network_damping_rate(body, units, force, walls) + drag, dt, rate)


def shortened_for(net: float, dt: float, rate: float) -> tuple[float, float, bool]:
    """(dt, rate, shortened) for a network bound ``net`` taken again (drag included)."""
    rate = max(rate, net)
    if net * dt > NETWORK_RATE_DT:
        return NETWORK_RATE_DT / net, rate, True
    return dt, rate, False


def band_slope_ratio(body: Body, force, units: Units) -> float:
    """How much stiffer the pair force can be than the step rule's omega0 assumes (1: not at
    all): the contact law's own bound (``grfsim.laws``: the banded law's band-slope bound)."""
    return laws.of(body).slope_ratio(body, force, units)


def _network_pairs(body: Body, units: Units):
    """The particles the estimates look at (all, or the SAMPLE_LIMIT nearest the centroid of
    a large body: host numpy takes ~3 s per 1e5 particles, and the bulk sets the fastest
    mode of a homogeneous body; the 1.5 of 2 margin covers the sampling and contacts that
    change later): (positions, masses, the selection, every pair within reach i, j, and
    their pair vectors x_j - x_i, by the minimum image in a periodic cell)."""
    u = units
    x = np.asarray(body.position, np.float64) / u.D0
    keep = slice(None)
    if x.shape[0] > SAMPLE_LIMIT:
        d2 = np.sum((x - x.mean(axis=0)) ** 2, axis=1)
        keep = np.argpartition(d2, SAMPLE_LIMIT)[:SAMPLE_LIMIT]
        x = x[keep]
    m = np.broadcast_to(np.asarray(body.masses(), np.float64) / u.m0, (body.n,))[keep]
    beta_min = body.least_beta()
    reach = (np.asarray(body.attraction_radii(), np.float64) / u.D0 + BAND_TAIL / beta_min)[keep]
    cell = body.cell.scaled(1.0 / u.D0) if body.cell is not None else None
    if cell is not None and x.shape[0] < body.n:  # a sample of a periodic body is a piece: its own pairs
        cell = None
    i, j = contact_pairs(x, reach, cell)
    d = x[j] - x[i] if cell is None else cell.separation(x[j] - x[i])  # the minimum image
    return x, m, keep, i, j, d


def _series_max(body: Body, keep, i, j, fields, scale: float) -> np.ndarray:
    """Per pair, the largest series value of ``fields`` (non-dimensional: over ``scale``)."""
    vmax = np.zeros(i.size)
    for name in fields:
        c = np.broadcast_to(np.asarray(body.material(name), np.float64) / scale, (body.n,))[keep]
        with np.errstate(divide="ignore", invalid="ignore"):
            cij = np.where(c[i] + c[j] > 0, c[i] * c[j] / (c[i] + c[j]), 0.0)
        vmax = np.maximum(vmax, cij)
    return vmax


def _top_eigenvalue(x, m, i, j, d, weight, iterations: int) -> float:
    """The top eigenvalue of M^-1/2 W M^-1/2, W the matrix of pair weights along the pair
    directions (sum over pairs of w_ij n n^T (e_i - e_j)(e_i - e_j)^T), by power iteration
    on W = B^T diag(w) B, B (pairs x n dim) the sparse map v -> n . (v_i - v_j)."""
    n, dim = x.shape
    nv = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    p = i.size
    rows = np.repeat(np.arange(p), 2 * dim)
    cols = np.concatenate([i[:, None] * dim + np.arange(dim), j[:, None] * dim + np.arange(dim)], axis=1).ravel()
    vals = np.concatenate([nv, -nv], axis=1).ravel()
    B = csr_matrix((vals, (rows, cols)), shape=(p, n * dim))
    Bt = B.T.tocsr()
    sm = np.repeat(np.sqrt(m), dim)
    rng = np.random.default_rng(12345)
    w = rng.standard_normal(n * dim)
    lam = 0.0
    for _ in range(iterations):
        w /= np.linalg.norm(w)
        y = Bt @ (weight * (B @ (w / sm))) / sm
        lam = float(np.linalg.norm(y))
        w = y
    return lam


def network_damping_rate(body: Body, units: Units, force: BandedForce, walls, iterations: int = 60) -> float:
    """Largest decay rate (non-dimensional) of the dashpot network of ``body`` as it stands:
    the top eigenvalue of M^-1/2 C M^-1/2, C the damping matrix of every pair within
    reach (each with the larger of its series c_c and c_t, band weight 1: an upper bound of
    the banded operator), found by power iteration; plus a wall contact's c / m.  O(n z)."""
    x, m, keep, i, j, d = _network_pairs(body, units)
    cmax = _series_max(body, keep, i, j, [f for f in ("c_c", "c_t") if f in force.fields], units.damping)
    wall = wall_damping_rate(body, units, walls, m)
    if i.size == 0:
        return wall
    return 1.05 * _top_eigenvalue(x, m, i, j, d, cmax, iterations) + wall  # power iteration approaches from below


def wall_damping_rate(body: Body, units: Units, walls, masses: np.ndarray) -> float:
    """A wall contact's decay rate c / m (non-dimensional; 0 without walls): the largest c_c
    over the least of ``masses`` (non-dimensional: the particles the bound looks at)."""
    if not walls:
        return 0.0
    c = np.asarray(body.material("c_c"), np.float64) / units.damping
    return float(np.max(c)) / float(np.min(masses))


def network_frequency(body: Body, units: Units, force: BandedForce, iterations: int = 60) -> float:
    """Largest angular frequency (non-dimensional) of the spring network of ``body``: the
    square root of the top eigenvalue of M^-1/2 K M^-1/2 with every pair within reach at the
    larger of its series k_c and k_t plus the contact edge's 0.242 |k_c - k_t| (an upper
    bound of the banded pair stiffness, ``band_slope_bound``).  The undamped explicit step
    is stable below 2 / this."""
    x, m, keep, i, j, d = _network_pairs(body, units)
    if i.size == 0:
        return 0.0
    kc = _series_max(body, keep, i, j, ["k_c"], units.stiffness)
    kt = _series_max(body, keep, i, j, ["k_t"], units.stiffness) if "k_t" in force.fields else 0.0 * kc
    k = np.maximum(kc, kt) + 0.242 * np.abs(kc - kt)
    return math.sqrt(1.05 * _top_eigenvalue(x, m, i, j, d, k, iterations))
