"""One sample of a simulation's state, in the user's units."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from ..kernels.spec import N_SUMS, SUM_CONTACTS, SUM_ELASTIC_PAIRS, SUM_ELASTIC_WALLS, SUM_KINETIC


@dataclass
class Diagnostics:
    """kinetic, elastic (pairs and walls), total: energies; momentum: (dim,) list; max_speed;
    contacts: pairs in contact (``grfsim.contacts``: gap under one band width); wall_forces: the force ON each wall, averaged over
    the steps since the last sample (and over the integrator's force evaluations); rebuilds so far."""

    step: int
    time: float
    kinetic: float
    elastic: float
    momentum: list
    max_speed: float
    contacts: int
    wall_forces: list = field(default_factory=list)
    rebuilds: int = 0

    @property
    def total(self) -> float:
        return self.kinetic + self.elastic

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["total"] = self.total
        return d


def measure(state, lists, walls, t: float, step: int) -> tuple[Diagnostics, float]:
    """Diagnostics of ``state`` at non-dimensional time ``t``, and the closest pair's
    D / (r_i + r_j) (1e300 when no pair is listed)."""
    k, dev, u = state.k, state.device, state.units
    sums = wp.zeros(N_SUMS, dtype=wp.float64, device=dev)
    mom = wp.zeros(3, dtype=wp.float64, device=dev)
    vmax2 = wp.zeros(1, dtype=wp.float64, device=dev)
    min_gap = wp.full(1, 1e300, dtype=wp.float64, device=dev)
    wp.launch(k.diagnostics, state.n, inputs=[state.x, state.v, lists.struct, state.mat, walls.struct,
                                              k.scalar(t), sums, mom, vmax2, min_gap], device=dev)
    s = sums.numpy()
    d = Diagnostics(step=step, time=t / u.omega0, kinetic=float(s[SUM_KINETIC]) * u.energy,
                    elastic=float(s[SUM_ELASTIC_PAIRS] + s[SUM_ELASTIC_WALLS]) * u.energy,
                    momentum=(mom.numpy()[: state.dim] * u.m0 * u.velocity).tolist(),
                    max_speed=math.sqrt(float(vmax2.numpy()[0])) * u.velocity, contacts=int(round(s[SUM_CONTACTS])),
                    wall_forces=walls.mean_forces(), rebuilds=lists.builds)
    return d, float(min_gap.numpy()[0])


def bytes_per_particle(state, lists) -> float:
    """Device memory per particle: every per-particle array, the lists, and the hash grid
    (cell and point ids, doubled for the radix sort, and cell starts/ends)."""
    total = sum(a.capacity for a in state.arrays() + lists.arrays())
    total += state.n * 16 + 8 * int(np.prod(lists.grid_dims))
    return total / state.n
