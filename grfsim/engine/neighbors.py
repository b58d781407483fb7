"""Neighbour lists with a buffer (skin), rebuilt when needed (SPEC section 3).

A ``NeighborList`` holds full lists (each pair stored from both sides) in CSR form, built
from a ``wp.HashGrid`` whose cells are the largest pair reach plus the skin:
    start (n + 1,) int32   particle i's room in ``nbr`` is start[i] .. start[i + 1]
    nbr   (>= pairs,) int32 the neighbours, in grid-query order
    count (n,) int32       how many of the room are neighbours (the kernels read that many)
A build sorts the state by grid cell first (neighbours then sit close in memory).  After the
first, a build queries the grid once, into room sized from the last counts; a particle that
outgrows its room still has its full count taken, so an overflow costs one more fill into
exactly that room.  ``due`` / ``schedule`` implement the skin rule: rebuild once any particle
has moved half the skin since the last build, looking only as often as the fastest particle
could need.
"""
from __future__ import annotations

import math

import numpy as np
import warp as wp

from .. import laws
from ..body import Body
from ..cell import FREE_LENGTH
from ..errors import InstabilityError
from ..kernels.spec import MAX_ACCELERATION, MAX_DISPLACEMENT, MAX_SLOTS, MAX_SPEED, MAX_STEP, N_MAXIMA
from ..units import Units
from . import readback
from .state import State, column

MAX_CHECK_GAP = 1000  # steps between two looks at the motion, at most

# threads a particle's pairs are spread over in each pair once's pair pass on a GPU: a small
# body's kernel is a chain of band chains a thread (latency-bound), a large one's throughput-
# bound.  A power of two up to MAX_PAIR_LANES bringing the threads to about PAIR_LANE_THREADS;
# one on the CPU (its pairs in the order they always had).
PAIR_LANE_THREADS = 250_000
MAX_PAIR_LANES = 8
PAIR_LANES = None  # None: by the particle count, as above; an int: that many (benchmarks)


def pair_lanes_for(device, n: int) -> int:
    """Threads a particle of the pair pass (each entry's value is the same whatever the count)."""
    if PAIR_LANES is not None:
        return int(PAIR_LANES)
    if str(device).startswith("cpu"):
        return 1
    lanes = 1
    while lanes < MAX_PAIR_LANES and 2 * lanes * max(int(n), 1) <= PAIR_LANE_THREADS:
        lanes *= 2
    return lanes


def reach_cutoff(body: Body, force, units: Units, skin: float) -> float:
    """The largest pair reach (last band edge + the band's tail) plus the skin, in D0."""
    u = units
    top = force.edges[-1]
    rmax, Rmax = float(np.max(body.radius / u.D0)), float(np.max(body.attraction_radii() / u.D0))
    reach = top.scale * (2 * rmax if top.base == "contact" else 2 * Rmax if top.base == "attraction" else 0.0)
    return reach + laws.of(body).reach_tail(body) + skin


