"""Glued platens for the compression test: each specimen's platen layers (the linear
stage's) held and moving with their platen, in place of rigid walls."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..body import Body
from ..linear.response import platen_sets

HELD_MASS = 1e9  # a glued layer's particles weigh this many times their own mass: the body barely moves them


@dataclass
class GluedPlatens:
    """Glued platens: each specimen's platen layers (``grfsim.linear.response.platen_sets``,
    the linear stage's) move with their platen at the wall speed, in every direction, their
    masses HELD_MASS times their own so that the body's forces barely deflect them (the
    engine has no prescribed particles).  ``layers``: (bottom, top) global index arrays per
    specimen; ``free``: the other particles; ``mass``: every particle's own mass."""

    layers: list
    free: np.ndarray
    mass: np.ndarray

    @classmethod
    def glue(cls, body: Body, offsets: np.ndarray, walls: list) -> tuple[Body, "GluedPlatens"]:
        """The body with its specimens' layers held and moving with ``walls`` (bottom, top per
        specimen: only their speeds are used), and the platens."""
        m = np.broadcast_to(np.asarray(body.masses(), np.float64), (body.n,)).copy()
        v = np.array(body.velocity, dtype=np.float64, copy=True)
        held, layers = m.copy(), []
        for g in range(len(offsets) - 1):
            idx = np.arange(offsets[g], offsets[g + 1])
            bottom, top, _ = platen_sets(body.take(idx), "glued", None, 0.005)
            for mask, w in ((bottom, walls[2 * g]), (top, walls[2 * g + 1])):
                sel = idx[mask]
                held[sel] *= HELD_MASS
                v[sel] = w.velocity
            layers.append((idx[bottom], idx[top]))
        free = np.ones(body.n, dtype=bool)
        for b, t in layers:
            free[b] = free[t] = False
        out = replace(body, mass=held, velocity=v, meta=dict(body.meta))
        return out, cls(layers, free, m)

    def forces(self, F: np.ndarray) -> np.ndarray:
        """(2 specimens, dim): the body's force on each layer (bottom, top per specimen), the
        force a platen feels, as a wall's force is reported."""
        return np.array([F[ix].sum(axis=0) for pair in self.layers for ix in pair])

    def kinetic(self, v: np.ndarray) -> float:
        """The free particles' kinetic energy (the held layers carry HELD_MASS times theirs)."""
        return 0.5 * float(np.sum(self.mass[self.free] * np.sum(v[self.free] ** 2, axis=1)))
