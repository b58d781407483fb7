"""The fill stage: graduated random fill (GRF) and the close-pack (CP) comparison body.

``grf(...)`` returns a ``Fill`` (positions, radii, statistics) that is a deterministic
function of its parameters and seed, the same on every device and for every batch size;
``make_body(fill, material)`` derives the per-particle properties (SPEC section 4).

Rejection counting: ``total`` (the thesis's: k never resets) or ``consecutive`` (reset at
every acceptance).  Sampling: ``bbox`` (the thesis's: trials uniform in the region's
bounding box, a centre outside the region is a rejection) or ``region`` (draws outside the
region are skipped and not counted: uniform inside the region, for thin or hollow shapes).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np
import warp as wp

from .body import Body
from .errors import InputError, LimitError
from .kernels.fill import NEAR_SLOTS, fill_kernels, stream_kernel
from .regions import Region, make_region
from .device import resolve_device

_MASK64 = (1 << 64) - 1
# a batch that can reach the stop is walked whole by one thread; past this many expected
# candidates it costs more than another batch, so the fill's tail is cut short of the stop
TAIL_CANDIDATES = 1024


def splitmix64(x):
    """numpy / int version of the stream's hash (uint64 arithmetic, wrapping)."""
    x = np.asarray(x, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = x + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def stream_key(seed: int) -> np.uint64:
    return splitmix64(np.uint64(int(seed) & _MASK64))


def trial_points(seed: int, t0: int, count: int, lo, hi) -> np.ndarray:
    """Trials t0 .. t0+count-1 of the stream (numpy): (count, dim) float64 in [lo, hi]."""
    lo = np.asarray(lo, dtype=np.float64)
    w = np.asarray(hi, dtype=np.float64) - lo
    dim = len(lo)
    t = np.arange(t0, t0 + count, dtype=np.uint64)
    key = stream_key(seed)
    out = np.empty((count, dim))
    with np.errstate(over="ignore"):
        for a in range(dim):
            h = splitmix64(key + t * np.uint64(dim) + np.uint64(a))
            u = (h >> np.uint64(11)).astype(np.float64) * 1.1102230246251565e-16
            out[:, a] = lo[a] + u * w[a]
    return out


def trial_points_device(seed: int, t0: int, count: int, lo, hi, device="cpu") -> np.ndarray:
    """The same trials from the Warp kernel (to show that the device stream is the numpy one)."""
    lo = np.asarray(lo, dtype=np.float64)
    w = np.asarray(hi, dtype=np.float64) - lo
    kern, vec = stream_kernel(len(lo))
    out = wp.zeros(count, dtype=vec, device=device)
    wp.launch(kern, count, inputs=[wp.uint64(int(stream_key(seed))), wp.int64(t0), vec(*lo), vec(*w), out],
              device=device)
    return out.numpy().astype(np.float64)


def radii_table(r1: float, alpha: float, count: int) -> np.ndarray:
    """r_1 = r1, r_i = alpha * r_{i-1} (sequential products, as the one-at-a-time loop)."""
    return np.cumprod(np.r_[float(r1), np.full(max(count - 1, 0), float(alpha))])


@dataclass
class FillStats:
    """Statistics of a fill.

    method: 'grf' | 'close_pack'; n: particles; packing_fraction: their area (volume) over the
    region's; seconds: wall time.  Close pack: radius.  GRF: rn_over_r1 (the last radius over
    the first); rejections (in all), k_final (the rejection count k when it stopped), trials
    (counted: accepted + rejected), draws (stream positions used), trials_per_s;
    acceptance_curve {rejections, accepted}: particles accepted by k rejections (thesis fig. 3);
    the parameters (seed, device, rejection_count, sampling, r1, alpha, o_max,
    max_rejections); batches, parallel_batches and rate_log [(draws, trials, n, seconds)]:
    how the batched fill ran.  Fields that do not apply are None."""

    method: str
    n: int
    packing_fraction: float
    seconds: float
    radius: float | None = None
    rn_over_r1: float | None = None
    rejections: int | None = None
    k_final: int | None = None
    trials: int | None = None
    draws: int | None = None
    trials_per_s: float | None = None
    acceptance_curve: dict | None = None
    seed: int | None = None
    device: str | None = None
    rejection_count: str | None = None
    sampling: str | None = None
    r1: float | None = None
    alpha: float | None = None
    o_max: float | None = None
    max_rejections: int | None = None
    batches: int | None = None
    parallel_batches: int | None = None
    rate_log: list | None = None

    def to_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}