def grid_dims(body: Body, units: Units, cell: float) -> tuple:
    """Hash grid cells of the largest reach; as many as the body's extent needs, at most
    ~2 per particle (beyond that the hash wraps: still correct, a little slower).  On a
    periodic axis of edge L, the whole number of cells nearest L / cell (``grid_scale`` maps
    the axis onto them; a cell then within 1 / (2 floor(L / cell)) of ``cell`` wide, where
    floor's cells were up to 1 / floor(L / cell) wider and looked at more candidates)."""
    n, dim = body.n, body.dim
    extent = np.ptp(body.position / column(units.D0), axis=0) if n > 1 else np.zeros(dim)
    dims = [max(1, int(math.ceil(e / cell)) + 1) for e in extent]
    if body.cell is not None:
        L = body.cell.lengths / units.D0
        for a in body.cell.axes:
            dims[a] = max(1, int(round(L[a] / cell)))
    while np.prod(dims) > max(2 * n, 8):
        dims = [max(1, (d + 1) // 2) for d in dims]
    return tuple(dims + [1] * (3 - dim))


def grid_scale(cell, dims: tuple, width: float) -> tuple:
    """(3,) factors mapping a periodic axis of the cell (D0 units) onto the hash grid's wrap:
    dims[a] * width / L[a]; 1 on the other axes.  A factor above 1 stretches the axis, so the
    query's radius is the reach times the largest factor (``NeighborList.query_radius``);
    Warp's query visits each cell of an axis at most once however wide it is."""
    out = [1.0, 1.0, 1.0]
    for a in cell.axes:
        out[a] = dims[a] * width / float(cell.lengths[a])
    return tuple(out)


def set_seam_bands(state: State, cell, band: float) -> None:
    """mat.seam_lo / seam_hi: a particle's pairs can cross a seam only within ``band`` of a
    periodic face (a listed pair is within the reach when the lists are built, with positions
    wrapped into the cell, and each particle moves less than half the skin before the next
    build), so the kernels take the minimum image only there (``PairLaw.seam``)."""
    lo, L = np.zeros(3), np.zeros(3)
    lo[:state.dim], L[:state.dim] = cell.lo, cell.lengths
    seam_lo, seam_hi = np.full(3, -FREE_LENGTH), np.full(3, FREE_LENGTH)
    for a in cell.axes:
        seam_lo[a], seam_hi[a] = lo[a] + band, lo[a] + L[a] - band
    v3 = wp.types.vector(3, state.k.scalar)
    state.mat.seam_lo, state.mat.seam_hi = v3(*seam_lo), v3(*seam_hi)


def steps_within(T: float, dt: float, growth: float, cap: float) -> float:
    """How many steps, from ``dt`` growing by ``growth`` a step up to ``cap``, fit in time
    ``T`` (fractional): the geometric steps dt g^k up to the cap, then the cap a step."""
    k_cap = math.log(cap / dt) / math.log(growth)  # steps until the step reaches the cap
    t_cap = dt * (growth ** k_cap - 1.0) / (growth - 1.0)
    if T <= t_cap:
        return math.log(1.0 + T * (growth - 1.0) / dt) / math.log(growth)
    return k_cap + (T - t_cap) / cap


class NeighborList:
    """``struct``: the kernels' Lists (start, nbr, count, as above); ``builds``,
    ``one_pass_builds``, ``overflows``: counts of builds; ``steps_to_check``: steps until the
    skin rule's next look (a benchmark that times steps alone sets it high)."""

    def __init__(self, state: State, body: Body, force, units: Units, skin: float, one_pass: bool = True):
        k, dev, n = state.k, state.device, state.n
        self.k, self.device, self.n, self.dim = k, dev, n, state.dim
        self.skin = float(skin)
        self.one_pass = bool(one_pass)
        self.max_reach = reach_cutoff(body, force, units, self.skin)
        self.cell = state.cell
        if self.cell is not None:
            self.cell.check_range(self.max_reach, "cell")
            set_seam_bands(state, self.cell, self.max_reach + 0.5 * self.skin)
        # grid cells the reach wide (a periodic cell's nearest whole number a side):
        # cells half the reach wide looked at 0.55x the candidates but visited 4-5 cells a side
        # instead of 3, and a 3D build took as long (bench/RESULTS.md, the periodic seam)
        self.grid_dims = grid_dims(body, units, self.max_reach)
        # the query's radius in the grid's coordinates: a periodic axis is scaled onto the grid
        self.query_radius = self.max_reach
        if self.cell is not None:
            self.query_radius *= max(grid_scale(self.cell, self.grid_dims, self.max_reach)[a] for a in range(self.dim))
        self.grid = wp.HashGrid(*self.grid_dims, device=dev)
        self.grid_points = wp.zeros(n, dtype=wp.vec3, device=dev)
        # room to fill (scratch between builds); each count array has one more entry, kept 0,
        # so its exclusive scan ends in the total: one read a scan, not two
        self._room = wp.zeros(n + 1, dtype=wp.int32, device=dev)
        self.counts = self._room[:n]
        lists = k.Lists()
        lists.start = wp.zeros(n + 1, dtype=wp.int32, device=dev)
        lists.nbr = wp.zeros(1, dtype=wp.int32, device=dev)  # sized at the first build
        lists.count = wp.zeros(n, dtype=wp.int32, device=dev)
        self.struct = lists
        self.x_build = wp.zeros_like(state.x)
        self.perm = wp.zeros(n, dtype=wp.int32, device=dev)
        self._extra = wp.zeros(n + 1, dtype=wp.int32, device=dev)  # an overflowed particle's new room
        self.extra = self._extra[:n]
        self.offset = wp.zeros(n + 1, dtype=wp.int32, device=dev)
        self._fill_flags = wp.zeros(2, dtype=wp.int32, device=dev)  # overflow, coincident: one read
        self.overflow, self.coincident = self._fill_flags[0:1], self._fill_flags[1:2]
        self.maxima = wp.zeros((N_MAXIMA, MAX_SLOTS), dtype=k.scalar, device=dev)
        self._counts_known = False
        self.pair_once = k.half_counts is not None
        if self.pair_once:  # the half list (j > i), each full entry's pair slot, the pair buffer
            half = k.Lists()
            half.start = wp.zeros(n + 1, dtype=wp.int32, device=dev)
            half.nbr = wp.zeros(1, dtype=wp.int32, device=dev)
            self._half_count = wp.zeros(n + 1, dtype=wp.int32, device=dev)
            half.count = self._half_count[:n]
            self.half = half
            self.slots = wp.zeros(1, dtype=wp.int32, device=dev)
            self.pair_buffer = wp.zeros(1, dtype=k.vec, device=dev)
            self.pair_lanes = pair_lanes_for(dev, n)
        self.builds = self.one_pass_builds = self.overflows = 0
        self.reallocated = False  # the last build moved ``nbr``: captured steps must go
        self.steps_to_check = 0

    # ---- build --------------------------------------------------------------------------------
    def _grid(self, state: State) -> None:
        if self.cell is None:
            wp.launch(self.k.to_grid_points, self.n, inputs=[state.x, self.grid_points], device=self.device)
        else:  # positions into the cell first (a build is where they wrap: the skin rule's x_build follows)
            c, vec = self.cell, self.k.vec
            wp.launch(self.k.wrap_to_grid, self.n, inputs=[state.x, state.image, vec(*c.lo), vec(*c.lengths),
                                                           wp.vec3(*grid_scale(c, self.grid_dims, self.max_reach)),
                                                           self.grid_points], device=self.device)
        self.grid.build(self.grid_points, float(self.max_reach))

    def build(self, state: State, step: int = 0) -> None:
        """Sort the state by grid cell, then list every particle's neighbours (``step``: the
        simulation's, for the error a coincident pair raises)."""
        k, dev, n = self.k, self.device, self.n
        self._grid(state)
        wp.launch(k.cell_order, n, inputs=[self.grid.id, self.perm], device=dev)
        state.sort(self.perm, self.counts)
        if self._counts_known:
            state.gather(self.struct.count, self.perm, self.counts)
        self._grid(state)
        self.reallocated = False
        if self._counts_known:
            # one pass: room from the last build's counts (carried through the sort above)
            wp.launch(k.room_from_counts, n, inputs=[self.struct.count, self.counts], device=dev)
            overflow = self._fill(state, step)
            self.one_pass_builds += int(not overflow)
            self.overflows += int(overflow)
            if overflow:
                self._refill_overflowed(state, step)
        else:
            wp.launch(k.count_neighbours, n, inputs=[self.grid.id, self.grid_points, state.x, state.mat,
                                                     float(self.query_radius), k.scalar(self.skin), self.counts],
                      device=dev)
            self._fill(state, step)
        self._counts_known = self.one_pass
        if self.pair_once:
            self._half_lists()
        wp.copy(self.x_build, state.x)
        self.builds += 1
        self.steps_to_check = 0

    def _fill(self, state: State, step: int) -> bool:
        """List every particle's neighbours into room ``counts`` (CSR starts from its prefix
        sum); stops on coincident centres.  True if some particle had too little room (its
        list is then incomplete, its count full)."""
        dev, n, lists = self.device, self.n, self.struct
        wp.utils.array_scan(self._room, lists.start, inclusive=False)  # start[n]: the total
        last = int(readback.read(self, "_host_total", lists.start[n: n + 1])[0])
        if last > lists.nbr.shape[0]:
            lists.nbr = wp.zeros(int(last * 1.2) + 16, dtype=wp.int32, device=dev)
            self.reallocated = True
        return self._launch_fill(state, step, use_only=0)

    def _refill_overflowed(self, state: State, step: int) -> None:
        """Give each particle that outgrew its room new room of its full count (taken by the
        overflowed fill) past the lists' end, and list only those again: one grid query of
        the few, not of all."""
        k, dev, n, lists = self.k, self.device, self.n, self.struct
        flags = self.perm  # free once the state is sorted
        wp.launch(k.overflowed, n, inputs=[lists.count, self.counts, flags, self.extra], device=dev)
        wp.utils.array_scan(self._extra, self.offset, inclusive=False)  # offset[n]: the extra room in all
        base = int(lists.start[n: n + 1].numpy()[0])
        need = base + int(self.offset[n: n + 1].numpy()[0])
        if need > lists.nbr.shape[0]:
            grown = wp.zeros(int(need * 1.2) + 16, dtype=wp.int32, device=dev)
            wp.copy(grown, lists.nbr, count=base)
            lists.nbr = grown
            self.reallocated = True
        wp.launch(k.relocate, n, inputs=[flags, self.extra, self.offset, base, lists.start, self.counts], device=dev)
        lists.start[n: n + 1].fill_(need)
        if self._launch_fill(state, step, use_only=1, only=flags):
            raise RuntimeError("a particle outgrew the room of its own full count")  # cannot happen

    def _launch_fill(self, state: State, step: int, use_only: int, only=None) -> bool:
        k, dev, n, lists = self.k, self.device, self.n, self.struct
        self._fill_flags.zero_()
        wp.launch(k.fill_neighbours, n, inputs=[self.grid.id, self.grid_points, state.x, state.mat,
                                                float(self.query_radius), k.scalar(self.skin), lists, self.counts,
                                                self.perm if only is None else only, use_only, self.overflow,
                                                self.coincident], device=dev)
        overflow, coincident = (int(f) for f in readback.read(self, "_host_flags", self._fill_flags))
        if coincident:
            pid = int(state.ids.numpy()[coincident - 1])
            raise InstabilityError(step, f"particle {pid} sits on top of another particle (same centre)",
                                   "Move one of them: the direction between coincident centres is undefined.")
        return bool(overflow)

    def _half_lists(self) -> None:
        """Each particle's neighbours above it, every full entry's pair slot, room for the pairs."""
        k, dev, n, half = self.k, self.device, self.n, self.half
        wp.launch(k.half_counts, n, inputs=[self.struct, half.count], device=dev)
        wp.utils.array_scan(self._half_count, half.start, inclusive=False)  # start[n]: the total
        total = int(readback.read(self, "_host_total", half.start[n: n + 1])[0])
        if total > half.nbr.shape[0]:
            half.nbr = wp.zeros(int(total * 1.2) + 16, dtype=wp.int32, device=dev)
            self.pair_buffer = wp.zeros(half.nbr.shape[0], dtype=k.vec, device=dev)
            self.reallocated = True
        if self.struct.nbr.shape[0] > self.slots.shape[0]:
            self.slots = wp.zeros(self.struct.nbr.shape[0], dtype=wp.int32, device=dev)
            self.reallocated = True
        wp.launch(k.half_fill, n, inputs=[self.struct, half, self.slots], device=dev)

    def pairs_listed(self) -> int:
        """Pairs in the lists (each counted from both sides), summed on the device (``counts``
        is free once the lists are built: the next build recomputes it; the lists' own int32
        offsets bound the total)."""
        wp.utils.array_scan(self.struct.count, self.counts, inclusive=True)
        return int(self.counts[self.n - 1: self.n].numpy()[0])

    # ---- the skin rule ------------------------------------------------------------------------
    def due(self) -> bool:
        """Whether this step's look at the motion is due (counts down between looks)."""
        if self.steps_to_check > 0:
            self.steps_to_check -= 1
            return False
        return True

    def motion(self, state: State) -> tuple[float, float, float, float]:
        """(largest displacement since the last build, speed, acceleration, the step on the
        device: FIRE's, else 0), non-dimensional; ``state.a1`` holds the last step's
        accelerations.  One launch and one read."""
        self.maxima.zero_()
        wp.launch(self.k.motion_maxima, self.n, inputs=[state.x, self.x_build, state.v, state.a1, state.mat.body_dt,
                                                        self.maxima], device=self.device)
        mx = readback.read(self, "_host_maxima", self.maxima).max(axis=1)
        return (math.sqrt(mx[MAX_DISPLACEMENT]), math.sqrt(mx[MAX_SPEED]), math.sqrt(mx[MAX_ACCELERATION]),
                float(mx[MAX_STEP]))

    def schedule(self, disp: float, vmax: float, amax: float, dt: float, growth: float = 1.0,
                 cap: float | None = None) -> None:
        """Steps until the next look: the largest K with vmax T + amax T^2 / 2 within half the
        margin left, T the time K steps can cover, so a particle at the largest speed and
        acceleration seen cannot cover half the skin before it.  T = K dt; a step that may
        grow (FIRE's: by ``growth`` a step, up to ``cap``) covers at most dt (g^K - 1) / (g - 1)
        until it reaches the cap, then the cap a step."""
        margin = 0.5 * (0.5 * self.skin - disp)
        growing = growth > 1.0 and cap is not None
        if not growing or not 0.0 < dt < cap:
            if growing:
                dt = max(dt, cap)  # (at the cap, or no step known yet: the cap, as a fixed step)
            if amax > 0:
                K = (-vmax + math.sqrt(vmax * vmax + 2 * amax * margin)) / (amax * dt)
            else:
                K = margin / (vmax * dt) if vmax > 0 else 1e9
        else:
            if amax > 0:
                T = (-vmax + math.sqrt(vmax * vmax + 2 * amax * margin)) / amax
            else:
                T = margin / vmax if vmax > 0 else 1e9 * cap
            K = steps_within(T, dt, growth, cap) - 1  # (one step spare: FIRE 2.0's half step back)
        self.steps_to_check = int(max(0, min(K - 1, MAX_CHECK_GAP)))

    def arrays(self) -> list:
        out = [self.x_build, self.grid_points, self.counts, self.struct.start, self.struct.nbr, self.perm,
               self.struct.count, self.extra, self.offset]
        if self.pair_once:
            out += [self.half.start, self.half.nbr, self.half.count, self.slots, self.pair_buffer]
        return out
