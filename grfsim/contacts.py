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


def gap_tolerance(body, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """CONTACT_WIDTHS / beta_ij for pairs (i, j), in the user's length (beta is per D0)."""
    d0 = 2.0 * float(np.min(body.radius))
    beta = laws.of(body).contact_beta(body)
    return CONTACT_WIDTHS * d0 / series(beta[i], beta[j])


def _pairs_within(body, reach: np.ndarray, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs with D < reach_i + reach_j + their gap tolerance; ``extra`` bounds it per particle."""
    x = np.asarray(body.position, dtype=np.float64)
    cell = getattr(body, "cell", None)
    i, j = contact_pairs(x, reach + extra, cell)
    d = x[j] - x[i] if cell is None else cell.separation(x[j] - x[i])
    D = np.linalg.norm(d, axis=1)
    keep = D < reach[i] + reach[j] + gap_tolerance(body, i, j)
    return i[keep], j[keep]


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