@dataclass
class Fill:
    """A filled body's geometry (positions (n, dim) float64, radii (n,)), its region and
    statistics, and the total rejections before each particle was accepted (GRF, (n,))."""

    position: np.ndarray
    radius: np.ndarray
    region: Region
    stats: FillStats
    rejections_before: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.radius)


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


def grf(region: Region | dict, r1: float, alpha: float, o_max: float, max_rejections: int, seed: int = 0, *,
        rejection_count: str = "total", sampling: str = "bbox", device: str | None = "auto",
        batch: int | None = None, batch_accepts: int | None = None, cell_order: bool | None = None,
        progress=None, max_particles: int | None = None) -> Fill:
    """Graduated random fill (SPEC section 4).

    ``batch`` fixes the number of trials evaluated at once (default: adapted to the
    acceptance rate); ``batch_accepts`` caps the particles accepted per batch (default 4096
    on the CPU, 16384 on a GPU); ``cell_order`` evaluates each batch's trials in the order of
    their cells (default on the CPU).  None of these changes the result.  ``progress(k, M)``
    is called after each batch; ``max_particles`` stops a fill that places more (``LimitError``).

    Each batch: every trial is tested in parallel against the particles placed before the
    batch (``need``, see kernels/fill.py); the few candidates are laid out in order, and
    those with an earlier candidate within the largest in-batch overlap distance are marked
    and listed with it (a hash grid of the candidates).  A batch that cannot stop the fill
    accepts its unmarked need-0 candidates in parallel and leaves one thread only the rest
    (the "hard" ones), walked as the one-at-a-time loop would; a batch that can stop is
    walked whole.  The accepted particles enter the cell lists in parallel (a stable sort
    by cell).
    """
    if isinstance(region, dict):
        region = make_region(region)
    _check_params(region, r1, alpha, o_max, max_rejections, rejection_count, sampling)
    device = resolve_device(device)
    cuda = device.startswith("cuda")
    dim = region.dim
    k = fill_kernels(dim, region.kind, sampling == "region", rejection_count == "consecutive")
    vec = k.vec
    keep = 1.0 - float(o_max)
    # cell grid over the bounding box, cells no smaller than the largest interaction distance
    # (1 + 1e-9): wider than the largest interaction distance by far more than rounding, so
    # a 3^dim block of cells around a trial holds every particle that can conflict with it
    h = max(2.0 * r1 * keep * (1.0 + 1e-9), 1e-300)
    ext = region.hi - region.lo
    while np.prod(np.maximum(np.ceil(ext / h), 1)) > 2**26:
        h *= 2.0
    dims = [int(max(1, math.ceil(e / h))) for e in ext] + [1] * (3 - dim)
    h = 1.0 / h  # the kernels take the inverse cell width
    head = wp.full(int(np.prod(dims)), -1, dtype=wp.int32, device=device)
    amax = int(batch_accepts or (16384 if cuda else 4096))
    if amax < 1:
        raise InputError("fill.batch_accepts", f"must be >= 1, got {batch_accepts}")
    cap = 4096
    pos = wp.zeros(cap, dtype=vec, device=device)
    nxt = wp.zeros(cap, dtype=wp.int32, device=device)
    rej_at = wp.zeros(cap, dtype=wp.int64, device=device)
    rad_np = radii_table(r1, alpha, cap)
    rad = wp.array(rad_np, dtype=wp.float64, device=device)
    st = wp.zeros(5, dtype=wp.int64, device=device)  # n, k, total rejections, stopped, trials
    consumed = wp.zeros(1, dtype=wp.int32, device=device)
    q = wp.array(region.params, dtype=wp.float64, device=device)
    key = wp.uint64(int(stream_key(seed)))
    lo, w = vec(*region.lo), vec(*ext)
    glo = vec(*region.lo)
    # on the CPU a large body's lists outgrow the cache: large batches evaluated in cell
    # order keep them in it (on a GPU the trials run in parallel and the order buys nothing)
    in_cell_order = (not cuda) if cell_order is None else bool(cell_order)
    bmax = batch or (1 << 24 if cuda else 1 << 20)
    bsize = batch or 64
    bufs, cbufs = {}, {}
    # the candidate grid: a batch has at most a few thousand candidates (the hash wraps beyond)
    grid = wp.HashGrid(*((128, 128, 1) if dim == 2 else (32, 32, 32)), device=device)
    ends = wp.zeros(4, dtype=wp.int32, device=device)
    keys = wp.zeros(2 * amax, dtype=wp.int32, device=device)
    vals = wp.zeros(2 * amax, dtype=wp.int32, device=device)
    span = float(np.max(np.abs(np.r_[region.lo, region.hi])))

    def buffers(nb):
        if bufs.get("n", 0) < nb:
            bufs["n"] = nb
            for name in ("need", "cand", "slot", "counted", "cprefix", "list"):
                bufs[name] = wp.zeros(nb, dtype=wp.int32, device=device)
            if in_cell_order:
                bufs["ckey"] = wp.zeros(2 * nb, dtype=wp.int32, device=device)
                bufs["corder"] = wp.zeros(2 * nb, dtype=wp.int32, device=device)
        return bufs

    def cand_buffers(m):
        if cbufs.get("n", 0) < m:
            m = max(m, 2 * cbufs.get("n", 0), 256)
            cbufs["n"] = m
            m += 1  # hcum holds one more
            cbufs["x"] = wp.zeros(m, dtype=vec, device=device)
            cbufs["pt"] = wp.zeros(m, dtype=wp.vec3, device=device)
            for name in ("need", "pre", "near", "acc", "hard", "hslot", "hlist", "hres", "hcum", "flag", "before",
                         "ncount"):
                cbufs[name] = wp.zeros(m, dtype=wp.int32, device=device)
            cbufs["nlist"] = wp.zeros(m * NEAR_SLOTS, dtype=wp.int32, device=device)
            cbufs["nd2"] = wp.zeros(m * NEAR_SLOTS, dtype=wp.float64, device=device)
        return cbufs

    t0, n, total_trials, k_now, fast_batches = 0, 0, 0, 0, 0
    log = []  # (draws, trials, n, seconds)
    start = time.perf_counter()
    while True:
        if n + amax + 1 > cap:
            new = max(2 * cap, n + amax + 1)
            pos, nxt, rej_at = (_grow(a, new, device) for a in (pos, nxt, rej_at))
            rad_np = radii_table(r1, alpha, new)
            rad = wp.array(rad_np, dtype=wp.float64, device=device)
            cap = new
        nb = int(bsize)
        b = buffers(nb)
        order = b["need"]  # (unused unless in cell order)
        if in_cell_order:
            wp.launch(k.trial_cells, nb, inputs=[key, wp.int64(t0), lo, w, glo, h, wp.vec3i(*dims), b["ckey"],
                                                 b["corder"]], device=device)
            wp.utils.radix_sort_pairs(b["ckey"], b["corder"], nb)
            order = b["corder"]
        wp.launch(k.evaluate_trials, nb, inputs=[key, wp.int64(t0), lo, w, q, len(region.params), glo, h,
                                                 wp.vec3i(*dims), head, nxt, pos, rad, keep, n, amax,
                                                 b["need"], b["cand"], b["counted"], order, int(in_cell_order)],
                  device=device)
        wp.utils.array_scan(b["cand"][:nb], b["slot"][:nb], inclusive=False)
        wp.utils.array_scan(b["counted"][:nb], b["cprefix"][:nb], inclusive=False)
        wp.launch(k.compact, nb, inputs=[b["cand"], b["slot"], b["list"]], device=device)
        # the candidate count = last slot + last flag, and the counted trials, read in one copy
        wp.copy(ends, b["slot"], 0, nb - 1, 1)
        wp.copy(ends, b["cand"], 1, nb - 1, 1)
        wp.copy(ends, b["cprefix"], 2, nb - 1, 1)
        wp.copy(ends, b["counted"], 3, nb - 1, 1)
        e = ends.numpy()
        ncand = int(e[0] + e[1])
        total_counted = int(e[2] + e[3])
        cb = cand_buffers(max(ncand, 1))
        # every in-batch overlap distance is below lim = (1 - O_max) 2 r_n; the float32 grid
        # query covers its own rounding
        lim = keep * 2.0 * float(rad_np[n])
        query = lim * (1.0 + 1e-5) + 4e-7 * span
        if ncand > 0:
            wp.launch(k.gather_candidates, ncand, inputs=[key, wp.int64(t0), lo, w, b["list"], b["need"],
                                                          b["cprefix"], cb["x"], cb["pt"], cb["need"], cb["pre"],
                                                          cb["near"]], device=device)
        if ncand > 1:
            grid.build(cb["pt"][:ncand], query)
            wp.launch(k.near_candidates, ncand, inputs=[grid.id, cb["x"], cb["pt"], query, lim, cb["near"],
                                                        cb["nlist"], cb["nd2"], cb["ncount"]], device=device)
        if 0 < ncand <= amax and k_now + total_counted <= max_rejections:
            # this batch cannot stop the fill nor outrun its radii: decide only the hard candidates
            # serially, the rest in parallel
            m = ncand
            wp.launch(k.classify, m, inputs=[cb["need"], cb["near"], cb["hard"]], device=device)
            wp.utils.array_scan(cb["hard"][:m], cb["hslot"][:m], inclusive=False)
            wp.launch(k.compact, m, inputs=[cb["hard"], cb["hslot"], cb["hlist"]], device=device)
            wp.launch(k.scan_hard, 1, inputs=[m, cb["hard"], cb["hslot"], cb["hlist"], cb["x"], cb["pt"], cb["need"],
                                              cb["near"], grid.id, query, cb["nlist"], cb["nd2"], cb["ncount"], rad,
                                              keep, n, cb["hres"], cb["hcum"]],
                      device=device)
            wp.launch(k.accept_flags, m, inputs=[cb["hard"], cb["hslot"], cb["hres"], cb["flag"]], device=device)
            wp.utils.array_scan(cb["flag"][:m], cb["before"][:m], inclusive=False)
            wp.launch(k.commit, m, inputs=[cb["flag"], cb["before"], cb["x"], cb["pre"], n, st, pos, rej_at],
                      device=device)
            wp.launch(k.finish, 1, inputs=[m, nb, cb["flag"], cb["before"], cb["pre"], b["cprefix"], b["counted"],
                                           st, consumed], device=device)
            fast_batches += 1
        else:
            wp.launch(k.scan_candidates, 1, inputs=[nb, ncand, b["list"], cb["x"], cb["pt"], cb["need"], cb["pre"],
                                                    cb["near"], grid.id, query, b["cprefix"], b["counted"], pos, rad,
                                                    rej_at, cb["acc"], keep, n, amax, wp.int64(int(max_rejections)),
                                                    st, consumed], device=device)
        s = st.numpy()
        used = int(consumed.numpy()[0])
        accepted = int(s[0]) - n
        if accepted > 0:
            wp.launch(k.new_cells, accepted, inputs=[pos, n, glo, h, wp.vec3i(*dims), keys, vals], device=device)
            wp.utils.radix_sort_pairs(keys, vals, accepted)
            wp.launch(k.link_next, accepted, inputs=[keys, vals, head, nxt], device=device)
            wp.launch(k.link_head, accepted, inputs=[keys, vals, accepted, head], device=device)
        n, total_trials, k_now = int(s[0]), int(s[4]), int(s[1])
        if max_particles is not None and n > max_particles:
            raise LimitError("fill", f"the fill placed more than {max_particles} particles (the limit) and was "
                                     f"stopped: lower fill.max_rejections, raise fill.r1 or shrink the region",
                             n, max_particles)
        t0 += used
        log.append((t0, total_trials, n, time.perf_counter() - start))
        if progress:
            progress(int(s[1]), int(max_rejections))
        if s[3]:
            break
        if batch is None:
            # aim for about half the accept cap per batch
            rate = accepted / max(used, 1)
            target = 0.5 * amax / max(rate, 1.0 / bmax)
            bsize = int(min(bmax, max(64, min(target, 8 * bsize))))
            # a batch that can reach the stop is walked whole by one thread: when it would
            # hold over TAIL_CANDIDATES candidates, end the fill with batches that cannot (no
            # larger than the rejections left; they shrink by the acceptance rate), so that
            # only a small last one is walked that way (total counting: the batch that stops
            # needs about the rejections left, no more)
            left = max_rejections - k_now
            if rejection_count == "total" and left < bsize:
                bsize = int(max(1, left) if rate * left > TAIL_CANDIDATES
                            else min(bsize, left * (1 + 2 * rate) + 64))
    wp.synchronize_device(device)
    seconds = time.perf_counter() - start
    position = pos.numpy()[:n].astype(np.float64).reshape(n, dim)
    radius = rad_np[:n].copy()
    rejections_before = rej_at.numpy()[:n].copy()
    stats = replace(fill_stats(region, radius, rejections_before, int(s[2]), int(s[1]), total_trials, t0, seconds, r1),
                    seed=int(seed), device=device, rejection_count=rejection_count, sampling=sampling,
                    r1=float(r1), alpha=float(alpha), o_max=float(o_max), max_rejections=int(max_rejections),
                    batches=len(log), parallel_batches=fast_batches, rate_log=[list(x) for x in _thin(log, 64)])
    return Fill(position=position, radius=radius, region=region, stats=stats, rejections_before=rejections_before)


