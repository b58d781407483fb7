"""The step rule's network bounds (``timestep.network_frequency`` and
``timestep.network_damping_rate``) taken on the device from a simulation's own lists: the
same power iteration, from the same start vector, over every listed pair within the
network's reach (the attraction radii and twice the widest band tail), with no host pair
search and no positions read back.  At 100x the thesis's body the host's bound took 1.4-5.5
s of a 4-10 s FIRE cure (bench/RESULTS.md, "FIRE's list skin"); here each of the 60
iterations is one launch and one read of a norm.

The host's bound looks at the SAMPLE_LIMIT particles nearest the centre of a large body;
this one at every particle.  On the CPU the simulations keep the host's bound (their results
bit for bit as before): ``ON_DEVICES`` names the devices that take this one.
"""
from __future__ import annotations

import math

import numpy as np
import warp as wp

from .. import laws
from ..errors import InstabilityError
from ..kernels.network import DAMPING, STIFFNESS
from ..kernels.spec import BAND_TAIL
from . import timestep

ON_DEVICES = ("cuda",)  # device name prefixes whose simulations take the bounds from their lists
ITERATIONS = 60  # as the host's


def on_device(sim) -> bool:
    """Whether ``sim``'s bounds can come from its lists: the banded law (at least two
    particles) on one of ``ON_DEVICES``."""
    return str(sim.device).startswith(ON_DEVICES) and laws.of(sim.body).NETWORK_DAMPING and sim.body.n > 1


def applies(sim) -> bool:
    """Whether a simulation of one body takes its network bounds on the device (an
    ensemble's refreshes ask ``on_device`` for each body)."""
    return sim.n_bodies == 1 and on_device(sim)


def _start(sim, member) -> np.ndarray:
    """The host's start vector (seed 12345, in the body's particle order) in the device's
    order; for an ensemble's body ``member``, on its particles only (0 elsewhere: no pair
    joins two bodies, so the iteration stays on that body)."""
    ids, dim = sim.state.ids.numpy(), sim.dim
    lo, hi = (0, sim.n) if member is None else (int(sim.offsets[member]), int(sim.offsets[member + 1]))
    w = np.random.default_rng(12345).standard_normal((hi - lo) * dim).reshape(hi - lo, dim)
    out = np.zeros((sim.n, dim))
    mine = (ids >= lo) & (ids < hi)
    out[mine] = w[ids[mine] - lo]
    return out


def top_eigenvalue(sim, weight: int, iterations: int = ITERATIONS, member: int | None = None) -> float:
    """The top eigenvalue of M^-1/2 W M^-1/2 (``kernels.network``) by power iteration from
    the host's start vector (``_start``), over ``sim``'s lists as they stand (built at the
    current positions); ``member``: one body of an ensemble (its own units, as the kernels'
    material holds them)."""
    st, k, n = sim.state, sim.k, sim.n
    W = wp.array(_start(sim, member).astype(st.np_dtype), dtype=k.vec, device=sim.device)
    Y = wp.zeros_like(W)
    body = sim.body if member is None else sim.members[member]
    tail = k.scalar(2.0 * BAND_TAIL / body.least_beta())
    norm = math.sqrt(float(wp.utils.array_inner(W, W)))
    lam = 0.0
    for _ in range(iterations):
        wp.launch(k.network_apply, n, inputs=[st.x, sim.lists.struct, st.mat, W, k.scalar(1.0 / norm), tail,
                                              weight, Y], device=sim.device)
        lam = math.sqrt(max(float(wp.utils.array_inner(Y, Y)), 0.0))
        if not math.isfinite(lam):  # (a NaN would otherwise read as no network at all)
            raise InstabilityError(getattr(sim, "step_count", 0),
                                   "the pair network's step bound came out non-finite",
                                   "Check the body's positions and material for NaN or inf values.")
        if lam == 0.0:  # no pair within reach
            return 0.0
        W, Y, norm = Y, W, lam
    return lam


def network_frequency(sim) -> float:
    """``timestep.network_frequency`` of ``sim``'s body as it stands (non-dimensional)."""
    return math.sqrt(1.05 * top_eigenvalue(sim, STIFFNESS))


def network_damping_rate(sim, member: int | None = None) -> float:
    """``timestep.network_damping_rate`` of ``sim``'s body (or of an ensemble's body
    ``member``, in its units) as it stands (non-dimensional), with a wall contact's c / m
    where that body has walls."""
    if member is None:
        body, u, walls = sim.body, sim.units, sim.walls
    else:
        body, u, walls = sim.members[member], sim.member_units[member], sim.member_walls[member]
    return 1.05 * top_eigenvalue(sim, DAMPING, member=member) + timestep.wall_damping_rate(body, u, walls,
                                                                                          body.masses() / u.m0)
