"""Fill regions: disk, rectangle, polygon (2D); sphere, box, cylinder (3D); a periodic box
(2D or 3D, every axis periodic: SPEC section 10).

A region knows its bounding box, its area (2D) or volume (3D), whether points lie inside
(numpy, float64, written so that the fill kernel's test is the same sequence of IEEE
operations), and the numbers the fill kernel needs (``kind`` and a flat parameter list).
A centre on the boundary counts as inside.

Before any region is built, the estimate and the command line's checks read a region from
its scene-document spec alone, here too: ``region_measures`` (measure, bounding box, the
measure grown by a margin) and ``spec_bounds``; ``ROUND_SHAPES`` says which shapes are round
about their ``center`` with their ``radius``.  A new shape is its model in ``scene.py``, its
inside test in ``kernels/fill_stream.py`` and its entries here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .cell import Cell
from .kernels.fill_stream import (REGION_BOX, REGION_CYLINDER, REGION_DISK, REGION_PERIODIC, REGION_POLYGON,
                                  REGION_RECTANGLE, REGION_SPHERE)

ROUND_SHAPES = ("disk", "sphere", "cylinder")  # round about center, of radius (a cylinder: across z)
KINDS = {"disk": REGION_DISK, "rectangle": REGION_RECTANGLE, "polygon": REGION_POLYGON, "sphere": REGION_SPHERE,
         "box": REGION_BOX, "cylinder": REGION_CYLINDER, "periodic_box": REGION_PERIODIC}


@dataclass
class Region:
    shape: str
    dim: int
    lo: np.ndarray
    hi: np.ndarray
    params: np.ndarray  # kernel parameters (float64)
    measure: float  # area or volume
    inradius: float  # an upper bound on the radius of a ball inside (exact but for polygons): "too small" checks

    @property
    def kind(self) -> int:
        return KINDS[self.shape]

    @property
    def periodic(self) -> bool:
        return self.shape == "periodic_box"

    @property
    def cell(self) -> Cell | None:
        """The periodic cell of a periodic box (None for the other shapes)."""
        return Cell(tuple(self.lo), tuple(self.hi)) if self.periodic else None

    def contains(self, p: np.ndarray) -> np.ndarray:
        """(m, dim) float64 points -> (m,) bool, the same arithmetic as the fill kernel."""
        p = np.asarray(p, dtype=np.float64)
        q = self.params
        if self.shape == "periodic_box":  # every point is in the cell (up to a wrap)
            return np.ones(len(p), dtype=bool)
        if self.shape == "disk":
            dx, dy = p[:, 0] - q[0], p[:, 1] - q[1]
            return dx * dx + dy * dy <= q[2] * q[2]
        if self.shape == "sphere":
            dx, dy, dz = p[:, 0] - q[0], p[:, 1] - q[1], p[:, 2] - q[2]
            return dx * dx + dy * dy + dz * dz <= q[3] * q[3]
        if self.shape in ("rectangle", "box"):
            d = self.dim
            return np.all((p >= q[:d]) & (p <= q[d:2 * d]), axis=1)
        if self.shape == "cylinder":  # axis along z: centre (x, y), radius, z range
            dx, dy = p[:, 0] - q[0], p[:, 1] - q[1]
            return (dx * dx + dy * dy <= q[2] * q[2]) & (p[:, 2] >= q[3]) & (p[:, 2] <= q[4])
        # polygon: even-odd crossing test over the edges (vertices in q, flattened)
        v = q.reshape(-1, 2)
        x, y = p[:, 0], p[:, 1]
        inside = np.zeros(len(p), dtype=bool)
        m = len(v)
        for e in range(m):
            xa, ya = v[e]
            xb, yb = v[(e + 1) % m]
            crosses = (ya > y) != (yb > y)
            with np.errstate(divide="ignore", invalid="ignore"):
                xc = xa + (y - ya) * (xb - xa) / (yb - ya)
            inside ^= crosses & (x < xc)
        return inside


def _vec(name, v, d):
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (d,) or not np.all(np.isfinite(a)):
        raise InputError(name, f"must be {d} finite numbers, got {v!r}")
    return a


def _positive(name, v):
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise InputError(name, f"must be a finite number > 0, got {v!r}")
    return float(v)


def _segments_cross(p1, p2, p3, p4) -> bool:
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    d1, d2 = orient(p3, p4, p1), orient(p3, p4, p2)
    d3, d4 = orient(p1, p2, p3), orient(p1, p2, p4)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return True

    def on(a, b, c):  # c collinear with a-b and within its box
        return (min(a[0], b[0]) <= c[0] <= max(a[0], b[0])) and (min(a[1], b[1]) <= c[1] <= max(a[1], b[1]))

    return bool((d1 == 0 and on(p3, p4, p1)) or (d2 == 0 and on(p3, p4, p2)) or
                (d3 == 0 and on(p1, p2, p3)) or (d4 == 0 and on(p1, p2, p4)))


def make_region(spec: dict, prefix: str = "fill.region") -> Region:
    """Build a region from its scene-document dict (``shape`` and its fields)."""
    if not isinstance(spec, dict) or "shape" not in spec:
        raise InputError(prefix, "must be a table with a 'shape'")
    shape = spec["shape"]
    if shape not in KINDS:
        raise InputError(f"{prefix}.shape", f"must be one of {sorted(KINDS)}, got {shape!r}")
    if shape == "disk":
        c, r = _vec(f"{prefix}.center", spec.get("center", [0, 0]), 2), _positive(f"{prefix}.radius", spec.get("radius"))
        return Region(shape, 2, c - r, c + r, np.r_[c, r], math.pi * r * r, r)
    if shape == "sphere":
        c, r = _vec(f"{prefix}.center", spec.get("center", [0, 0, 0]), 3), _positive(f"{prefix}.radius", spec.get("radius"))
        return Region(shape, 3, c - r, c + r, np.r_[c, r], 4 / 3 * math.pi * r**3, r)
    if shape in ("rectangle", "box", "periodic_box"):
        d = 2 if shape == "rectangle" else 3
        if shape == "periodic_box":  # 2D or 3D by its corners
            m = spec.get("min")
            d = len(m) if isinstance(m, (list, tuple, np.ndarray)) and len(m) in (2, 3) else 2
        lo, hi = _vec(f"{prefix}.min", spec.get("min"), d), _vec(f"{prefix}.max", spec.get("max"), d)
        if np.any(hi <= lo):
            raise InputError(f"{prefix}.max", f"must exceed min in every axis (min={lo.tolist()}, max={hi.tolist()})")
        return Region(shape, d, lo, hi, np.r_[lo, hi], float(np.prod(hi - lo)), float(np.min(hi - lo)) / 2)
    if shape == "cylinder":
        c = _vec(f"{prefix}.center", spec.get("center", [0, 0]), 2)
        r = _positive(f"{prefix}.radius", spec.get("radius"))
        h = _positive(f"{prefix}.height", spec.get("height"))
        z0 = float(spec.get("z_min", 0.0))
        lo, hi = np.r_[c - r, z0], np.r_[c + r, z0 + h]
        return Region(shape, 3, lo, hi, np.r_[c, r, z0, z0 + h], math.pi * r * r * h, min(r, h / 2))
    # polygon
    v = np.asarray(spec.get("vertices"), dtype=np.float64)
    name = f"{prefix}.vertices"
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.all(np.isfinite(v)):
        raise InputError(name, "must be at least 3 finite [x, y] vertices")
    m = len(v)
    if np.any(np.all(v == np.roll(v, -1, axis=0), axis=1)):
        raise InputError(name, "has repeated consecutive vertices (a degenerate edge)")
    area = 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    span = float(np.max(np.ptp(v, axis=0)))
    if abs(area) <= 1e-12 * span * span:
        raise InputError(name, "encloses no area (degenerate polygon)")
    for a in range(m):
        for b in range(a + 1, m):
            if b == a + 1 or (a == 0 and b == m - 1):
                continue  # neighbouring edges share a vertex
            if _segments_cross(v[a], v[(a + 1) % m], v[b], v[(b + 1) % m]):
                raise InputError(name, f"is self-intersecting (edges {a} and {b} cross)")
    lo, hi = v.min(axis=0), v.max(axis=0)
    return Region(shape, 2, lo, hi, v.ravel().copy(), abs(area), _polygon_inradius_bound(v, abs(area)))


def _polygon_inradius_bound(v: np.ndarray, area: float) -> float:
    """An upper bound on the radius of a disk inside a simple polygon, valid for every simple
    polygon: the "too small for r1" checks refuse only what truly cannot hold the disk.
    A disk of radius rho inside has pi rho^2 <= area and 2 rho <= each bounding-box extent;
    for a convex polygon also rho <= 2 area / perimeter (not a bound for a non-convex one:
    a star's long boundary makes it tiny)."""
    bound = min(math.sqrt(area / math.pi), float(np.min(np.ptp(v, axis=0))) / 2)
    e = np.roll(v, -1, axis=0) - v
    turn = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    if np.all(turn >= 0) or np.all(turn <= 0):  # convex
        bound = min(bound, 2 * area / float(np.sum(np.linalg.norm(e, axis=1))))
    return bound


# ---- a region from its scene-document spec alone (the estimate, the command line's checks) --------
def region_measures(region, scale: float) -> tuple[float, float, callable]:
    """(measure, bounding-box measure, grown(rho)) of a region spec with lengths divided by
    ``scale``; grown(rho) is the measure of the region grown by rho (Steiner's formula; for a
    polygon an upper bound: A + 2 L rho + m pi rho^2, or the grown box if less).  A figure
    past float64's range is math.inf."""
    with np.errstate(all="ignore"):
        area, box, grown = _measures(region, np.float64(scale))

    def grown_by(r):
        with np.errstate(all="ignore"):
            return _real(grown(np.float64(r)))
    return _real(area), _real(box), grown_by


def _real(x) -> float:
    x = float(x)
    return math.inf if math.isnan(x) else x


def _measures(region, scale):
    sh = region.shape
    pi = np.float64(math.pi)

    def L(x):
        return np.float64(x) / scale

    if sh in ("disk", "sphere"):
        a = L(region.radius)
        if sh == "disk":
            return pi * a * a, 4 * a * a, lambda r: pi * (a + r) ** 2
        return 4 / 3 * pi * a**3, 8 * a**3, lambda r: 4 / 3 * pi * (a + r) ** 3
    if sh == "periodic_box":  # a torus: no boundary to grow
        a = np.prod([max(L(h) - L(l), np.float64(0.0)) for l, h in zip(region.min, region.max)])
        return a, a, lambda r: a
    if sh in ("rectangle", "box"):
        e = [max(L(h) - L(l), np.float64(0.0)) for l, h in zip(region.min, region.max)]
        if sh == "rectangle":
            w, h = e
            return w * h, w * h, lambda r: w * h + 2 * (w + h) * r + pi * r * r
        a, b, c = e
        return (a * b * c, a * b * c,
                lambda r: a * b * c + 2 * (a * b + b * c + c * a) * r + pi * (a + b + c) * r * r + 4 / 3 * pi * r**3)
    if sh == "cylinder":
        a, h = L(region.radius), L(region.height)
        return (pi * a * a * h, 4 * a * a * h,
                lambda r: pi * a * a * h + 2 * pi * a * (a + h) * r + pi * (h + pi * a) * r * r + 4 / 3 * pi * r**3)
    v = np.asarray(region.vertices, dtype=np.float64) / scale
    w = np.roll(v, -1, axis=0)
    area = abs(0.5 * np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))
    perim = np.sum(np.hypot(*(w - v).T))
    bw, bh = np.ptp(v, axis=0)
    m = len(v)
    return area, bw * bh, lambda r: min(area + 2 * perim * r + m * pi * r * r, (bw + 2 * r) * (bh + 2 * r))


def spec_bounds(reg) -> tuple[list, list]:
    """(lo, hi) corners of a region spec's bounding box (a periodic box: its cell)."""
    if reg.shape in ("disk", "sphere"):
        return ([c - reg.radius for c in reg.center], [c + reg.radius for c in reg.center])
    if reg.shape == "polygon":
        xs, ys = [v[0] for v in reg.vertices], [v[1] for v in reg.vertices]
        return [min(xs), min(ys)], [max(xs), max(ys)]
    if reg.shape == "cylinder":
        return ([reg.center[0] - reg.radius, reg.center[1] - reg.radius, reg.z_min],
                [reg.center[0] + reg.radius, reg.center[1] + reg.radius, reg.z_min + reg.height])
    return list(reg.min), list(reg.max)
