"""The particles on the device, non-dimensional (SPEC section 2), kept in grid-cell order.

Slot i of every per-particle array holds particle ``ids[i]`` of the body; ``sort(perm)``
re-orders them all (a rebuild sorts by cell, so neighbours sit close in memory) and
``unsort`` gives arrays back in the body's order, in the user's units.
"""
from __future__ import annotations

import numpy as np
import warp as wp

from ..body import MATERIAL_FIELDS, Body
from ..kernels import EngineKernels
from ..units import Units

UNIT_OF = {"mass": "m0", "k_c": "stiffness", "k_t": "stiffness", "c_c": "damping", "c_t": "damping", "beta": None,
           "modulus": "modulus"}
# the material fields the kernels' Material struct carries (modulus: E' of the Hertz law)
KERNEL_FIELDS = ("mass",) + MATERIAL_FIELDS + ("modulus",)


def column(a):
    """A per-particle unit (an ensemble's: (n,)) as a column for (n, dim) rows; a scalar as is."""
    return np.asarray(a)[:, None] if np.ndim(a) else a


def nondim(name: str, value, units: Units) -> np.ndarray:
    """A material field in the engine's units (``beta`` is per D0 already)."""
    scale = 1.0 if UNIT_OF[name] is None else getattr(units, UNIT_OF[name])
    return np.asarray(value, dtype=np.float64) / scale


