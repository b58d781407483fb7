"""One sample of a simulation's state, in the user's units."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from ..kernels.spec import N_SUMS, SUM_CONTACTS, SUM_ELASTIC_PAIRS, SUM_ELASTIC_WALLS, SUM_KINETIC
from . import readback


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


def measure(state, lists, walls, clock, t: float, step: int) -> tuple[Diagnostics, float]:
    """Diagnostics of ``state`` at the device ``clock`` (non-dimensional time ``t``, its host
    copy), and the closest pair's D / (r_i + r_j) (1e300 when no pair is listed)."""
    rows, gaps = measure_rows(state, lists, walls, clock, 1)
    return sample(rows[0], state.units, state.dim, t, step, walls.mean_forces(), lists.builds), gaps[0]


DIAGNOSTIC_SLOTS = 256  # columns the diagnostics' atomics spread over on a GPU (one on the CPU)


# threads a particle's pairs are split over on a GPU: their float64 energies are a long serial
# chain, so a small body's kernel is latency-bound, a large one's throughput-bound.  H100,
# 2afb525 (bench/samples.py --lanes, ms a sample): 1e4 particles 0.54 (1 lane), 0.20 (8),
# 0.19 (16); 5e4: 0.56, 0.40 (4); 2e5: 0.64, 0.81 (2); 5e5: 1.07, 1.62 (2); a second run
# (352baf9) the same order: 1e4 0.53, 0.20 (8), 0.19 (16); 5e4 0.46, 0.36 (2), 0.33 (4).  So as
# many lanes as bring the threads to about LANE_THREADS, a power of two up to MAX_LANES, and
# one lane from ONE_LANE_FROM particles (1e5 is not measured: 2 lanes cost at 2e5).
LANE_THREADS = 250_000
MAX_LANES = 16
ONE_LANE_FROM = 100_000
DIAGNOSTIC_LANES = None  # None: by the particle count, as above; an int: that many (benchmarks)


def lanes_for(device, n: int) -> int:
    """Threads a particle of the diagnostics kernel: one on the CPU (its sums in the order
    they always had); on a GPU DIAGNOSTIC_LANES, or by default the largest power of two
    within LANE_THREADS / n and MAX_LANES (1 from ONE_LANE_FROM particles)."""
    if str(device).startswith("cpu"):
        return 1
    if DIAGNOSTIC_LANES is not None:
        return int(DIAGNOSTIC_LANES)
    if n >= ONE_LANE_FROM:
        return 1
    lanes = 1
    while lanes < MAX_LANES and 2 * lanes * max(int(n), 1) <= LANE_THREADS:
        lanes *= 2
    return lanes


def slots_for(device) -> int:
    """Columns of the diagnostics buffer: on the CPU, whose launches run the particles in
    order, one (so the sums come in the same order as ever, bit for bit); on a GPU,
    DIAGNOSTIC_SLOTS (its atomics' order is not fixed either way)."""
    return 1 if str(device).startswith("cpu") else DIAGNOSTIC_SLOTS


def measure_rows(state, lists, walls, clock, n_rows: int) -> tuple[list, list]:
    """The diagnostics kernel's sums, one row per body (``n_rows``: 1, or an ensemble's
    bodies): (sums (N_SUMS,), momentum (3,), largest squared speed), non-dimensional; and
    each body's closest pair (D / (r_i + r_j); 1e300 with no pair listed).  One buffer, kept
    on ``state``, holds them all: a sample is one launch and one read (and the host's sums
    over the buffer's few columns)."""
    k, dev = state.k, state.device
    buf, start = _buffer(state, n_rows)
    slots = buf.shape[1]
    a, b, c = N_SUMS * n_rows, (N_SUMS + 3) * n_rows, (N_SUMS + 4) * n_rows
    wp.copy(buf, start)  # (one copy, not a memset and a fill of a view made each sample)
    lanes = lanes_for(dev, state.n)
    wp.launch(k.diagnostics, (state.n, lanes), inputs=[state.x, state.v, lists.struct, state.mat, walls.struct,
                                                       clock, n_rows, slots, lanes, buf], device=dev)
    cols = readback.read(state, "_diagnostics_host", buf)
    # (a copy: on the CPU numpy() is a view of the buffer the next sample refills)
    host = np.concatenate([cols[:b].sum(axis=1), cols[b:c].max(axis=1), cols[c:].min(axis=1)]) if slots > 1 \
        else cols[:, 0].copy()
    s, p, v = host[:a].reshape(n_rows, N_SUMS), host[a:b].reshape(n_rows, 3), host[b:c]
    return [(s[r], p[r], float(v[r])) for r in range(n_rows)], [float(g) for g in host[c:]]


def _buffer(state, n_rows: int):
    """The diagnostics buffer of ``state``, ((N_SUMS + 5) n_rows, slots) float64, and its
    starting values (0, and 1e300 in the closest pairs' rows) on the device."""
    cached = getattr(state, "_diagnostics_buffer", None)
    if cached is None or cached[0] != n_rows or cached[1].shape[1] != slots_for(state.device):
        start = np.zeros(((N_SUMS + 5) * n_rows, slots_for(state.device)))
        start[(N_SUMS + 4) * n_rows:] = 1e300
        cached = (n_rows, wp.zeros(start.shape, dtype=wp.float64, device=state.device),
                  wp.array(start, dtype=wp.float64, device=state.device))
        state._diagnostics_buffer = cached
    return cached[1], cached[2]


def sample(row, u, dim: int, t: float, step: int, wall_forces: list, rebuilds: int) -> Diagnostics:
    """One row of ``measure_rows`` as a Diagnostics in the user's units ``u``."""
    s, mom, v2 = row
    return Diagnostics(step=step, time=t / u.omega0, kinetic=float(s[SUM_KINETIC]) * u.energy,
                       elastic=float(s[SUM_ELASTIC_PAIRS] + s[SUM_ELASTIC_WALLS]) * u.energy,
                       momentum=(mom[:dim] * u.m0 * u.velocity).tolist(),
                       max_speed=math.sqrt(v2) * u.velocity, contacts=int(round(s[SUM_CONTACTS])),
                       wall_forces=wall_forces, rebuilds=rebuilds)


def bytes_per_particle(state, lists) -> float:
    """Device memory per particle: every per-particle array, the lists, and the hash grid
    (cell and point ids, doubled for the radix sort, and cell starts/ends)."""
    total = sum(a.capacity for a in state.arrays() + lists.arrays())
    total += state.n * 16 + 8 * int(np.prod(lists.grid_dims))
    return total / state.n
