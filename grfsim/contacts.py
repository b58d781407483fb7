"""Which pairs touch and which are bonded: one rule for every contact count grfsim reports
(the fabric tensors, the fill statistics, the engine's diagnostics).

A pair is **in contact** when its gap g = D - (r_i + r_j) is below one width of the
compression band's edge: g < CONTACT_WIDTHS / beta_ij, beta_ij the pair's band sharpness
(the series value of the particles' beta, per length; the contact law's ``contact_beta``:
for the Hertz law so sharp that a contact is an overlap).  The compression band's weight there
is still 0.5 erfc(1) = 0.079 of its law; beyond two widths it is under 0.3%.  Rounding can
no longer decide a lattice's bonds: the tolerance (2% of D0 at the default beta D0 = 50) is
far above float rounding of D, so a lattice at exact touching, or compressed or stretched
by less than a band width, has all its bonds in contact.
A pair is **bonded** (the network that carries force, compressive or tensile) when it is
inside its attraction range up to the same width: D < R_i + R_j + CONTACT_WIDTHS / beta_ij.
With R = r the bonds are the contacts.  Bonds are counted, not weighted by force: at a
lattice's rest state every pair force is zero, and a count keeps geometry apart from the
material's stiffness.
"""
from __future__ import annotations

import numpy as np

from . import laws
from .body import series
from .kernels.spec import CONTACT_WIDTHS  # band widths 1 / beta_ij beyond contact that still count as contact
from .pairs import contact_pairs
SAMPLE_LIMIT = 1_000_000  # particles counted on the host; a larger body is counted on its central part
# from this many particles a GPU, where there is one, lists the candidate pairs (at 1000x the
# thesis's body the isotropy stage, this search among its work, took 57-80 s on an H100)
DEVICE_PAIRS_FROM = 200_000
PAIR_DEVICE = "cuda:0"  # the device that lists them (None: the host always)


def gap_tolerance(body, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """CONTACT_WIDTHS / beta_ij for pairs (i, j), in the user's length (beta is per D0)."""
    d0 = 2.0 * float(np.min(body.radius))
    beta = laws.of(body).contact_beta(body)
    return CONTACT_WIDTHS * d0 / series(beta[i], beta[j])


def _pairs_within(body, reach: np.ndarray, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs with D < reach_i + reach_j + their gap tolerance; ``extra`` bounds it per particle."""
    x = np.asarray(body.position, dtype=np.float64)
    cell = getattr(body, "cell", None)
    dev = _pair_device(body)
    i, j = contact_pairs(x, reach + extra, cell) if dev is None else _device_candidates(body, dev)
    d = x[j] - x[i] if cell is None else cell.separation(x[j] - x[i])
    D = np.linalg.norm(d, axis=1)
    keep = D < reach[i] + reach[j] + gap_tolerance(body, i, j)
    return i[keep], j[keep]


def _pair_device(body) -> str | None:
    """The device that lists a body's candidate pairs: PAIR_DEVICE for a body in free space of
    DEVICE_PAIRS_FROM particles or more where that device exists, else None (the host)."""
    if PAIR_DEVICE is None or body.n < DEVICE_PAIRS_FROM or getattr(body, "cell", None) is not None:
        return None
    import warp as wp

    wp.init()
    return PAIR_DEVICE if PAIR_DEVICE.split(":")[0] != "cuda" or wp.is_cuda_available() else None


def _device_candidates(body, device: str) -> tuple[np.ndarray, np.ndarray]:
    """Every pair (i < j) with D < max(R, r)_i + max(R, r)_j + BAND_TAIL / beta_ij (beta the
    contact rule's), sorted by (i, j): a superset of both rules' pairs (BAND_TAIL >=
    CONTACT_WIDTHS), listed on ``device`` by ``linear.pairs.pair_list``; the rules' exact test
    is the host's, on these."""
    import warp as wp

    from .linear.pairs import pair_list

    d0 = 2.0 * float(np.min(body.radius))
    vec = wp.types.vector(body.dim, wp.float64)
    r = np.asarray(body.radius, dtype=np.float64) / d0
    R = np.maximum(np.asarray(body.attraction_radii(), dtype=np.float64) / d0, r)
    beta = np.ascontiguousarray(laws.of(body).contact_beta(body), dtype=np.float64)
    arr = lambda a, t=wp.float64: wp.array(np.ascontiguousarray(a), dtype=t, device=device)  # noqa: E731
    pi, pj = pair_list(arr(np.asarray(body.position, dtype=np.float64) / d0, vec), arr(r), arr(R), arr(beta),
                       ("attraction", 1.0), device)
    i, j = pi.numpy().astype(np.int64), pj.numpy().astype(np.int64)
    order = np.lexsort((j, i))
    return i[order], j[order]


def _widest(body) -> np.ndarray:
    """Half the largest gap tolerance of any pair a particle is in (a search margin)."""
    d0 = 2.0 * float(np.min(body.radius))
    beta = laws.of(body).contact_beta(body)
    return np.full(body.n, 0.5 * CONTACT_WIDTHS * d0 / series(beta.min(), beta.min()) * (1 + 1e-9))


def touching_pairs(body) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) in contact by the rule above."""
    return _pairs_within(body, np.asarray(body.radius, dtype=np.float64), _widest(body))


def bonded_pairs(body) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) bonded by the rule above."""
    return _pairs_within(body, np.asarray(body.attraction_radii(), dtype=np.float64), _widest(body))


def contacts_per_particle(body) -> float:
    """Mean contacts per particle, 2 C / n (C contacts); a body of over SAMPLE_LIMIT
    particles counts the SAMPLE_LIMIT nearest its centroid and gives their mean."""
    if body.n > SAMPLE_LIMIT:
        d2 = np.sum((body.position - body.position.mean(axis=0)) ** 2, axis=1)
        body = body.take(np.argpartition(d2, SAMPLE_LIMIT)[:SAMPLE_LIMIT])
    i, _ = touching_pairs(body)
    return 2.0 * i.size / body.n
