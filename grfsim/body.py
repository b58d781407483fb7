"""A body: particles and their materials, in the user's units (plain numpy data).

Shapes: ``position`` (n, dim), ``velocity`` (n, dim), ``radius`` (n,). Every material
constant is either a float (the same for every particle, passed to kernels as a scalar)
or an array of shape (n,).  Units are the user's: length, mass, time of their choosing;
stiffness is force/length, damping force*time/length, ``beta`` is per D0 (non-dimensional).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .cell import Cell, tiled
from . import material as defaults
from . import laws
from .errors import InputError
from .laws.mixing import series  # noqa: F401  (the series rule, eq. 12: grfsim.body.series)

MATERIAL_FIELDS = ("k_c", "k_t", "c_c", "c_t", "beta")
Scalar = float | np.ndarray


def _as_field(name: str, value, n: int, *, positive: bool, allow_zero: bool = False):
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        v = float(arr)
        if not np.isfinite(v):
            raise InputError(name, f"must be finite, got {v}")
        if positive and (v < 0 or (v == 0 and not allow_zero)):
            raise InputError(name, f"must be {'>= 0' if allow_zero else '> 0'}, got {v}")
        return v
    if arr.shape != (n,):
        raise InputError(name, f"must be a scalar or an array of shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(name, "must be finite everywhere")
    if positive:
        bad = arr < 0 if allow_zero else arr <= 0
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InputError(name, f"must be {'>= 0' if allow_zero else '> 0'}; particle {k} has {arr[k]}")
    if np.all(arr == arr[0]):
        return float(arr[0])  # uniform: pass as a scalar
    return arr


@dataclass
class Body:
    """Particles with per-particle radius, attraction radius, mass and material.

    ``attraction_radius`` may be given directly (array, R >= r) or as ``attraction_ratio``
    (lambda, R = lambda * r; default 1.5). ``attraction_ratio = 1`` means no tensile band.
    """

    position: np.ndarray
    radius: Scalar
    mass: Scalar
    k_c: Scalar | None = None  # (a Hertz body: its reference stiffness, derived when not given)
    k_t: Scalar = 0.0
    c_c: Scalar = 0.0
    c_t: Scalar = 0.0
    beta: Scalar = defaults.BETA
    attraction_ratio: float | None = defaults.ATTRACTION_RATIO
    attraction_radius: np.ndarray | None = None
    velocity: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    cell: Cell | None = None  # a periodic cell (grfsim.cell): pair vectors by the minimum image
    # the contact law (grfsim.laws): "banded" (k_c ... beta above) or "hertz" (the fields below)
    law: str = "banded"
    youngs_modulus: Scalar = 0.0  # E (force / length^2), Hertz only
    poisson_ratio: Scalar = defaults.POISSON_RATIO  # nu, Hertz only
    restitution: float = defaults.RESTITUTION  # e in (0, 1], Hertz only (1: undamped)
    overlap: float = defaults.HERTZ_OVERLAP  # the largest overlap expected, in D0 (Hertz: sets the step)

    def __post_init__(self):
        pos = np.asarray(self.position, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] not in (2, 3):
            raise InputError("position", f"must have shape (n, 2) or (n, 3), got {pos.shape}")
        n = pos.shape[0]
        if n == 0:
            raise InputError("position", "the scene is empty (0 particles)")
        if not np.all(np.isfinite(pos)):
            k = int(np.argmax(~np.all(np.isfinite(pos), axis=1)))
            raise InputError("position", f"must be finite; particle {k} is {pos[k]}")
        self.position = pos
        if self.velocity is None:
            self.velocity = np.zeros_like(pos)
        vel = np.asarray(self.velocity, dtype=np.float64)
        if vel.shape != pos.shape:
            raise InputError("velocity", f"must have shape {pos.shape}, got {vel.shape}")
        if not np.all(np.isfinite(vel)):
            raise InputError("velocity", "must be finite")
        self.velocity = vel
        r = np.broadcast_to(np.asarray(self.radius, dtype=np.float64), (n,)).copy()
        if not np.all(np.isfinite(r)) or np.any(r <= 0):
            k = int(np.argmax(~(np.isfinite(r) & (r > 0))))
            raise InputError("radius", f"must be > 0 and finite; particle {k} has {r[k]}")
        self.radius = r
        self.mass = _as_field("mass", self.mass, n, positive=True)
        laws.get(self.law, "law")
        if self.law == "hertz":
            self._hertz(n)
        elif self.k_c is None:
            raise InputError("k_c", "must be given for the banded law")
        self.k_c = _as_field("k_c", self.k_c, n, positive=True)
        self.k_t = _as_field("k_t", self.k_t, n, positive=True, allow_zero=True)
        self.c_c = _as_field("c_c", self.c_c, n, positive=True, allow_zero=True)
        self.c_t = _as_field("c_t", self.c_t, n, positive=True, allow_zero=True)
        self.beta = _as_field("beta", self.beta, n, positive=True)
        if self.attraction_radius is not None:
            R = np.broadcast_to(np.asarray(self.attraction_radius, dtype=np.float64), (n,)).copy()
            if np.any(~np.isfinite(R)) or np.any(R < r * (1 - 1e-12)):
                k = int(np.argmax(~(np.isfinite(R) & (R >= r * (1 - 1e-12)))))
                raise InputError("attraction_radius", f"must be >= radius; particle {k} has R={R[k]} < r={r[k]}")
            ratio = R / r
            if np.allclose(ratio, ratio[0], rtol=1e-12, atol=0):
                self.attraction_ratio, self.attraction_radius = float(ratio[0]), None
            else:
                self.attraction_radius, self.attraction_ratio = R, None
        else:
            lam = defaults.ATTRACTION_RATIO if self.attraction_ratio is None else float(self.attraction_ratio)
            if not np.isfinite(lam) or lam < 1:
                raise InputError("attraction_ratio", f"must be >= 1 (R >= r), got {lam}")
            self.attraction_ratio = lam
        if self.cell is not None and (not isinstance(self.cell, Cell) or self.cell.dim != pos.shape[1]):
            raise InputError("cell", f"must be a {pos.shape[1]}D grfsim.cell.Cell, got {self.cell!r}")

    def _hertz(self, n: int) -> None:
        """A Hertz body: E > 0, -1 < nu < 0.5, 0 < e <= 1, 0 < overlap <= 0.5; no attraction
        range (R = r), no band constants; k_c its reference stiffness (grfsim.laws.hertz)."""
        from .laws.hertz import particle_stiffness

        self.youngs_modulus = _as_field("youngs_modulus", self.youngs_modulus, n, positive=True)
        nu = _as_field("poisson_ratio", self.poisson_ratio, n, positive=False)
        if np.any(np.asarray(nu) <= -1.0) or np.any(np.asarray(nu) >= 0.5):
            raise InputError("poisson_ratio", f"must be > -1 and < 0.5, got {nu}")
        self.poisson_ratio = nu
        for name, lo, hi in (("restitution", 0.0, 1.0), ("overlap", 0.0, 0.5)):
            v = float(getattr(self, name))
            if not (lo < v <= hi):
                raise InputError(name, f"must be > {lo:g} and <= {hi:g}, got {v}")
            setattr(self, name, v)
        self.attraction_ratio, self.attraction_radius = 1.0, None
        self.k_t, self.c_c, self.c_t = 0.0, 0.0, 0.0
        if self.k_c is None:
            delta = self.overlap * 2.0 * float(np.min(self.radius))
            self.k_c = particle_stiffness(self.contact_modulus(), self.radius, delta)

    def contact_modulus(self) -> Scalar:
        """E' = E / (1 - nu^2) per particle (the Hertz law's; 0 for a banded body): pairs mix
        it in series, 1/E* = 1/E'_i + 1/E'_j."""
        if self.law != "hertz":
            return 0.0
        e = np.asarray(self.youngs_modulus, np.float64) / (1.0 - np.asarray(self.poisson_ratio, np.float64) ** 2)
        return float(e) if e.ndim == 0 else e

    @property
    def n(self) -> int:
        return self.position.shape[0]

    @property
    def dim(self) -> int:
        return self.position.shape[1]

    def attraction_radii(self) -> np.ndarray:
        if self.attraction_radius is not None:
            return self.attraction_radius
        return self.attraction_ratio * self.radius

    def least_beta(self) -> float:
        """The least band sharpness beta, per D0 (its unit already): the widest band tail."""
        return float(np.min(np.asarray(self.beta, dtype=np.float64)))

    def masses(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.mass, dtype=np.float64), (self.n,))

    def material(self, name: str) -> Scalar:
        return self.contact_modulus() if name == "modulus" else getattr(self, name)

    def law_fields(self) -> dict:
        """The contact law's own fields, for copies of the body."""
        return {"law": self.law, "youngs_modulus": self.youngs_modulus, "poisson_ratio": self.poisson_ratio,
                "restitution": self.restitution, "overlap": self.overlap}

    @property
    def has_tension(self) -> bool:
        k_t_zero = np.all(np.asarray(self.k_t) == 0)
        no_range = self.attraction_radius is None and self.attraction_ratio == 1.0
        return not (k_t_zero or no_range)

    def take(self, index) -> "Body":
        """The particles ``index`` (indices or a boolean mask) as a body of their own."""
        def pick(v):
            return v if np.ndim(v) == 0 else np.asarray(v)[index]

        return Body(position=self.position[index], velocity=self.velocity[index], radius=self.radius[index],
                    mass=pick(self.mass), k_c=pick(self.k_c), k_t=pick(self.k_t), c_c=pick(self.c_c),
                    c_t=pick(self.c_t), beta=pick(self.beta), attraction_ratio=self.attraction_ratio,
                    attraction_radius=None if self.attraction_radius is None else self.attraction_radius[index],
                    meta=dict(self.meta), cell=self.cell, **self._law_picked(pick))

    def _law_picked(self, pick) -> dict:
        out = self.law_fields()
        out["youngs_modulus"], out["poisson_ratio"] = pick(self.youngs_modulus), pick(self.poisson_ratio)
        return out

    def with_state(self, position: np.ndarray, velocity: np.ndarray) -> "Body":
        return replace(self, position=np.asarray(position), velocity=np.asarray(velocity),
                       meta=dict(self.meta))


def tile_body(body, reach: float):
    """A periodic body's particles with their images within ``reach`` of the cell, as a body
    without a cell (for cutting specimens out of the bulk at any angle), the particle each
    row is an image of, and the cell's centre."""
    cell = body.cell
    x, src = tiled(body.position, cell, reach)

    def pick(v):
        return v if np.ndim(v) == 0 else np.asarray(v)[src]

    out = Body(position=x, velocity=body.velocity[src], radius=body.radius[src], mass=pick(body.mass),
               k_c=pick(body.k_c), k_t=pick(body.k_t), c_c=pick(body.c_c), c_t=pick(body.c_t), beta=pick(body.beta),
               attraction_ratio=body.attraction_ratio,
               attraction_radius=None if body.attraction_radius is None else body.attraction_radius[src],
               meta=dict(body.meta), **body._law_picked(pick))
    return out, src, 0.5 * (np.asarray(cell.lo) + np.asarray(cell.hi))
