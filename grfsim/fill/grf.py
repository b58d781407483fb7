"""Graduated random fill (SPEC section 4), batched and exact: the particles the one-at-a-time
loop places, for every device and batch size (kernels in ``grfsim/kernels/fill*.py``).

Each batch: every trial is tested in parallel against the particles placed before the
batch (``need``); the few candidates are laid out in order, and those with an earlier
candidate within the largest in-batch overlap distance are marked and listed with it (a
hash grid of the candidates).  A batch that cannot stop the fill accepts its unmarked need-0
candidates in parallel and leaves one thread only the rest (the "hard" ones), walked as the
one-at-a-time loop would; a batch that can stop is walked whole.  The accepted particles
enter the cell lists in parallel (a stable sort by cell).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import warp as wp

from ..device import resolve_device
from ..errors import InputError, LimitError
from ..kernels.fill import NEAR_SLOTS, fill_kernels
from ..kernels.fill_stream import N_STATE, ST_K, ST_N, ST_REJECTIONS, ST_STOPPED, ST_TRIALS
from ..regions import Region, make_region
from .stats import Fill, fill_stats
from .stream import radii_table, stream_key

# a batch that can reach the stop is walked whole by one thread; past this many expected
# candidates it costs more than another batch, so the fill's tail is cut short of the stop
TAIL_CANDIDATES = 1024
MAX_CELLS = 2**26  # cells of the fill's grid, at most (wider cells beyond)
BATCH_NAMES = ("need", "cand", "slot", "counted", "cprefix", "list")
CANDIDATE_NAMES = ("need", "pre", "near", "acc", "hard", "hslot", "hlist", "hres", "hcum", "flag", "before", "ncount")


def _check_params(region: Region, r1, alpha, o_max, max_rejections, rejection_count, sampling):
    if not (isinstance(r1, (int, float)) and math.isfinite(r1) and r1 > 0):
        raise InputError("fill.r1", f"must be a finite number > 0, got {r1!r}")
    if not (isinstance(alpha, (int, float)) and 0 < alpha <= 1):
        raise InputError("fill.alpha", f"must satisfy 0 < alpha <= 1, got {alpha!r}")
    if not (isinstance(o_max, (int, float)) and 0 <= o_max < 1):
        raise InputError("fill.o_max", f"must satisfy 0 <= o_max < 1, got {o_max!r}")
    if not (isinstance(max_rejections, (int, np.integer)) and max_rejections >= 0):
        raise InputError("fill.max_rejections", f"must be an integer >= 0, got {max_rejections!r}")
    if rejection_count not in ("total", "consecutive"):
        raise InputError("fill.rejection_count", f"must be 'total' or 'consecutive', got {rejection_count!r}")
    if sampling not in ("bbox", "region"):
        raise InputError("fill.sampling", f"must be 'bbox' or 'region', got {sampling!r}")
    if region.inradius < r1:
        raise InputError("fill.region", f"is too small for the first particle: it holds a ball of radius "
                                        f"{region.inradius:.4g} at most, and r1 = {r1:g}")
    if region.periodic:  # the overlap test's range, 2 (1 - O_max) r1, below half the cell (SPEC section 10)
        region.cell.check_range(2.0 * (1.0 - float(o_max)) * r1, "fill.region")


@dataclass
class _Grid:
    """The fill's cell grid over the region's bounding box: cells no smaller than the largest
    interaction distance (1 + 1e-9: wider by far more than rounding, so a 3^dim block of
    cells around a trial holds every particle that can conflict with it)."""

    dims: list
    inv_h: float
    head: wp.array  # each cell's newest particle (-1: none)

    @classmethod
    def over(cls, region: Region, r1: float, keep: float, device) -> "_Grid":
        h = max(2.0 * r1 * keep * (1.0 + 1e-9), 1e-300)
        ext = region.hi - region.lo
        while np.prod(np.maximum(np.ceil(ext / h), 1)) > MAX_CELLS:
            h *= 2.0
        # a periodic box: floor(L / h) cells tile each axis (the last one wider, none narrower)
        dims = [int(max(1, math.floor(e / h) if region.periodic else math.ceil(e / h))) for e in ext] + \
            [1] * (3 - region.dim)
        return cls(dims, 1.0 / h, wp.full(int(np.prod(dims)), -1, dtype=wp.int32, device=device))


@dataclass
class _Placed:
    """The particles placed so far (room for ``cap``): positions, the cell lists' links,
    the rejections before each, and the radii table (``table(count)``: the first ``count``
    radii in fill order, r1 alpha^(i-1) or a given sequence, padded past its end)."""

    pos: wp.array
    nxt: wp.array
    rej_at: wp.array
    rad_np: np.ndarray
    rad: wp.array
    cap: int
    table: object

    @classmethod
    def empty(cls, vec, table, device, cap: int = 4096) -> "_Placed":
        rad_np = table(cap)
        return cls(wp.zeros(cap, dtype=vec, device=device), wp.zeros(cap, dtype=wp.int32, device=device),
                   wp.zeros(cap, dtype=wp.int64, device=device), rad_np,
                   wp.array(rad_np, dtype=wp.float64, device=device), cap, table)

    def ensure(self, need: int, device) -> None:
        if need <= self.cap:
            return
        new = max(2 * self.cap, need)
        self.pos, self.nxt, self.rej_at = (_grow(a, new, device) for a in (self.pos, self.nxt, self.rej_at))
        self.rad_np = self.table(new)
        self.rad = wp.array(self.rad_np, dtype=wp.float64, device=device)
        self.cap = new


def sequence_table(seq):
    """table(count) of a radius sequence (``first(count)`` and ``len``, e.g. a
    ``distribution.RadiusSequence``): its first ``count`` radii, its last one repeated past
    its end (a lower bound the kernels may read; the fill never places them)."""
    def table(count: int) -> np.ndarray:
        head = seq.first(count)
        if len(head) == count:
            return head
        return np.r_[head, np.full(count - len(head), seq.last())]
    return table


class _ArraySequence:
    """A given array of radii as a sequence."""

    def __init__(self, radii: np.ndarray):
        self.radii = radii

    def __len__(self) -> int:
        return len(self.radii)

    def first(self, count: int) -> np.ndarray:
        return self.radii[:count].copy()

    def last(self) -> float:
        return float(self.radii[-1])


def _check_sequence(radii):
    if hasattr(radii, "first"):  # a distribution's sequence: non-increasing by construction
        if len(radii) < 1:
            raise InputError("fill.radii", "the radius sequence is empty")
        return radii
    seq = np.asarray(radii, dtype=np.float64)
    if seq.ndim != 1 or seq.size == 0 or not np.all(np.isfinite(seq)) or np.any(seq <= 0):
        raise InputError("fill.radii", "must be a non-empty sequence of finite radii > 0")
    if np.any(np.diff(seq) > 0):
        raise InputError("fill.radii", "must not increase: GRF places particles in decreasing size order")
    return _ArraySequence(seq)


def _grow(a: wp.array, new: int, device) -> wp.array:
    out = wp.zeros(new, dtype=a.dtype, device=device)
    wp.copy(out, a, count=a.shape[0])
    return out


class _Buffers:
    """Per-batch (sized to the trials) and per-candidate device buffers, grown on demand."""

    def __init__(self, vec, device, cell_order: bool):
        self.vec, self.device, self.cell_order = vec, device, cell_order
        self.batch, self.cand = {"n": 0}, {"n": 0}

    def for_batch(self, nb: int) -> dict:
        b, dev = self.batch, self.device
        if b["n"] < nb:
            b["n"] = nb
            for name in BATCH_NAMES:
                b[name] = wp.zeros(nb, dtype=wp.int32, device=dev)
            if self.cell_order:
                b["ckey"] = wp.zeros(2 * nb, dtype=wp.int32, device=dev)
                b["corder"] = wp.zeros(2 * nb, dtype=wp.int32, device=dev)
        return b

    def for_candidates(self, m: int) -> dict:
        c, dev = self.cand, self.device
        if c["n"] < m:
            m = max(m, 2 * c["n"], 256)
            c["n"] = m
            m += 1  # hcum holds one more
            c["x"] = wp.zeros(m, dtype=self.vec, device=dev)
            c["pt"] = wp.zeros(m, dtype=wp.vec3, device=dev)
            for name in CANDIDATE_NAMES:
                c[name] = wp.zeros(m, dtype=wp.int32, device=dev)
            c["nlist"] = wp.zeros(m * NEAR_SLOTS, dtype=wp.int32, device=dev)
            c["nd2"] = wp.zeros(m * NEAR_SLOTS, dtype=wp.float64, device=dev)
        return c


def grf(region: Region | dict, r1: float, alpha: float, o_max: float, max_rejections: int, seed: int = 0, *,
        rejection_count: str = "total", sampling: str = "bbox", device: str | None = "auto",
        batch: int | None = None, batch_accepts: int | None = None, cell_order: bool | None = None,
        progress=None, max_particles: int | None = None, radii: np.ndarray | None = None) -> Fill:
    """Graduated random fill (SPEC section 4): a ``Fill`` that is a deterministic function of
    its parameters and seed, the same on every device and for every batch size.

    ``batch`` fixes the number of trials evaluated at once (default: adapted to the
    acceptance rate); ``batch_accepts`` caps the particles accepted per batch (default 4096
    on the CPU, 16384 on a GPU); ``cell_order`` evaluates each batch's trials in the order of
    their cells (default on the CPU).  None of these changes the result.  ``progress(k, M)``
    is called after each batch; ``max_particles`` stops a fill that places more (``LimitError``).
    ``radii``: a radius sequence to place instead of r1 alpha^(i-1) (non-increasing, e.g. a
    size distribution's, ``grfsim.fill.distribution``): r1 and alpha are then unused, and the
    fill also ends when it has placed the whole sequence.
    """
    if isinstance(region, dict):
        region = make_region(region)
    seq = None
    if radii is not None:
        seq = _check_sequence(radii)
        r1, alpha = float(seq.first(1)[0]), 1.0
    _check_params(region, r1, alpha, o_max, max_rejections, rejection_count, sampling)
    run = _GRF(region, r1, alpha, o_max, max_rejections, seed, rejection_count, sampling, resolve_device(device),
               batch, batch_accepts, cell_order, seq)
    while not run.batch_step(progress, max_particles):
        pass
    return run.result()


class _GRF:
    """One fill in progress: its grid, placed particles, buffers and counters."""

    def __init__(self, region, r1, alpha, o_max, max_rejections, seed, rejection_count, sampling, device, batch,
                 batch_accepts, cell_order, sequence=None):
        self.region, self.r1, self.alpha, self.o_max, self.M, self.seed = region, r1, alpha, o_max, max_rejections, seed
        self.sequence = sequence  # a given radius sequence (None: r1 alpha^(i-1)); the fill ends at its end
        self.limit = len(sequence) if sequence is not None else None
        self.rejection_count, self.sampling, self.device, self.batch = rejection_count, sampling, device, batch
        cuda = device.startswith("cuda")
        self.k = fill_kernels(region.dim, region.kind, sampling == "region", rejection_count == "consecutive")
        self.keep = 1.0 - float(o_max)
        self.grid = _Grid.over(region, r1, self.keep, device)
        self.amax = int(batch_accepts or (16384 if cuda else 4096))
        if self.amax < 1:
            raise InputError("fill.batch_accepts", f"must be >= 1, got {batch_accepts}")
        table = sequence_table(sequence) if sequence is not None else (lambda c: radii_table(r1, alpha, c))
        self.placed = _Placed.empty(self.k.vec, table, device)
        # on the CPU a large body's lists outgrow the cache: large batches evaluated in cell
        # order keep them in it (on a GPU the trials run in parallel and the order buys nothing)
        self.in_cell_order = (not cuda) if cell_order is None else bool(cell_order)
        self.bufs = _Buffers(self.k.vec, device, self.in_cell_order)
        self.bmax, self.bsize = batch or (1 << 24 if cuda else 1 << 20), batch or 64
        self.st = wp.zeros(N_STATE, dtype=wp.int64, device=device)
        self.consumed = wp.zeros(1, dtype=wp.int32, device=device)
        self.q = wp.array(region.params, dtype=wp.float64, device=device)
        self.key = wp.uint64(int(stream_key(seed)))
        vec = self.k.vec
        self.lo, self.w, self.glo = vec(*region.lo), vec(*(region.hi - region.lo)), vec(*region.lo)
        # the candidate grid: a batch has at most a few thousand candidates (the hash wraps beyond)
        cdims = (128, 128, 1) if region.dim == 2 else (32, 32, 32)
        self.L = wp.vec3d(0.0, 0.0, 0.0)
        if region.periodic:
            # the cell mapped onto the grid's wrap (``_grid_scale``): cells no narrower than the
            # first batch's query along each axis
            first = self.keep * 2.0 * r1 * (1.0 + 1e-5) + 4e-7 * float(np.max(np.abs(np.r_[region.lo, region.hi])))
            ext = region.hi - region.lo
            cdims = tuple(max(1, min(cdims[a], int(ext[a] // first))) for a in range(region.dim)) + (1,) * (3 - region.dim)
            self.L = wp.vec3d(*region.cell.kernel_lengths())
        self.cdims = cdims
        self.cgrid = wp.HashGrid(*cdims, device=device)
        self.ends = wp.zeros(4, dtype=wp.int32, device=device)
        self.keys = wp.zeros(2 * self.amax, dtype=wp.int32, device=device)
        self.vals = wp.zeros(2 * self.amax, dtype=wp.int32, device=device)
        self.span = float(np.max(np.abs(np.r_[region.lo, region.hi])))
        self.t0 = self.n = self.total_trials = self.k_now = self.fast_batches = 0
        self.log = []  # (draws, trials, n, seconds)
        self.start = time.perf_counter()

    def launch(self, kernel, dim, inputs) -> None:
        wp.launch(kernel, dim, inputs=inputs, device=self.device)

    def batch_step(self, progress, max_particles) -> bool:
        """One batch; True once the fill has stopped."""
        self.placed.ensure(self.n + self.amax + 1, self.device)
        # the batch's accept cap: no further than the end of a given radius sequence
        self.accepts = self.amax if self.limit is None else min(self.amax, self.limit - self.n)
        nb = int(self.bsize)
        b = self.bufs.for_batch(nb)
        ncand, total_counted = self._evaluate(b, nb)
        cb = self.bufs.for_candidates(max(ncand, 1))
        # every in-batch overlap distance is below lim = (1 - O_max) 2 r_n; the float32 grid
        # query covers its own rounding
        lim = self.keep * 2.0 * float(self.placed.rad_np[self.n])
        query = lim * (1.0 + 1e-5) + 4e-7 * self.span
        self._gather(b, cb, ncand, query, lim)
        if 0 < ncand <= self.accepts and self.k_now + total_counted <= self.M:
            self._decide_in_parallel(b, cb, nb, ncand, query)  # cannot stop the fill nor outrun its radii
        else:
            self._decide_in_order(b, cb, nb, ncand, query)
        s = self.st.numpy()
        used = int(self.consumed.numpy()[0])
        accepted = int(s[ST_N]) - self.n
        self._link(accepted)
        self.n, self.total_trials, self.k_now = int(s[ST_N]), int(s[ST_TRIALS]), int(s[ST_K])
        if max_particles is not None and self.n > max_particles:
            raise LimitError("fill", f"the fill placed more than {max_particles} particles (the limit) and was "
                                     f"stopped: lower fill.max_rejections, raise fill.r1 or shrink the region",
                             self.n, max_particles)
        self.t0 += used
        self.log.append((self.t0, self.total_trials, self.n, time.perf_counter() - self.start))
        if progress:
            progress(int(s[ST_K]), int(self.M))
        if self.limit is not None and self.n == self.limit:
            self._ended_at_sequence_end()
            return True
        if s[ST_STOPPED]:
            return True
        if self.batch is None:
            self._next_size(accepted, used)
        return False

    def _evaluate(self, b: dict, nb: int) -> tuple[int, int]:
        """need / cand / counted of every trial of the batch, the candidates' list, and
        (candidates, counted trials)."""
        k, g, p = self.k, self.grid, self.placed
        order = b["need"]  # (unused unless in cell order)
        if self.in_cell_order:
            self.launch(k.trial_cells, nb, [self.key, wp.int64(self.t0), self.lo, self.w, self.glo, g.inv_h,
                                            wp.vec3i(*g.dims), b["ckey"], b["corder"]])
            wp.utils.radix_sort_pairs(b["ckey"], b["corder"], nb)
            order = b["corder"]
        self.launch(k.evaluate_trials, nb, [self.key, wp.int64(self.t0), self.lo, self.w, self.q,
                                            len(self.region.params), self.glo, g.inv_h, wp.vec3i(*g.dims), g.head,
                                            p.nxt, p.pos, p.rad, self.keep, self.n, self.accepts, b["need"], b["cand"],
                                            b["counted"], order, int(self.in_cell_order), self.L])
        wp.utils.array_scan(b["cand"][:nb], b["slot"][:nb], inclusive=False)
        wp.utils.array_scan(b["counted"][:nb], b["cprefix"][:nb], inclusive=False)
        self.launch(k.compact, nb, [b["cand"], b["slot"], b["list"]])
        # the candidate count = last slot + last flag, and the counted trials, read in one copy
        wp.copy(self.ends, b["slot"], 0, nb - 1, 1)
        wp.copy(self.ends, b["cand"], 1, nb - 1, 1)
        wp.copy(self.ends, b["cprefix"], 2, nb - 1, 1)
        wp.copy(self.ends, b["counted"], 3, nb - 1, 1)
        e = self.ends.numpy()
        return int(e[0] + e[1]), int(e[2] + e[3])

    def _grid_scale(self, query: float) -> wp.vec3d:
        """A periodic box's axes onto the candidate grid's wrap: dims * query = L * scale
        (scale <= 1: the grid's query of radius ``query`` still covers every pair within it)."""
        if not self.region.periodic:
            return wp.vec3d(1.0, 1.0, 1.0)
        ext = self.region.hi - self.region.lo
        return wp.vec3d(*[self.cdims[a] * query / ext[a] if a < self.region.dim else 1.0 for a in range(3)])

    def _gather(self, b: dict, cb: dict, ncand: int, query: float, lim: float) -> None:
        if ncand > 0:
            self.launch(self.k.gather_candidates, ncand, [self.key, wp.int64(self.t0), self.lo, self.w, b["list"],
                                                          b["need"], b["cprefix"], cb["x"], cb["pt"], cb["need"],
                                                          cb["pre"], cb["near"], self._grid_scale(query)])
        if ncand > 1:
            self.cgrid.build(cb["pt"][:ncand], query)
            self.launch(self.k.near_candidates, ncand, [self.cgrid.id, cb["x"], cb["pt"], query, lim, cb["near"],
                                                        cb["nlist"], cb["nd2"], cb["ncount"], self.L])

    def _decide_in_parallel(self, b: dict, cb: dict, nb: int, m: int, query: float) -> None:
        """Decide only the hard candidates serially, the rest in parallel."""
        k, p = self.k, self.placed
        self.launch(k.classify, m, [cb["need"], cb["near"], cb["hard"]])
        wp.utils.array_scan(cb["hard"][:m], cb["hslot"][:m], inclusive=False)
        self.launch(k.compact, m, [cb["hard"], cb["hslot"], cb["hlist"]])
        self.launch(k.scan_hard, 1, [m, cb["hard"], cb["hslot"], cb["hlist"], cb["x"], cb["pt"], cb["need"],
                                     cb["near"], self.cgrid.id, query, cb["nlist"], cb["nd2"], cb["ncount"], p.rad,
                                     self.keep, self.n, cb["hres"], cb["hcum"], self.L])
        self.launch(k.accept_flags, m, [cb["hard"], cb["hslot"], cb["hres"], cb["flag"]])
        wp.utils.array_scan(cb["flag"][:m], cb["before"][:m], inclusive=False)
        self.launch(k.commit, m, [cb["flag"], cb["before"], cb["x"], cb["pre"], self.n, self.st, p.pos, p.rej_at])
        self.launch(k.finish, 1, [m, nb, cb["flag"], cb["before"], cb["pre"], b["cprefix"], b["counted"], self.st,
                                  self.consumed])
        self.fast_batches += 1

    def _decide_in_order(self, b: dict, cb: dict, nb: int, ncand: int, query: float) -> None:
        """Walk every candidate in order (the batch may stop the fill)."""
        p = self.placed
        self.launch(self.k.scan_candidates, 1, [nb, ncand, b["list"], cb["x"], cb["pt"], cb["need"], cb["pre"],
                                                cb["near"], self.cgrid.id, query, b["cprefix"], b["counted"], p.pos,
                                                p.rad, p.rej_at, cb["acc"], self.keep, self.n, self.accepts,
                                                wp.int64(int(self.M)), self.st, self.consumed, self.L])

    def _link(self, accepted: int) -> None:
        """The batch's new particles into the cell lists."""
        if accepted <= 0:
            return
        k, g = self.k, self.grid
        self.launch(k.new_cells, accepted, [self.placed.pos, self.n, self.glo, g.inv_h, wp.vec3i(*g.dims), self.keys,
                                            self.vals])
        wp.utils.radix_sort_pairs(self.keys, self.vals, accepted)
        self.launch(k.link_next, accepted, [self.keys, self.vals, g.head, self.placed.nxt])
        self.launch(k.link_head, accepted, [self.keys, self.vals, accepted, g.head])

    def _ended_at_sequence_end(self) -> None:
        """The one-at-a-time loop stops at the sequence's last particle: the batch may have
        counted trials past it (as rejections), so the counts are those at that particle."""
        rej = int(self.placed.rej_at.numpy()[self.n - 1])
        k = rej if self.rejection_count == "total" else 0
        self.st.assign(np.array([self.n, k, rej, 1, self.n + rej], dtype=np.int64))
        self.total_trials, self.k_now = self.n + rej, k

    def _next_size(self, accepted: int, used: int) -> None:
        """Aim for about half the accept cap per batch.  A batch that can reach the stop is
        walked whole by one thread: when it would hold over TAIL_CANDIDATES candidates, end
        the fill with batches that cannot (no larger than the rejections left; they shrink by
        the acceptance rate), so that only a small last one is walked that way (total
        counting: the batch that stops needs about the rejections left, no more)."""
        rate = accepted / max(used, 1)
        target = 0.5 * self.amax / max(rate, 1.0 / self.bmax)
        self.bsize = int(min(self.bmax, max(64, min(target, 8 * self.bsize))))
        left = self.M - self.k_now
        if self.rejection_count == "total" and left < self.bsize:
            self.bsize = int(max(1, left) if rate * left > TAIL_CANDIDATES
                             else min(self.bsize, left * (1 + 2 * rate) + 64))

    def result(self) -> Fill:
        wp.synchronize_device(self.device)
        seconds = time.perf_counter() - self.start
        n, dim, p = self.n, self.region.dim, self.placed
        s = self.st.numpy()
        position = p.pos.numpy()[:n].astype(np.float64).reshape(n, dim)
        radius = p.rad_np[:n].copy()
        rejections_before = p.rej_at.numpy()[:n].copy()
        stats = replace(fill_stats(self.region, radius, rejections_before, int(s[ST_REJECTIONS]), int(s[ST_K]),
                                   self.total_trials, self.t0, seconds, self.r1),
                        seed=int(self.seed), device=self.device, rejection_count=self.rejection_count,
                        sampling=self.sampling, r1=float(self.r1),
                        alpha=float(self.alpha) if self.sequence is None else None,
                        o_max=float(self.o_max), max_rejections=int(self.M), batches=len(self.log),
                        parallel_batches=self.fast_batches, rate_log=[list(x) for x in _thin(self.log, 64)])
        return Fill(position=position, radius=radius, region=self.region, stats=stats,
                    rejections_before=rejections_before)


def _thin(rows, m):
    if len(rows) <= m:
        return rows
    idx = np.unique(np.linspace(0, len(rows) - 1, m).astype(int))
    return [rows[i] for i in idx]
