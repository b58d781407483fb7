"""Figures of a cured 2D body that the benchmarks compare: packing fraction (two measures),
contacts and bonds per particle, and the fabric of both (grfsim.contacts' rule).

    from bodystats import body_figures
    body_figures(body)  # {"packing_hull", "packing_interior", "contacts_per_particle", ...}

Packing fraction, two ways, because a cured GRF body has overlaps and a rough surface:

- ``packing_hull``: the particles' area (pi r^2 summed, overlaps counted twice, as the
  fill's own packing fraction counts them) over the area of the convex hull of the centres
  grown by the mean radius (hull area + perimeter r + pi r^2: the Minkowski sum with a
  disk).  It sees the whole body, so a body that contracts or swells under its cure shows;
  the growth by the mean radius stands for the surface particles' outer halves.
- ``packing_interior``: the fraction of a central disk (radius INTERIOR of the hull's
  equivalent radius) covered by at least one particle, sampled on a square grid of
  spacing GRID r_min, or, where that grid would pass MAX_POINTS points (bodies above ~6e4
  particles), the coarser grid of MAX_POINTS, so its cost stays bounded at any size.  It
  counts the union of the disks (an overlap once) and no surface, so it is the bulk's own
  figure, independent of how the surface layer sits.
"""
from __future__ import annotations

import math

import numpy as np

import common  # noqa: F401  (grfsim on the path)
from grfsim import contacts
from grfsim.isotropy import Fabric

INTERIOR = 0.6  # the sampled disk's radius over the body's equivalent radius
GRID = 0.1      # sample spacing, in the smallest radius
MAX_POINTS = 10_000_000  # at most this many samples (the grid's spacing grows above)


def packing_hull(position: np.ndarray, radius: np.ndarray) -> float:
    """sum(pi r^2) / area(hull(centres) grown by mean r).  position (n, 2), radius (n,)."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(position)
    r = float(np.mean(radius))
    area = hull.volume + hull.area * r + math.pi * r * r  # 2D: volume is the area, area the perimeter
    return float(np.sum(math.pi * radius**2) / area)


def packing_interior(position: np.ndarray, radius: np.ndarray) -> float:
    """The covered fraction of the central disk (see the module docstring)."""
    from scipy.spatial import ConvexHull, cKDTree

    c = position.mean(axis=0)
    R = INTERIOR * math.sqrt(ConvexHull(position).volume / math.pi)
    h = max(GRID * float(np.min(radius)), R * math.sqrt(math.pi / MAX_POINTS))
    g = np.arange(-R, R + h, h)
    X, Y = np.meshgrid(g, g)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    pts = pts[np.sum(pts**2, axis=1) <= R * R] + c
    tree = cKDTree(position)
    covered = np.zeros(len(pts), dtype=bool)
    for lo in range(0, len(pts), 200_000):  # bounded memory
        d, i = tree.query(pts[lo:lo + 200_000], k=8)
        covered[lo:lo + 200_000] = np.any(d < radius[i], axis=1)
    return float(covered.mean())


def body_figures(body) -> dict:
    """Packing (both measures), contacts and bonds per particle, fabric anisotropy of both."""
    x = np.asarray(body.position, dtype=np.float64)
    r = np.broadcast_to(np.asarray(body.radius, dtype=np.float64), (body.n,)).copy()
    fab = Fabric.of(body)
    if body.cell is not None:  # a periodic cell: the particles' measure over the cell's
        ball = np.pi * r**2 if body.dim == 2 else 4.0 / 3.0 * np.pi * r**3
        return {"n": int(body.n), "packing_cell": float(np.sum(ball) / np.prod(body.cell.lengths)),
                "contacts_per_particle": contacts.contacts_per_particle(body), "bonds_per_particle": 2.0 * fab.bonds / body.n,
                "fabric_anisotropy": fab.anisotropy, "bond_fabric_anisotropy": fab.bond_anisotropy}
    return {"n": int(body.n), "packing_hull": packing_hull(x, r), "packing_interior": packing_interior(x, r),
            "contacts_per_particle": contacts.contacts_per_particle(body),
            "bonds_per_particle": 2.0 * fab.bonds / body.n,
            "fabric_anisotropy": fab.anisotropy, "bond_fabric_anisotropy": fab.bond_anisotropy}


CURE_FIELDS = ("method", "cured", "reason", "fragmented", "steps", "periods", "seconds", "kinetic_per_particle",
               "max_speed", "max_force", "background_damping", "dt", "dt_limited_by")


def cure_summary(r) -> dict:
    """A ``CureResult``'s figures (no history)."""
    return {k: getattr(r, k) for k in CURE_FIELDS}


def linear_summary(lin) -> dict:
    """A ``LinearReport``: each specimen's stiffness, n and residual force, the linear
    isotropic deviation by angle and its mean, the tensor's figures (no E(theta) table)."""
    d = lin.to_dict()
    t = d["tensor"] or {}
    dev = d["isotropic_deviation"]
    return {"platen": d["platen"], "stiffness": d["stiffness"], "isotropic_deviation": dev,
            "mean": float(np.mean(list(dev.values()))) if dev else float("nan"),
            "specimens": [{k: s[k] for k in ("angle", "stiffness", "bottom", "top", "poisson_ratio", "iterations",
                                             "balance")} for s in d["specimens"]],
            "tensor": {k: t[k] for k in ("C", "isotropy_index", "distance_to_isotropic", "bulk", "shear", "E_mean",
                                         "E_min", "E_max", "nu_mean", "balance", "stress", "rattlers", "periodic",
                                         "soft_spot") if k in t}}
