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
from ..kernels.network import DAMPING, STIFFNESS
from ..kernels.spec import BAND_TAIL

ON_DEVICES = ("cuda",)  # device name prefixes whose simulations take the bounds from their lists
ITERATIONS = 60  # as the host's


def applies(sim) -> bool:
    """Whether ``sim`` takes its network bounds on the device: a single body of the banded
    law (at least two particles) on one of ``ON_DEVICES``."""
    return (str(sim.device).startswith(ON_DEVICES) and sim.n_bodies == 1 and laws.of(sim.body).NETWORK_DAMPING
            and sim.body.n > 1)


def top_eigenvalue(sim, weight: int, iterations: int = ITERATIONS) -> float:
    """The top eigenvalue of M^-1/2 W M^-1/2 (``kernels.network``) by power iteration from
    the host's start vector (seed 12345, the body's particle order), over ``sim``'s lists
    as they stand (built at the current positions)."""
    st, k, n, dim = sim.state, sim.k, sim.n, sim.dim
    start = np.random.default_rng(12345).standard_normal(n * dim).reshape(n, dim)[st.ids.numpy()]
    W = wp.array(start.astype(st.np_dtype), dtype=k.vec, device=sim.device)
    Y = wp.zeros_like(W)
    tail = k.scalar(2.0 * BAND_TAIL / sim.body.least_beta())
    norm = math.sqrt(float(wp.utils.array_inner(W, W)))
    lam = 0.0
    for _ in range(iterations):
        wp.launch(k.network_apply, n, inputs=[st.x, sim.lists.struct, st.mat, W, k.scalar(1.0 / norm), tail,
                                              weight, Y], device=sim.device)
        lam = math.sqrt(max(float(wp.utils.array_inner(Y, Y)), 0.0))
        if not lam > 0:
            return 0.0
        W, Y, norm = Y, W, lam
    return lam


def network_frequency(sim) -> float:
    """``timestep.network_frequency`` of ``sim``'s body as it stands (non-dimensional)."""
    return math.sqrt(1.05 * top_eigenvalue(sim, STIFFNESS))


def network_damping_rate(sim) -> float:
    """``timestep.network_damping_rate`` of ``sim``'s body as it stands (non-dimensional),
    with a wall contact's c / m where the simulation has walls."""
    body, u = sim.body, sim.units
    wall = 0.0
    if sim.walls:
        c = np.asarray(body.material("c_c"), np.float64) / u.damping
        wall = float(np.max(c)) / float(np.min(body.masses() / u.m0))
    return 1.05 * top_eigenvalue(sim, DAMPING) + wall
