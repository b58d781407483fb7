"""Synthetic bodies for demos and benchmarks (not the GRF fill: see ``fill``)."""
from __future__ import annotations

import numpy as np

from . import material as defaults
from .body import Body


def dense_random_body(n: int, dim: int = 2, *, packing: float = 0.8, rmin: float = 0.5, rmax: float = 1.0,
                      seed: int = 0, k_c: float = defaults.K_C, k_t: float = defaults.K_T, damping_ratio: float = 0.5,
                      beta: float = defaults.BETA, attraction_ratio: float = defaults.ATTRACTION_RATIO,
                      tension: bool = True,
                      sort: bool = False) -> Body:
    """``n`` particles of radii uniform in [rmin, rmax] at random centres in a square (cube)
    holding them at the given packing fraction: dense and overlapping, like a GRF body before
    it cures.  Density 1; damping ``damping_ratio`` of critical for the middle particle's pair.
    Centres come out in random order (as a GRF fill does) unless ``sort``."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(rmin, rmax, n)
    m = np.pi * r**2 if dim == 2 else 4.0 / 3.0 * np.pi * r**3
    vol = float(np.sum(m)) / packing
    x = rng.uniform(0.0, vol ** (1.0 / dim), (n, dim))
    if sort:
        x = x[np.lexsort(x.T[::-1])]
    m_mid = float(np.median(m))
    c_c = damping_ratio * 2.0 * np.sqrt(k_c * m_mid)
    c_t = damping_ratio * 2.0 * np.sqrt(k_t * m_mid) if tension else 0.0
    return Body(position=x, radius=r, mass=m, k_c=k_c, k_t=k_t if tension else 0.0, c_c=c_c, c_t=c_t,
                beta=beta, attraction_ratio=attraction_ratio if tension else 1.0)