class State:
    """Device arrays of one simulation.  ``units``: the simulation's, or an ensemble's
    (grfsim.engine.ensemble) with one value per particle, each its body's.

    x, v: (n,) vectors, positions in D0 and velocities in D0 omega0; x1, v1, a1: the integrator's
    buffers (RK2's stages; velocity Verlet's half-step velocity and the accelerations it
    carries; otherwise scratch for the sort and the unsort); ids: (n,) int32, the
    body's particle in each slot; mat: the kernels' Material struct (radius, attraction
    radius, mass and material, each an (n,) array or a uniform scalar), with the drag rate
    and the wall group of each particle.  In a periodic cell (``body.cell``): ``cell`` (the
    cell in D0), ``image``: (n,) int vectors, the cell images each particle has crossed into
    since the start (its unwrapped position is x + image L), and mat.cell the edge lengths."""

    def __init__(self, body: Body, units: Units, k: EngineKernels, device: str, precision: str,
                 drag: float = 0.0, wall_groups: np.ndarray | None = None):
        self.k, self.device, self.units = k, device, units
        self.n, self.dim = body.n, body.dim
        self.np_dtype = np.float64 if precision == "float64" else np.float32
        self.x = self._vec(body.position / column(units.D0))
        self.v = self._vec(body.velocity / column(units.velocity))
        self.x1 = wp.zeros_like(self.x)
        self.v1 = wp.zeros_like(self.v)
        self.a1 = wp.zeros_like(self.v)
        self.ids = wp.array(np.arange(self.n, dtype=np.int32), dtype=wp.int32, device=device)
        self.mat = self._material(body, drag, wall_groups)
        self.per_particle = [name for name in ("radius", "attraction") + KERNEL_FIELDS
                             if getattr(self.mat, name).shape[0] == self.n]
        self.scalar_scratch = wp.zeros(self.n, dtype=k.scalar, device=device)
        self.has_groups = wall_groups is not None
        self.has_bodies = False  # an ensemble's (it sets mat.body)
        self.sort_accelerations = False  # a1 carries state (velocity Verlet): it travels with the sort
        self.cell = body.cell.scaled(1.0 / units.D0) if body.cell is not None else None
        self.image = None
        if self.cell is not None:
            # start from the body's own positions: the wrap at the first build counts the images
            ivec = wp.types.vector(self.dim, wp.int32)
            self.image = wp.zeros(self.n, dtype=ivec, device=device)
            self.image_scratch = wp.zeros_like(self.image)
            self.mat.cell = wp.types.vector(3, k.scalar)(*self.cell.kernel_lengths())

    def _vec(self, a) -> wp.array:
        return wp.array(np.ascontiguousarray(a, dtype=self.np_dtype), dtype=self.k.vec, device=self.device)

    def _scalars(self, a) -> wp.array:
        return wp.array(np.ascontiguousarray(a, dtype=self.np_dtype), dtype=self.k.scalar, device=self.device)

    def _material(self, body: Body, drag: float, wall_groups):
        k, u = self.k, self.units
        m = k.Material()
        m.radius = self._scalars(body.radius / u.D0)
        if body.attraction_ratio is not None:
            m.ratio = k.scalar(body.attraction_ratio)
            m.attraction = self._scalars(np.zeros(1))
        else:
            m.ratio = k.scalar(0.0)
            m.attraction = self._scalars(body.attraction_radius / u.D0)
        for f in KERNEL_FIELDS:
            val = nondim(f, body.material(f), u)
            if val.ndim == 0:
                setattr(m, f, self._scalars(np.zeros(1)))
                setattr(m, f + "0", k.scalar(float(val)))
            else:
                setattr(m, f, self._scalars(val))
                setattr(m, f + "0", k.scalar(0.0))
        m.drag = k.scalar(drag)
        m.group = wp.array(wall_groups if wall_groups is not None else np.zeros(1, np.int32), dtype=wp.int32,
                           device=self.device)
        # an ensemble's (grfsim.engine.ensemble): set by it; one unused entry each otherwise
        m.body = wp.zeros(1, dtype=wp.int32, device=self.device)
        m.body_dt = wp.zeros(1, dtype=wp.float64, device=self.device)
        m.body_drag = self._scalars(np.zeros(1))
        return m

    # ---- order --------------------------------------------------------------------------------
    def gather(self, a: wp.array, perm: wp.array, scratch: wp.array) -> None:
        """a[i] <- a[perm[i]] in place, through ``scratch`` (same dtype and length)."""
        kern = {self.k.vec: self.k.gather_vec, self.k.scalar: self.k.gather_scalar,
                wp.int32: self.k.gather_int}[a.dtype]
        wp.launch(kern, self.n, inputs=[a, perm, scratch], device=self.device)
        wp.copy(a, scratch)

    def sort(self, perm: wp.array, int_scratch: wp.array) -> None:
        """Re-order every per-particle array by ``perm`` (slot i takes the particle in slot
        perm[i]); a1 travels too where the integrator carries accelerations, else RK2's first
        stage rewrites it before it is read."""
        for a in (self.x, self.v) + ((self.a1,) if self.sort_accelerations else ()):
            self.gather(a, perm, self.x1)
        self.gather(self.ids, perm, int_scratch)
        if self.image is not None:
            wp.launch(self.k.gather_ivec, self.n, inputs=[self.image, perm, self.image_scratch], device=self.device)
            wp.copy(self.image, self.image_scratch)
        if self.has_groups:
            self.gather(self.mat.group, perm, int_scratch)
        if self.has_bodies:
            self.gather(self.mat.body, perm, int_scratch)
        for name in self.per_particle:
            self.gather(getattr(self.mat, name), perm, self.scalar_scratch)

    def unsort(self, a: wp.array, scale: float) -> np.ndarray:
        """A per-particle vector array in the body's particle order, times ``scale`` (the
        permutation runs on the device: a host scatter of 1e8 rows took 20 s)."""
        wp.launch(self.k.scatter_vec, self.n, inputs=[a, self.ids, self.x1], device=self.device)
        return self.x1.numpy().astype(np.float64).reshape(self.n, self.dim) * column(scale)

    def positions(self) -> np.ndarray:
        """(n, dim) positions in the user's length unit, the body's order."""
        return self.unsort(self.x, self.units.D0)

    def velocities(self) -> np.ndarray:
        return self.unsort(self.v, self.units.velocity)

    def images(self) -> np.ndarray:
        """(n, dim) int64 cell images crossed since the start (periodic cell; zeros otherwise),
        the body's order."""
        out = np.zeros((self.n, self.dim), dtype=np.int64)
        if self.image is not None:
            out[self.ids.numpy()] = self.image.numpy().reshape(self.n, self.dim)
        return out

    def unwrapped_positions(self) -> np.ndarray:
        """(n, dim) positions with the cell crossings undone (user length, the body's order):
        continuous in time, for displacements."""
        x = self.positions()
        if self.cell is None:
            return x
        return x + self.images() * (self.cell.lengths * self.units.D0)

    def arrays(self) -> list:
        extra = [self.image, self.image_scratch] if self.image is not None else []
        return [self.x, self.v, self.x1, self.v1, self.a1, self.ids, self.scalar_scratch] + extra + \
            [getattr(self.mat, name) for name in self.per_particle]
