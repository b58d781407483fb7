"""Rigid walls: the plane, its motion and contact law, and the force the particles put on it."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..errors import InputError
from ..kernels import EngineKernels
from ..kernels.spec import N_STAGES
from ..units import Units
from . import readback


@dataclass
class Wall:
    """A rigid plane ``(x - point(t)) . normal = 0`` moving at ``velocity``; ``normal`` points
    into the particles.  Contact is compression-only spring-dashpot with the particle's k_c
    (and c_c) in series with the wall's ``stiffness`` (None: rigid) and ``damping``."""

    point: tuple
    normal: tuple
    velocity: tuple | None = None
    stiffness: float | None = None
    damping: float = 0.0

    def __post_init__(self):
        self.point = np.asarray(self.point, dtype=np.float64)
        n = np.asarray(self.normal, dtype=np.float64)
        ln = float(np.linalg.norm(n))
        if not np.isfinite(ln) or ln == 0:
            raise InputError("wall.normal", "must be a non-zero finite vector")
        self.normal = n / ln
        self.velocity = np.zeros_like(self.point) if self.velocity is None else np.asarray(self.velocity, float)
        if self.stiffness is not None and not (self.stiffness > 0):
            raise InputError("wall.stiffness", f"must be > 0 (or None for rigid), got {self.stiffness}")
        if not (self.damping >= 0):
            raise InputError("wall.damping", f"must be >= 0, got {self.damping}")


class WallSet:
    """The walls on the device (the kernels' Walls struct; one unused entry when there are
    none) and the running average of the force on each, per step, in the user's units."""

    def __init__(self, walls: list[Wall], dim: int, units: Units | list, k: EngineKernels, device: str, np_dtype):
        """``units``: the simulation's, or one Units per wall (an ensemble's: its body's)."""
        self.walls, self.dim, self.device = list(walls), dim, device
        nw = max(len(self.walls), 1)
        self.wall_units = list(units) if isinstance(units, (list, tuple)) else [units] * len(self.walls)
        self.force_unit = np.array([u.force for u in self.wall_units] or [1.0])[:, None]

        def vecs(rows):
            return wp.array(np.array(rows or [np.zeros(dim)], np_dtype), dtype=k.vec, device=device)

        def scalars(rows):
            return wp.array(np.ascontiguousarray(rows or [0.0], dtype=np_dtype), dtype=k.scalar, device=device)

        s = k.Walls()
        pairs = list(zip(self.walls, self.wall_units))
        s.point = vecs([w.point / u.D0 for w, u in pairs])
        s.normal = vecs([w.normal for w in self.walls])
        s.vel = vecs([w.velocity / u.velocity for w, u in pairs])
        s.inv_k = scalars([0.0 if w.stiffness is None else u.stiffness / w.stiffness for w, u in pairs])
        s.c = scalars([w.damping / u.damping for w, u in pairs])
        s.force = wp.zeros(N_STAGES * nw, dtype=k.vec, device=device)
        self.struct = s
        self._sum = np.zeros((nw, dim))
        self._steps = np.zeros(nw, dtype=np.int64)  # per wall: an ensemble resets its bodies' walls apart
        self._pending = np.zeros(nw, dtype=np.int64)  # steps summed on the device, not yet read
        self.stages = N_STAGES  # force evaluations a step (the simulation sets its integrator's)
        self._views = {}  # (first, end) -> views of the device sums' rows (reset of some walls)

    def __len__(self) -> int:
        return len(self.walls)

    def accumulate(self, n_steps: int) -> None:
        """Count ``n_steps`` steps whose force the kernels have summed on the device (a step's
        force: the mean over the integrator's ``stages`` force evaluations); the sums are
        read back only when a mean is asked for (``flush``), so a run of steps is not held up
        by a read after each call."""
        if self.walls:
            self._pending += int(n_steps)

    def flush(self) -> None:
        """Add the device sums to the running sum (one read) and zero them."""
        if self.walls and self._pending.any():
            wf = readback.read(self, "_host", self.struct.force).reshape(N_STAGES, -1, self.dim)
            self._sum += (wf[0] + wf[1]) / 2 if self.stages == 2 else wf[0]
            self._steps += self._pending
            self._pending[:] = 0
            self.struct.force.zero_()

    def reset(self, which=slice(None)) -> None:
        """Forget the forces summed so far, on the device too (on the walls ``which``, a
        slice; default all): no read, so it may fall between two runs of steps."""
        if self.walls:
            if which == slice(None):
                self.struct.force.zero_()
            else:
                for rows in self._rows(which):
                    rows.zero_()
            self._sum[which] = 0
            self._steps[which] = 0
            self._pending[which] = 0

    def _rows(self, which: slice) -> list:
        """The device sums' rows of walls ``which``, one view per force evaluation of a step
        (kept: a view costs more to make than to zero)."""
        nw = len(self._steps)
        a, b, _ = which.indices(nw)
        views = self._views.get((a, b))
        if views is None:
            views = self._views[(a, b)] = [self.struct.force[s * nw + a: s * nw + b] for s in range(N_STAGES)]
        return views

    def mean_forces(self, which=slice(None)) -> list:
        """The force ON each wall (of ``which``) averaged over the steps since the last call
        (user units)."""
        if not self.walls:
            return []
        self.flush()
        out = (self._sum[which] / np.maximum(self._steps[which], 1)[:, None] * self.force_unit[which]).tolist()
        self._sum[which] = 0
        self._steps[which] = 0
        return out
