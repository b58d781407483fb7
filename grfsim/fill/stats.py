"""A fill's result: the particles' geometry and the fill's statistics."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..regions import Region


@dataclass
class FillStats:
    """Statistics of a fill.

    method: 'grf' | 'close_pack'; n: particles; packing_fraction: their area (volume) over the
    region's; seconds: wall time.  Close pack: radius.  GRF: rn_over_r1 (the last radius over
    the first); rejections (in all), k_final (the rejection count k when it stopped), trials
    (counted: accepted + rejected), draws (stream positions used), trials_per_s;
    acceptance_curve {rejections, accepted}: particles accepted by k rejections (thesis fig. 3);
    the parameters (seed, device, rejection_count, sampling, r1, alpha, o_max,
    max_rejections); batches, parallel_batches and rate_log [(draws, trials, n, seconds)]:
    how the batched fill ran; contacts_per_particle: of the body the fill gives (with its
    material's band width: ``grfsim.contacts``).  A periodic close pack: lattice (nodes per
    axis) and seam_gap (the largest length by which the lattice falls short of the cell at a
    seam: 0 where it tiles the cell).  A fill to a size distribution (``fill.distribution``):
    distribution, the target beside the achieved quantiles.  Fields that do not apply are None."""

    method: str
    n: int
    packing_fraction: float
    seconds: float
    radius: float | None = None
    rn_over_r1: float | None = None
    rejections: int | None = None
    k_final: int | None = None
    trials: int | None = None
    draws: int | None = None
    trials_per_s: float | None = None
    acceptance_curve: dict | None = None
    seed: int | None = None
    device: str | None = None
    rejection_count: str | None = None
    sampling: str | None = None
    r1: float | None = None
    alpha: float | None = None
    o_max: float | None = None
    max_rejections: int | None = None
    batches: int | None = None
    parallel_batches: int | None = None
    rate_log: list | None = None
    contacts_per_particle: float | None = None
    seam_gap: float | None = None  # a periodic close pack: the largest gap its lattice leaves at a seam
    lattice: list | None = None  # a periodic close pack: its nodes per axis
    distribution: dict | None = None  # a fill to a size distribution: the target and what was reached

    def to_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}


@dataclass
class Fill:
    """A filled body's geometry (positions (n, dim) float64, radii (n,)), its region and
    statistics, and the total rejections before each particle was accepted (GRF, (n,))."""

    position: np.ndarray
    radius: np.ndarray
    region: Region
    stats: FillStats
    rejections_before: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.radius)


def fill_stats(region: Region, radius, rejections_before, rejections, k_final, trials, draws, seconds,
               r1) -> FillStats:
    n = len(radius)
    vol = np.pi * radius**2 if region.dim == 2 else 4.0 / 3.0 * np.pi * radius**3
    top = max(int(rejections), 1)
    ks = np.unique(np.round(np.logspace(0, math.log10(top), 40)).astype(np.int64))
    accepted = np.searchsorted(np.asarray(rejections_before), ks, side="right")
    return FillStats(method="grf", n=n, packing_fraction=float(np.sum(vol) / region.measure),
                     rn_over_r1=float(radius[-1] / r1) if n else float("nan"), rejections=int(rejections),
                     k_final=int(k_final), trials=int(trials), draws=int(draws), seconds=float(seconds),
                     trials_per_s=float(trials / seconds) if seconds > 0 else float("nan"),
                     acceptance_curve={"rejections": ks.tolist(), "accepted": accepted.tolist()})
