"""Whether a body's elastic tensor measures the body or one soft spot in it.

The tensor relaxes the free particles under each unit strain of the outer layer; the
non-affine part of that relaxation (u - eps x) is spread over the body in a sound one.  A
local soft spot (a cluster with few bonds: a localised low mode of the free block of the
stiffness matrix) takes a large share of it, and the tensor then reads the spot: 1x GRF seed
3 of the size study (docs/findings.md) has 1% of its free particles carrying 68% of the
non-affine displacement, and its isotropy index is 15.4% as measured but 2.7% with those
particles held affine.  Among them one pair sits on the descending edge of its attraction
band (normal stiffness -0.38 k_c): without that pair's stiffness the index is 2.8%.

``soft_spot`` takes the figures from the tensor's own solves (no extra work); the tensor
with the spot held affine costs one more solve per strain mode and is taken only where the
spot carries over SPOT_CHECK_SHARE of the non-affine displacement; the body is flagged when
holding it moves the isotropy index by over SPOT_INDEX_SHARE of itself
(``checked_spot``)."""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .tensor import isotropy

SPOT_FRACTION = 0.01  # the spot: the most non-affine 1% of the free particles
SPOT_CHECK_SHARE = 0.1  # held affine to see what they make of the index once they carry 10% of the
# non-affine displacement |u - eps x|^2 (ten times an even share)
SPOT_INDEX_SHARE = 0.5  # flagged when holding them affine moves the index by over half of it
AFFINE_FLOOR = 1e-12  # a relaxation under this fraction of the affine |eps x|^2 is affine (CG's rounding)


@dataclass
class SoftSpot:
    """share: the fraction of the solves' summed non-affine |u - eps x|^2 (over the unit
    strains) on the ``particles`` most non-affine free particles (SPOT_FRACTION of them);
    participation: (sum a)^2 / (n_free sum a^2) of the per-particle sums a (1: spread
    evenly, 1 / n_free: on one particle); centre, radius: the spot's mean position and its
    radius of gyration (user length); isotropy_index_held: the tensor's isotropy index with
    the spot's particles moved affinely with the outer layer (taken when share is over
    SPOT_CHECK_SHARE, else None); flagged: held, the index moved by over SPOT_INDEX_SHARE
    of itself (the spot makes the index); least_normal_stiffness: where held, the least
    normal stiffness n . K_ij n of the pairs with a particle in the spot, in the stiffness
    unit of the balance (k_c): a pair on a band's descending edge has a negative one."""

    share: float
    participation: float
    particles: int
    centre: list
    radius: float
    isotropy_index_held: float | None = None
    flagged: bool = False
    least_normal_stiffness: float | None = None

    @property
    def checked(self) -> bool:
        return self.share > SPOT_CHECK_SHARE

    def held(self, index: float, index_held: float) -> None:
        """The index with the spot held affine, beside ``index`` as measured."""
        self.isotropy_index_held = float(index_held)
        self.flagged = bool(abs(index - index_held) > SPOT_INDEX_SHARE * abs(index))

    def to_dict(self) -> dict:
        return asdict(self)


def non_affine(u: np.ndarray, affine: np.ndarray) -> np.ndarray:
    """(n,) |u - affine|^2 per particle of one solve ((n, dim) each)."""
    return np.sum((np.asarray(u) - np.asarray(affine)) ** 2, axis=1)


def spot_particles(a: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Indices of the SPOT_FRACTION most non-affine free particles (at least one)."""
    idx = np.flatnonzero(free)
    k = max(1, int(round(SPOT_FRACTION * len(idx))))
    return idx[np.argsort(a[idx], kind="stable")[-k:]]


def least_normal_stiffness(pi: np.ndarray, pj: np.ndarray, blocks: np.ndarray, position: np.ndarray,
                           spot: np.ndarray, separation=None) -> float:
    """The least n . K n over the pairs (pi, pj, their (m, dim, dim) blocks) with a particle
    in ``spot``; +inf where none.  ``separation``: a periodic cell's minimum image of a pair
    vector."""
    touch = np.isin(pi, spot) | np.isin(pj, spot)
    if not touch.any():
        return float("inf")
    d = position[pj[touch]] - position[pi[touch]]
    if separation is not None:
        d = separation(d)
    n = d / np.linalg.norm(d, axis=1)[:, None]
    return float(np.min(np.einsum("mi,mij,mj->m", n, blocks[touch], n)))


def soft_spot(a: np.ndarray, free: np.ndarray, position: np.ndarray, affine: float, separation=None) -> SoftSpot:
    """The figures of the per-particle non-affine sums ``a`` (n,) over the ``free`` (n,)
    particles at ``position`` (n, dim); ``affine``: the free particles' affine |eps x|^2,
    summed as ``a`` is (a relaxation under AFFINE_FLOOR of it is the solver's rounding).
    ``separation``: a periodic cell's minimum image (the spot's centre and radius across
    its seam)."""
    af = a[free]
    total = float(af.sum())
    top = spot_particles(a, free)
    if not total > AFFINE_FLOOR * affine:  # an affine relaxation (a lattice's): nothing is soft
        return SoftSpot(0.0, 1.0, len(top), position[top].mean(axis=0).tolist(), 0.0)
    share = float(a[top].sum()) / total
    p = position[top]
    if separation is not None:  # about the spot's first particle, across the seam
        p = p[0] + separation(p - p[0])
    centre = p.mean(axis=0)
    return SoftSpot(share=share, participation=total**2 / (len(af) * float(np.sum(af**2))), particles=len(top),
                    centre=centre.tolist(), radius=float(np.sqrt(np.mean(np.sum((p - centre) ** 2, axis=1)))))


def checked_spot(system, a: np.ndarray, relaxing: np.ndarray, affine: float, C: np.ndarray, tensor_held,
                 separation=None) -> SoftSpot:
    """``soft_spot`` of a tensor's relaxation ``a`` over the ``relaxing`` particles of the
    pair ``system``; where checked, the index of ``tensor_held(particles)`` (the raw C with the
    spot held) beside that of ``C`` (raw), and the spot's least normal stiffness (in the
    system's stiffness unit).  Finite bodies and periodic cells differ only in
    ``tensor_held`` and the ``separation`` of a pair."""
    spot = soft_spot(a, relaxing, system.position, affine, separation)
    if spot.checked:
        particles = spot_particles(a, relaxing)
        Ch = tensor_held(particles)
        spot.held(isotropy(0.5 * (C + C.T))["spread"], isotropy(0.5 * (Ch + Ch.T))["spread"])
        spot.least_normal_stiffness = least_normal_stiffness(
            system.pi.numpy(), system.pj.numpy(), system.blocks.numpy(), system.position, particles,
            separation) / system.stiffness_unit
    return spot
