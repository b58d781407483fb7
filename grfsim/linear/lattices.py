"""Perfect lattices with known elastic constants (the checks of SPEC section 8).

- Hexagonal lattice of spacing a, nearest-neighbour springs k at rest: isotropic in 2D with
  E = 2k / sqrt(3), nu = 1/3 (2D moduli, force per length, for any a).
- Square lattice, nearest springs k1 and diagonal springs k2: C11 = C22 = k1 + k2,
  C12 = C66 = k2.
- The banded body of touching equal disks on a hexagonal lattice: every contact sits at
  g = 0, where the pair force vanishes, so the body is at force balance, and the pair
  stiffness there is phi''(r_i + r_j) = (k_c erf(beta (r_i + r_j)) + k_t erf(beta (R_i + R_j
  - r_i - r_j))) / 2 (pair values): the average of the two sides of the kink.  The second
  neighbours (sqrt(3) a) lie beyond the reach when lambda = 1.5 and beta D0 >= 25.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import erf

from ..body import Body
from ..material import BETA


def hex_patch(side: int, a: float = 1.0) -> np.ndarray:
    """(n, 2) nodes of a hexagon-shaped patch with ``side`` bonds along each edge."""
    q, r = np.meshgrid(np.arange(-side, side + 1), np.arange(-side, side + 1), indexing="ij")
    keep = np.abs(q + r) <= side
    q, r = q[keep].astype(float), r[keep].astype(float)
    return a * np.column_stack([q + 0.5 * r, r * math.sqrt(3) / 2])


def hex_disk(radius: float, a: float = 1.0) -> np.ndarray:
    """(n, 2) hexagonal-lattice nodes within ``radius`` of the origin (one node at it)."""
    m = int(math.ceil(radius / a / (math.sqrt(3) / 2))) + 2
    x = hex_patch(2 * m, a)
    return x[np.hypot(x[:, 0], x[:, 1]) <= radius]


def square_patch(m: int, a: float = 1.0) -> np.ndarray:
    """(m * m, 2) nodes of an m x m square lattice."""
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    return a * np.column_stack([i.ravel(), j.ravel()]).astype(float)


def bonds(x: np.ndarray, length: float, rtol: float = 1e-9) -> np.ndarray:
    """(m, 2) pairs i < j at distance ``length`` (to ``rtol``)."""
    from scipy.spatial import cKDTree

    p = cKDTree(x).query_pairs(length * (1 + rtol), output_type="ndarray")
    d = np.linalg.norm(x[p[:, 1]] - x[p[:, 0]], axis=1)
    return p[np.abs(d - length) <= rtol * length]


def hex_body(radius: float, r: float = 0.5, *, k_c: float = 1.0, k_t: float = 1.0, beta: float = BETA,
             attraction_ratio: float = 1.5) -> Body:
    """A disk of touching equal disks (radius r) on a hexagonal lattice, at force balance."""
    x = hex_disk(radius, 2 * r)
    return Body(position=x, radius=r, mass=1.0, k_c=k_c, k_t=k_t, beta=beta, attraction_ratio=attraction_ratio)


def contact_stiffness(body: Body) -> float:
    """phi''(r_i + r_j) of two of the body's equal particles (pair values in series)."""
    r = float(body.radius[0])
    D0 = 2 * float(np.min(body.radius))
    rs, Rs = 2 * r / D0, 2 * r * body.attraction_ratio / D0
    b = float(np.atleast_1d(body.beta)[0]) / 2
    kc, kt = float(np.atleast_1d(body.k_c)[0]) / 2, float(np.atleast_1d(body.k_t)[0]) / 2
    return 0.5 * (kc * erf(b * rs) + kt * erf(b * (Rs - rs)))


# ---- periodic cells of the same lattices (grfsim.cell) ------------------------------------------
def hex_cell(nx: int, ny: int, a: float = 1.0):
    """(positions (nx ny, 2), Cell) of a hexagonal lattice of spacing a tiling a periodic
    cell of nx x ny nodes (ny even: the rows' offsets repeat): nx a by ny a sqrt(3) / 2."""
    from ..cell import Cell

    if ny % 2:
        raise ValueError("ny must be even for the rows to repeat across the seam")
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x = a * np.column_stack([(i + 0.5 * (j % 2)).ravel() + 0.25, (j * math.sqrt(3) / 2).ravel() + 0.25])
    return x, Cell((0.0, 0.0), (nx * a, ny * a * math.sqrt(3) / 2))


def square_cell(m: int, a: float = 1.0):
    """(positions (m m, 2), Cell) of an m x m square lattice of spacing a, periodic."""
    from ..cell import Cell

    return square_patch(m, a) + 0.25 * a, Cell((0.0, 0.0), (m * a, m * a))


def honeycomb_cell(nx: int, ny: int, a: float = 1.0):
    """(positions (2 nx ny, 2), Cell) of a honeycomb lattice of bond length a, periodic: the
    hexagonal lattice of spacing sqrt(3) a with a two-node basis (0, 0) and (0, a)."""
    s = math.sqrt(3) * a
    base, cell = hex_cell(nx, ny, s)
    x = np.vstack([base, base + [0.0, a]])
    return x, cell


def periodic_bonds(x: np.ndarray, cell, length: float, rtol: float = 1e-9) -> np.ndarray:
    """(m, 2) pairs i < j at minimum-image distance ``length`` (to ``rtol``) in ``cell``."""
    from ..pairs import contact_pairs

    i, j = contact_pairs(x, np.full(len(x), 0.5 * length * (1 + 10 * rtol)), cell)
    d = np.linalg.norm(cell.separation(x[j] - x[i]), axis=1)
    keep = np.abs(d - length) <= rtol * length
    return np.column_stack([i[keep], j[keep]])
