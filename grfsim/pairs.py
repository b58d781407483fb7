"""Pairs of particles within reach, found on the host by a cell list (vectorised numpy, O(n))."""
from __future__ import annotations

import numpy as np


def contact_pairs(position: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) with D_ij < radius_i + radius_j (``radius`` may be any reach: the
    physical radius for touching pairs, the attraction radius for bonds), by a cell list of
    cells of the largest 2 * radius."""
    x = np.asarray(position, dtype=np.float64)
    r = np.asarray(radius, dtype=np.float64)
    n, dim = x.shape
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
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
