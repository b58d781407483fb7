import numpy as np
import pytest


def random_body_arrays(n, dim=2, seed=0, packing=0.8, rmin=0.5, rmax=1.0):
    """Uniform random centres at a given packing fraction (overlapping): a stress test body."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(rmin, rmax, n)
    vol = np.sum(np.pi * r**2 if dim == 2 else 4 / 3 * np.pi * r**3) / packing
    L = vol ** (1 / dim)
    return rng.uniform(0, L, (n, dim)), r


def lattice_body_arrays(nx, ny, seed=0, jitter=0.02, spacing=1.9, rmin=0.9, rmax=1.0):
    """A jittered square lattice of slightly smaller-than-spacing particles (gently touching)."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny)), -1).reshape(-1, 2) * spacing
    x = g + rng.normal(0, jitter, g.shape)
    r = rng.uniform(rmin, rmax, len(x))
    return x, r


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
