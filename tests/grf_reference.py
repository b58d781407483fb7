"""The GRF fill one trial at a time, written plainly (SPEC sections 4 and 10): the loop the
library's batched fill must equal bit for bit.  Trial t takes its coordinates from the
library's stream (``trial_points``); every test is the kernels' float64 IEEE operations in
their order.  One loop for free regions, periodic cells and given radius sequences."""
from dataclasses import dataclass

import numpy as np

from grfsim.fill import trial_points

CHUNK = 4096  # trials drawn from the stream at a time (any size gives the same trials)


@dataclass
class Reference:
    """position (n, dim), radius (n,), rejections_before (n,): the loop's particles and the
    rejections counted before each; rejections, k_final, trials: its counts at the end."""
    position: np.ndarray
    radius: np.ndarray
    rejections_before: np.ndarray
    rejections: int
    k_final: int
    trials: int


def reference_grf(region, o_max, M, seed, *, r1=None, alpha=None, radii=None, rejection_count="total",
                  sampling="bbox", periodic=False) -> Reference:
    """Radii r1, alpha r1, alpha^2 r1, ... (each the last times alpha), or the sequence
    ``radii`` (the fill then also ends once it is placed).  ``sampling='region'``: a trial
    outside the region is not a trial.  ``periodic``: every trial is in the cell and each
    pair vector takes its minimum image, one conditional shift per axis."""
    keep = 1.0 - o_max
    L = region.hi - region.lo
    pos, rad, rej_before = [], [], []
    k, t, total, trials = 0, 0, 0, 0
    r = r1 if radii is None else radii[0]
    buf, buf_t0 = trial_points(seed, 0, CHUNK, region.lo, region.hi), 0
    while radii is None or len(rad) < len(radii):
        if t - buf_t0 >= CHUNK:
            buf_t0 = t
            buf = trial_points(seed, t, CHUNK, region.lo, region.hi)
        x = buf[t - buf_t0]
        t += 1
        inside = periodic or bool(region.contains(x[None, :])[0])
        if not inside and sampling == "region":
            continue  # not a trial
        ok = inside
        if ok and pos:
            d = np.asarray(pos) - x
            if periodic:
                for a in range(region.dim):
                    h, c = 0.5 * L[a], d[:, a]
                    d[:, a] = np.where(c > h, c - L[a], np.where(c < -h, c + L[a], c))
            D2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
            if region.dim == 3:
                D2 = D2 + d[:, 2] * d[:, 2]
            lim = keep * (r + np.asarray(rad))
            ok = bool(np.all(D2 >= lim * lim))
        if ok:
            pos.append(x)
            rad.append(r)
            rej_before.append(total)
            trials += 1
            if radii is None:
                r = alpha * r
            elif len(rad) < len(radii):
                r = radii[len(rad)]
            if rejection_count == "consecutive":
                k = 0
        elif k < M:
            k += 1
            total += 1
            trials += 1
        else:
            break
    return Reference(np.asarray(pos).reshape(-1, region.dim), np.asarray(rad), np.asarray(rej_before), total, k,
                     trials)