def _grow(a: wp.array, new: int, device) -> wp.array:
    out = wp.zeros(new, dtype=a.dtype, device=device)
    wp.copy(out, a, count=a.shape[0])
    return out


def _thin(rows, m):
    if len(rows) <= m:
        return rows
    idx = np.unique(np.linspace(0, len(rows) - 1, m).astype(int))
    return [rows[i] for i in idx]


def fill_stats(region: Region, radius, rejections_before, rejections, k_final, trials, draws, seconds,
               r1) -> FillStats:
    n = len(radius)
    vol = np.pi * radius**2 if region.dim == 2 else 4.0 / 3.0 * np.pi * radius**3
    top = max(int(rejections), 1)
    ks = np.unique(np.round(np.logspace(0, math.log10(top), 40)).astype(np.int64))
    accepted = np.searchsorted(np.asarray(rejections_before), ks, side="right")
    return FillStats(method="grf", n=n, packing_fraction=float(np.sum(vol) / region.measure),
                     rn_over_r1=float(radius[-1] / r1) if n else float("nan"), rejections=int(rejections),
                     k_final=int(k_final), trials=int(trials), draws=int(draws), seconds=float(seconds),
                     trials_per_s=float(trials / seconds) if seconds > 0 else float("nan"),
                     acceptance_curve={"rejections": ks.tolist(), "accepted": accepted.tolist()})


