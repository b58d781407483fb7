"""Pairs of particles within reach, found on the host by a cell list (vectorised numpy, O(n))."""
from __future__ import annotations

import numpy as np


def contact_pairs(position: np.ndarray, radius: np.ndarray, cell=None) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) with D_ij < radius_i + radius_j (``radius`` may be any reach: the
    physical radius for touching pairs, the attraction radius for bonds), by a cell list of
    cells of the largest 2 * radius.  ``cell``: a periodic ``grfsim.cell.Cell`` (in the
    positions' units): D by the minimum image."""
    x = np.asarray(position, dtype=np.float64)
    r = np.asarray(radius, dtype=np.float64)
    n, dim = x.shape
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    if cell is not None:
        return _periodic_pairs(x, r, cell)
    h = 2.0 * float(r.max())
    cell = np.floor((x - x.min(axis=0)) / h).astype(np.int64) + 1  # a margin of one cell
    dims = cell.max(axis=0) + 2
    stride = np.cumprod(np.r_[1, dims[:-1]])
    key = cell @ stride
    order = np.argsort(key, kind="stable")
    sk = key[order]
    I, J = [], []
    for off in np.array(np.meshgrid(*[[-1, 0, 1]] * dim, indexing="ij")).reshape(dim, -1).T:
        nk = key + off @ stride
        lo = np.searchsorted(sk, nk, "left")
        hi = np.searchsorted(sk, nk, "right")
        cnt = hi - lo
        i = np.repeat(np.arange(n), cnt)
        start = np.repeat(lo - np.r_[0, np.cumsum(cnt)[:-1]], cnt)
        j = order[np.arange(i.size) + start]
        keep = j > i
        i, j = i[keep], j[keep]
        d = np.linalg.norm(x[j] - x[i], axis=1)
        touch = d < r[i] + r[j]
        I.append(i[touch])
        J.append(j[touch])
    return np.concatenate(I), np.concatenate(J)


def _periodic_pairs(x: np.ndarray, r: np.ndarray, cell) -> tuple[np.ndarray, np.ndarray]:
    """contact_pairs in a periodic cell: cells of at least the largest 2 * radius that tile
    each periodic axis (one cell along an axis shorter than three), neighbour cells taken
    modulo the axis, D by the minimum image."""
    n, dim = x.shape
    h = 2.0 * float(r.max())
    xw, _ = cell.wrap(x)
    lo, L = np.asarray(cell.lo), cell.lengths
    coord = np.zeros((n, dim), dtype=np.int64)
    dims = np.ones(dim, dtype=np.int64)
    for a in range(dim):
        if cell.periodic[a]:
            m = int(L[a] // h) if h > 0 else 1
            dims[a] = m if m >= 3 else 1
            coord[:, a] = np.clip(np.floor((xw[:, a] - lo[a]) / L[a] * dims[a]).astype(np.int64), 0, dims[a] - 1)
        else:
            c = np.floor((xw[:, a] - xw[:, a].min()) / h).astype(np.int64)
            coord[:, a] = c
            dims[a] = int(c.max()) + 1
    stride = np.cumprod(np.r_[1, dims[:-1]])
    key = coord @ stride
    order = np.argsort(key, kind="stable")
    sk = key[order]
    I, J = [], []
    steps = [[0] if (cell.periodic[a] and dims[a] == 1) else [-1, 0, 1] for a in range(dim)]
    for off in np.array(np.meshgrid(*steps, indexing="ij")).reshape(dim, -1).T:
        nc = coord + off
        ok = np.ones(n, dtype=bool)
        for a in range(dim):
            if cell.periodic[a]:
                nc[:, a] %= dims[a]
            else:
                ok &= (nc[:, a] >= 0) & (nc[:, a] < dims[a])
        nk = np.where(ok, nc @ stride, -1)
        lo_i = np.searchsorted(sk, nk, "left")
        hi_i = np.where(ok, np.searchsorted(sk, nk, "right"), lo_i)
        cnt = hi_i - lo_i
        i = np.repeat(np.arange(n), cnt)
        start = np.repeat(lo_i - np.r_[0, np.cumsum(cnt)[:-1]], cnt)
        j = order[np.arange(i.size) + start]
        keep = j > i
        i, j = i[keep], j[keep]
        d = np.linalg.norm(cell.separation(xw[j] - xw[i]), axis=1)
        touch = d < r[i] + r[j]
        I.append(i[touch])
        J.append(j[touch])
    return np.concatenate(I), np.concatenate(J)
