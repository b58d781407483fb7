"""The fill's counter-based random stream (SPEC section 4): trial t of a seed takes its
coordinates from splitmix64 of (splitmix64(seed) + t * dim + axis), 53 bits -> u in [0, 1),
x = lo + u * (hi - lo).  numpy here, Warp in ``kernels/fill_stream.py``: the same bits."""
from __future__ import annotations

import numpy as np
import warp as wp

from ..kernels.fill_stream import stream_kernel

_MASK64 = (1 << 64) - 1


def splitmix64(x):
    """numpy / int version of the stream's hash (uint64 arithmetic, wrapping)."""
    x = np.asarray(x, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = x + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def stream_key(seed: int) -> np.uint64:
    return splitmix64(np.uint64(int(seed) & _MASK64))


def trial_points(seed: int, t0: int, count: int, lo, hi) -> np.ndarray:
    """Trials t0 .. t0+count-1 of the stream (numpy): (count, dim) float64 in [lo, hi]."""
    lo = np.asarray(lo, dtype=np.float64)
    w = np.asarray(hi, dtype=np.float64) - lo
    dim = len(lo)
    t = np.arange(t0, t0 + count, dtype=np.uint64)
    key = stream_key(seed)
    out = np.empty((count, dim))
    with np.errstate(over="ignore"):
        for a in range(dim):
            h = splitmix64(key + t * np.uint64(dim) + np.uint64(a))
            u = (h >> np.uint64(11)).astype(np.float64) * 1.1102230246251565e-16
            out[:, a] = lo[a] + u * w[a]
    return out


def trial_points_device(seed: int, t0: int, count: int, lo, hi, device="cpu") -> np.ndarray:
    """The same trials from the Warp kernel (to show that the device stream is the numpy one)."""
    lo = np.asarray(lo, dtype=np.float64)
    w = np.asarray(hi, dtype=np.float64) - lo
    kern, vec = stream_kernel(len(lo))
    out = wp.zeros(count, dtype=vec, device=device)
    wp.launch(kern, count, inputs=[wp.uint64(int(stream_key(seed))), wp.int64(t0), vec(*lo), vec(*w), out],
              device=device)
    return out.numpy().astype(np.float64)


def radii_table(r1: float, alpha: float, count: int) -> np.ndarray:
    """r_1 = r1, r_i = alpha * r_{i-1} (sequential products, as the one-at-a-time loop)."""
    return np.cumprod(np.r_[float(r1), np.full(max(count - 1, 0), float(alpha))])