# ---- close pack -----------------------------------------------------------------------------------
def _hex_points(region: Region, r: float) -> np.ndarray:
    """Hexagonal rows (2D) or ABC-stacked hexagonal layers (3D) of spacing 2r, centred on the
    region's bounding-box centre, kept where the centre lies inside the region."""
    c = 0.5 * (region.lo + region.hi)
    half = 0.5 * (region.hi - region.lo)
    dy = math.sqrt(3.0) * r
    ny = int(half[1] // dy) + 1
    nx = int(half[0] // (2 * r)) + 2
    rows = []
    if region.dim == 2:
        for j in range(-ny, ny + 1):
            off = r if j % 2 else 0.0
            xs = c[0] + off + 2 * r * np.arange(-nx, nx + 1)
            rows.append(np.c_[xs, np.full_like(xs, c[1] + j * dy)])
        p = np.vstack(rows)
    else:
        dz = 2.0 * math.sqrt(2.0 / 3.0) * r
        nz = int(half[2] // dz) + 1
        for l in range(-nz, nz + 1):
            shift = [(0.0, 0.0), (r, r / math.sqrt(3.0)), (2 * r, 2 * r / math.sqrt(3.0))][l % 3]
            for j in range(-ny - 1, ny + 2):
                off = r if j % 2 else 0.0
                xs = c[0] + off + shift[0] + 2 * r * np.arange(-nx - 1, nx + 2)
                ys = np.full_like(xs, c[1] + j * dy + shift[1])
                rows.append(np.c_[xs, ys, np.full_like(xs, c[2] + l * dz)])
        p = np.vstack(rows)
    return p[region.contains(p)]


def close_pack(region: Region | dict, *, radius: float | None = None, count: int | None = None,
               max_particles: int | None = None) -> Fill:
    """The CP body: equal particles in a hexagonal packing, of the given radius or with the
    radius chosen (by bisection) to give a particle count as close as possible to ``count``.
    ``max_particles``: refuse (``LimitError``) a pack that would hold more, before it is built."""
    if isinstance(region, dict):
        region = make_region(region)
    if (radius is None) == (count is None):
        raise InputError("fill", "close_pack needs exactly one of 'radius' and 'count'")
    start = time.perf_counter()
    if radius is not None:
        if not (radius > 0) or radius > region.inradius:
            raise InputError("fill.radius", f"must be > 0 and fit the region (<= {region.inradius:.4g}), got {radius}")
        r = float(radius)
        _check_pack_size(region, r, max_particles)
    else:
        if not (isinstance(count, (int, np.integer)) and count >= 1):
            raise InputError("fill.count", f"must be an integer >= 1, got {count!r}")
        if max_particles is not None and count > max_particles:
            raise LimitError("fill.count", f"{count} particles is over the limit of {max_particles}", count,
                             max_particles)
        # bisection on r: the count falls (not strictly) as r grows
        frac = 0.9069 if region.dim == 2 else 0.7405
        unit = math.pi if region.dim == 2 else 4.0 / 3.0 * math.pi
        guess = (frac * region.measure / (count * unit)) ** (1.0 / region.dim)
        lo_r, hi_r = guess * 0.5, min(guess * 2.0, region.inradius)
        best = None
        for _ in range(60):
            mid = 0.5 * (lo_r + hi_r)
            m = len(_hex_points(region, mid))
            if best is None or abs(m - count) < abs(best[1] - count):
                best = (mid, m)
            if m > count:
                lo_r = mid
            elif m < count:
                hi_r = mid
            else:
                break
        r = best[0]
    p = _hex_points(region, r)
    radii = np.full(len(p), r)
    stats = FillStats(method="close_pack", n=len(p), radius=r, packing_fraction=float(np.sum(
        np.pi * radii**2 if region.dim == 2 else 4 / 3 * np.pi * radii**3) / region.measure),
        seconds=time.perf_counter() - start)
    return Fill(position=p, radius=radii, region=region, stats=stats)


def _check_pack_size(region: Region, r: float, max_particles: int | None) -> None:
    """A hexagonal pack of radius r holds about frac * measure / (particle measure) particles
    (the bounding box's lattice is at most 2^dim times that: the bound used)."""
    if max_particles is None:
        return
    frac = 0.9069 if region.dim == 2 else 0.7405
    unit = math.pi * r * r if region.dim == 2 else 4.0 / 3.0 * math.pi * r**3
    box = float(np.prod(region.hi - region.lo))
    expected = frac * box / unit
    if not expected <= max_particles:
        raise LimitError("fill.radius", f"a close pack of radius {r:g} in this region holds about "
                                        f"{expected:.3g} particles, over the limit of {max_particles}", expected,
                         max_particles)


# ---- derived per-particle properties ------------------------------------------------------------
def make_body(fill: Fill, *, density: float = 1.0, k_c: float = 62.83, k_t: float = 20.94,
              c_c: float | str = "critical_middle", c_t: float | str = "critical_middle", beta: float = 50.0,
              attraction_ratio: float = 1.5, stiffness_law: str = "constant", r_ref: float | None = None) -> Body:
    """Body from a fill (SPEC section 4): mass = density * volume; stiffness the same for all
    (``constant``) or ``proportional_to_mass`` (k_i = k * m_i / m_ref, m_ref the mass of a
    particle of radius ``r_ref``, default the largest); damping given or ``critical_middle``:
    c = 2 sqrt(k m) for the middle particle (index n/2 in fill order)."""
    dim = fill.position.shape[1]
    r = fill.radius
    if not (density > 0):
        raise InputError("material.density", f"must be > 0, got {density}")
    m = density * (np.pi * r**2 if dim == 2 else 4.0 / 3.0 * np.pi * r**3)
    if stiffness_law == "constant":
        kc, kt = float(k_c), float(k_t)
    elif stiffness_law == "proportional_to_mass":
        rr = float(r_ref if r_ref is not None else np.max(r))
        m_ref = density * (np.pi * rr**2 if dim == 2 else 4.0 / 3.0 * np.pi * rr**3)
        kc, kt = k_c * m / m_ref, k_t * m / m_ref
    else:
        raise InputError("material.stiffness_law", f"must be 'constant' or 'proportional_to_mass', got {stiffness_law!r}")
    mid = len(r) // 2

    def damping(name, value, k):
        if value == "critical_middle":
            km = float(np.atleast_1d(k)[mid] if np.ndim(k) else k)
            return 2.0 * math.sqrt(km * float(m[mid]))
        if isinstance(value, str) or not (value >= 0):
            raise InputError(f"material.{name}", f"must be a number >= 0 or 'critical_middle', got {value!r}")
        return float(value)

    return Body(position=fill.position, radius=r, mass=m, k_c=kc, k_t=kt, c_c=damping("c_c", c_c, kc),
                c_t=damping("c_t", c_t, kt), beta=beta, attraction_ratio=attraction_ratio,
                meta={"fill": fill.stats})
