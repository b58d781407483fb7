"""A simulation holds a device, a state, the banded force, walls and a neighbour list, and
advances them with RK2 (Heun, SPEC section 3).

The host side is plain: it converts a ``Body`` (user units) to non-dimensional device
arrays, launches the two fused RK2 stages per step, rebuilds the neighbour list on the skin
rule (re-sorting the state by grid cell), samples diagnostics and watches for instability.
Results come back in the user's units and in the body's original particle order.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .bands import BandedForce
from .body import MATERIAL_FIELDS, Body
from .errors import CollapseError, InputError, InstabilityError
from .kernels import BAND_TAIL, MAX_SLOTS, KernelSpec, engine_kernels
from .units import Units, _largest_pair, units_for

_warp_ready = False
# the guard calls a body collapsing when particles overlap by more than COLLAPSE_OVERLAP of
# r_i + r_j (a cured thesis body: 0.38; k_t = 0.45 k_c: 0.52) and it has shrunk to
# COLLAPSE_RG of its radius of gyration (thesis body: 0.965; k_t = 0.45 k_c: 0.89; a
# compression test to a few % strain changes it by well under 1%); see _collapse
COLLAPSE_OVERLAP = 0.6
COLLAPSE_RG = 0.75
DAMPING_REFRESH_GROWTH = 1.1  # listed pairs grown by this factor since the last bound: bound it again


def _gyration_radius(x) -> float:
    x = np.asarray(x, np.float64)
    return float(np.sqrt(np.mean(np.sum((x - x.mean(axis=0)) ** 2, axis=1))))


def init_warp():
    global _warp_ready
    if not _warp_ready:
        wp.config.log_level = 30
        wp.init()
        _warp_ready = True


def resolve_device(device: str | None = "auto") -> str:
    """``auto`` picks ``cuda:0`` when Warp sees a GPU, else ``cpu``."""
    init_warp()
    if device in (None, "auto"):
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if device == "cuda":
        device = "cuda:0"
    if device != "cpu" and not device.startswith("cuda:"):
        raise InputError("device", f"must be 'auto', 'cpu' or 'cuda:N', got {device!r}")
    if device.startswith("cuda") and not wp.is_cuda_available():
        raise InputError("device", f"{device} requested but Warp sees no CUDA device")
    return device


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


@dataclass
class Diagnostics:
    """One sample, in the user's units."""

    step: int
    time: float
    kinetic: float
    elastic: float
    momentum: list
    max_speed: float
    contacts: int
    wall_forces: list = field(default_factory=list)  # force ON each wall, averaged over the two RK2 stages
    rebuilds: int = 0

    @property
    def total(self) -> float:
        return self.kinetic + self.elastic

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["total"] = self.total
        return d


class Simulation:
    """Advance a body under the banded force with RK2.

    Parameters: ``force`` (default: banded bilinear, with the tensile band when the body has
    one, damping when any damping constant is non-zero); ``walls``; ``device`` ('auto',
    'cpu', 'cuda:N'); ``precision`` ('float32' | 'float64'); ``steps_per_period`` (dt_bar =
    2 pi / steps_per_period); ``skin`` (neighbour buffer, in D0); ``graphs`` (replay steps
    from captured graphs; default on for CUDA); ``one_pass`` (rebuild lists in one grid query
    where the last counts allow; default on); ``erf_tails`` (which band edges skip
    erf where it rounds to +-1: 'all', 'zero' (the edge at D = 0) or 'none'; default 'all' on the
    CPU, 'none' on CUDA, where a branch per edge diverges between threads; 'zero', a branch
    all threads take alike, is not yet timed on a GPU); ``kernel_options``
    (Warp module options for the engine's kernels, e.g. ``{"fast_math": True}``: tuning).
    """

    def __init__(self, body: Body, *, force: BandedForce | None = None, walls: list[Wall] = (),
                 device: str | None = "auto", precision: str = "float32", steps_per_period: float = 50,
                 skin: float = 0.3, energy_growth_tolerance: float = 0.5, wall_groups: np.ndarray | None = None,
                 drag: float | None = None, graphs: bool | None = None, one_pass: bool | None = None,
                 erf_tails: str | None = None, kernel_options: dict | None = None):
        if precision not in ("float32", "float64"):
            raise InputError("precision", f"must be 'float32' or 'float64', got {precision!r}")
        if not (isinstance(steps_per_period, (int, float)) and math.isfinite(steps_per_period)
                and steps_per_period > 0):
            raise InputError("integrator.steps_per_period", f"must be > 0 (dt > 0), got {steps_per_period}")
        if not (skin > 0):
            raise InputError("skin", f"must be > 0, got {skin}")
        if erf_tails not in (None, "all", "zero", "none"):
            raise InputError("erf_tails", f"must be 'all', 'zero' or 'none', got {erf_tails!r}")
        self.erf_tails = erf_tails
        self.kernel_options = tuple(sorted((kernel_options or {}).items()))
        self.device = resolve_device(device)
        # on a GPU, runs of steps between neighbour checks replay captured CUDA graphs (a
        # launch costs more host time than a small body's kernel takes); ``graphs`` True / False
        # forces it on or off (Warp also records CPU graphs: the tests use that)
        self.graphs = self.device.startswith("cuda") if graphs is None else bool(graphs)
        self._graphs = {}
        # one_pass: rebuilds after the first query the grid once, into room sized from the last
        # count; a particle that outgrows it still has its full count taken, so an overflow
        # costs one more fill into exactly that room (two queries, as count + fill does).
        # False: count, then fill, every time.  On the CPU one pass cut a 1e5 rebuild from 89
        # to 58 ms.  (Until session 5 an overflow recounted, three queries: on the GPU
        # benchmark bodies, expanding from their fills, every build overflowed, and CUDA
        # defaulted to count + fill; bench/RESULTS.md)
        self.one_pass = True if one_pass is None else bool(one_pass)
        self.body = body
        self.dim = body.dim
        self.precision = precision
        self.steps_per_period = float(steps_per_period)
        self.walls = list(walls)
        self.wall_groups = None
        if wall_groups is not None:
            g = np.asarray(wall_groups, dtype=np.int32)
            if g.shape != (body.n,) or g.min() < 0 or 2 * (int(g.max()) + 1) > len(self.walls):
                raise InputError("wall_groups", "need one group per particle, and walls 2g and 2g+1 for each group g")
            self.wall_groups = g
        for w in self.walls:
            if w.point.shape != (self.dim,) or w.normal.shape != (self.dim,) or w.velocity.shape != (self.dim,):
                raise InputError("wall", f"point, normal and velocity must have {self.dim} components")
        damped = any(np.any(np.asarray(body.material(c)) > 0) for c in ("c_c", "c_t"))
        if force is None:
            force = BandedForce.bilinear(tension=body.has_tension)
            if not damped:
                force = force.without_damping()
        self.force = force
        self.units = units_for(body, [w.stiffness for w in self.walls], uses_tension="k_t" in force.fields)
        self.dt = 2.0 * math.pi / self.steps_per_period  # non-dimensional
        # RK2 is stable for overdamped decay only while rate * dt <= 2: keep rate * dt <= 1.
        # Heavy damping (the thesis code's damping ratio of hundreds) needs a smaller step
        # than the stiffness rule gives.
        self.drag = 0.0 if drag is None else float(drag) / self.units.omega0
        self.dt_limited_by = "stiffness"
        # Band edges make the pair force stiffer than its k's where the force steps up across
        # an edge away from contact (a slope ~ beta), or where a band's k is a constant above
        # the material's: shorten the step by the square root of the slope bound over the
        # bound the thesis's omega0 rule already covers (1 for the bilinear model)
        self.band_slope_ratio = band_slope_ratio(body, self.force, self.units)
        if self.band_slope_ratio > 1.0 + 1e-9:  # (not for a rounding of the two bounds' common part)
            self.dt /= math.sqrt(self.band_slope_ratio)
            self.dt_limited_by = "band slope"
        rate = self._largest_damping_rate()
        if rate * self.dt > 1.0:
            self.dt = 1.0 / rate
            self.dt_limited_by = "damping"
        self.skin = float(skin)
        self.energy_growth_tolerance = energy_growth_tolerance
        # a network of dashpots decays its fastest mode faster than one pair does (a particle
        # with z neighbours feels z dashpots): bound that mode's rate by power iteration and
        # keep rate * dt <= 1.5 (RK2's limit on the real axis is 2; contacts grow under load)
        self.network_damping_rate = None
        self.damping_refreshes = 0
        if rate > 0 and rate * self.dt > 0.05:
            self.network_damping_rate = network_damping_rate(body, self.units, self.force, self.walls) + self.drag
            if self.network_damping_rate * self.dt > 1.5:
                self.dt = 1.5 / self.network_damping_rate
                self.dt_limited_by = "damping"
        # the damping bound holds for the pairs of the body as built; a body that densifies
        # (one shrinking under its attraction) gains dashpots: rebuilds bound it again once
        # the listed pairs have grown by DAMPING_REFRESH_GROWTH
        self._refresh_pairs = None
        self._build(body)

    @property
    def n_pairs_listed(self) -> int:
        """Pairs in the neighbour list (each counted from both sides), summed on the device
        (``counts`` is free once the lists are built: the next rebuild recomputes it; the
        list's own int32 offsets bound the total)."""
        wp.utils.array_scan(self.nbr_count, self.counts, inclusive=True)
        return int(self.counts[self.n - 1: self.n].numpy()[0])

    @property
    def effective_steps_per_period(self) -> float:
        return 2.0 * math.pi / self.dt

    def _largest_damping_rate(self) -> float:
        """Largest velocity-decay rate (non-dimensional).  A pair dashpot decays the relative
        velocity at c_ij (1/m_i + 1/m_j) <= (c_max / 2)(2 / m0) = c_max / m0 (series values are
        at most half the larger constant); a wall contact at c_iw / m_i <= c_max / m0."""
        rate = self.drag
        for name in ("c_c", "c_t"):
            if name in self.force.fields or (name == "c_c" and self.walls):
                rate = max(rate, float(np.max(self._nondim(name, self.body.material(name)))))  # masses in m0 >= 1
        return rate

    # ---- set-up -------------------------------------------------------------------------
    def _nondim(self, name, value):
        u = self.units
        scale = {"mass": u.m0, "k_c": u.stiffness, "k_t": u.stiffness, "c_c": u.damping,
                 "c_t": u.damping, "beta": 1.0}[name]
        return np.asarray(value, dtype=np.float64) / scale

    def _build(self, body: Body):
        u, dev = self.units, self.device
        uniform = frozenset(f for f in ("mass",) + MATERIAL_FIELDS if np.ndim(body.material(f)) == 0)
        laws = []
        for b in self.force.bands:
            def ref(x, kind):
                if x is None:
                    return None
                if isinstance(x, str):
                    return ("f", x)
                return ("v", float(x) / (u.stiffness if kind == "k" else u.damping))
            laws.append((ref(b.k, "k"), ref(b.c, "c")))
        wall_damped = any(w.damping > 0 for w in self.walls) and np.any(np.asarray(body.c_c) > 0)
        drag_on = self.drag > 0
        self.spec = KernelSpec(dim=self.dim, dtype=self.precision,
                               edges=tuple((e.base, e.scale) for e in self.force.edges), laws=tuple(laws),
                               uniform=uniform, attraction="ratio" if body.attraction_ratio is not None else "array",
                               n_walls=len(self.walls), wall_damping=bool(wall_damped),
                               wall_groups=self.wall_groups is not None, drag=drag_on,
                               erf_tails=self.erf_tails or ("none" if str(dev).startswith("cuda") else "all"),
                               module_options=self.kernel_options)
        self.k = engine_kernels(self.spec)
        k = self.k
        np_dtype = np.float64 if self.precision == "float64" else np.float32
        n = body.n
        self.n = n
        self._np_dtype = np_dtype

        def arr(a, dtype=None):
            return wp.array(np.ascontiguousarray(a, dtype=np_dtype), dtype=dtype or k.scalar, device=dev)

        self.x = wp.array(np.ascontiguousarray(body.position / u.D0, dtype=np_dtype), dtype=k.vec, device=dev)
        self.v = wp.array(np.ascontiguousarray(body.velocity / u.velocity, dtype=np_dtype), dtype=k.vec, device=dev)
        self.x1 = wp.zeros_like(self.x)
        self.v1 = wp.zeros_like(self.v)
        self.a1 = wp.zeros_like(self.v)
        self.x_build = wp.zeros_like(self.x)
        self.ids = wp.array(np.arange(n, dtype=np.int32), dtype=wp.int32, device=dev)  # sorted slot -> particle
        m = k.Material()
        m.radius = arr(body.radius / u.D0)
        if body.attraction_ratio is not None:
            m.ratio = k.scalar(body.attraction_ratio)
            m.attraction = arr(np.zeros(1))
        else:
            m.ratio = k.scalar(0.0)
            m.attraction = arr(body.attraction_radius / u.D0)
        for f in ("mass",) + MATERIAL_FIELDS:
            val = self._nondim(f, body.material(f))
            if val.ndim == 0:
                setattr(m, f, arr(np.zeros(1)))
                setattr(m, f + "0", k.scalar(float(val)))
            else:
                setattr(m, f, arr(val))
                setattr(m, f + "0", k.scalar(0.0))
        m.drag = k.scalar(self.drag)
        m.group = wp.array(self.wall_groups if self.wall_groups is not None else np.zeros(1, np.int32),
                           dtype=wp.int32, device=dev)
        self.mat = m
        self._per_particle = [name for name in ("radius", "attraction") + ("mass",) + MATERIAL_FIELDS
                              if getattr(m, name).shape[0] == n]
        # walls (non-dimensional)
        nw = max(len(self.walls), 1)
        self.wall_point = wp.array(np.array([w.point / u.D0 for w in self.walls] or [np.zeros(self.dim)], np_dtype),
                                   dtype=k.vec, device=dev)
        self.wall_normal = wp.array(np.array([w.normal for w in self.walls] or [np.zeros(self.dim)], np_dtype),
                                    dtype=k.vec, device=dev)
        self.wall_vel = wp.array(np.array([w.velocity / u.velocity for w in self.walls] or [np.zeros(self.dim)],
                                          np_dtype), dtype=k.vec, device=dev)
        self.wall_inv_k = arr([0.0 if w.stiffness is None else u.stiffness / w.stiffness for w in self.walls] or [0.0])
        self.wall_c = arr([w.damping / u.damping for w in self.walls] or [0.0])
        self.wall_force = wp.zeros(2 * nw, dtype=k.vec, device=dev)
        self._wall_force_sum = np.zeros((nw, self.dim))
        self._wall_force_steps = 0
        # neighbour list: hash grid of cell size = the largest reach of any pair
        R = body.attraction_radii()
        top = self.force.edges[-1]
        rmax, Rmax = float(np.max(body.radius)) / u.D0, float(np.max(R)) / u.D0
        reach = top.scale * (2 * rmax if top.base == "contact" else 2 * Rmax if top.base == "attraction" else 0.0)
        beta_min = float(np.min(self._nondim("beta", body.beta)))
        # pair beta is a series value, >= beta_min / 2: the widest tail is 6 / (beta_min / 2)
        self.max_reach = reach + BAND_TAIL / (beta_min / 2.0) + self.skin
        self.grid_points = wp.zeros(n, dtype=wp.vec3, device=dev)
        # Hash grid cells of the largest reach; as many as the body's extent needs, at most
        # ~2 per particle (beyond that the hash wraps: still correct, a little slower).
        extent = np.ptp(body.position, axis=0) / u.D0 if n > 1 else np.zeros(self.dim)
        dims = [max(1, int(math.ceil(e / self.max_reach)) + 1) for e in extent]
        while np.prod(dims) > max(2 * n, 8):
            dims = [max(1, (d + 1) // 2) for d in dims]
        dims += [1] * (3 - self.dim)
        self.grid_dims = tuple(dims)
        self.grid = wp.HashGrid(*dims, device=dev)
        self.counts = wp.zeros(n, dtype=wp.int32, device=dev)
        self.nbr_start = wp.zeros(n + 1, dtype=wp.int32, device=dev)
        self.nbr = wp.zeros(1, dtype=wp.int32, device=dev)  # sized at the first build
        self.coincident = wp.zeros(1, dtype=wp.int32, device=dev)
        self.overflow = wp.zeros(1, dtype=wp.int32, device=dev)
        self.nbr_count = wp.zeros(n, dtype=wp.int32, device=dev)  # pairs listed per particle
        self._counts_known = False
        self.one_pass_builds = 0
        self.list_overflows = 0
        self.maxima = wp.zeros((3, MAX_SLOTS), dtype=k.scalar, device=dev)
        self.perm = wp.zeros(n, dtype=wp.int32, device=dev)
        self._scratch_s = wp.zeros(n, dtype=k.scalar, device=dev)
        self.step_count = 0
        self.t = 0.0  # non-dimensional time (host copy of the device clock)
        self.clock = wp.zeros(1, dtype=wp.float64, device=dev)
        self.rebuilds = 0
        self._steps_to_check = 0
        self._last_E = None
        self._E_ref = None
        self._wall_work = 0.0
        self.rebuild()
        self._check_start()

    # ---- neighbours -----------------------------------------------------------------------
    def _gather(self, a, kind):
        """Permute a per-particle array into cell order (in place, via a scratch buffer)."""
        k, dev = self.k, self.device
        # x1 and counts are free during a rebuild: they serve as scratch for vectors and ints
        scratch = {"vec": self.x1, "s": self._scratch_s, "i": self.counts}[kind]
        kern = {"vec": k.gather_vec, "s": k.gather_scalar, "i": k.gather_int}[kind]
        wp.launch(kern, self.n, inputs=[a, self.perm, scratch], device=dev)
        wp.copy(a, scratch)

    def rebuild(self):
        """Sort the state by grid cell, then build the full neighbour list (CSR: particle i's
        nbr_count[i] neighbours from nbr_start[i]; after the first build in room sized from the
        last count, so one grid query does, with a recount only when a particle outgrows it)."""
        k, dev, n = self.k, self.device, self.n
        wp.launch(k.to_grid_points, n, inputs=[self.x, self.grid_points], device=dev)
        self.grid.build(self.grid_points, float(self.max_reach))
        wp.launch(k.cell_order, n, inputs=[self.grid.id, self.perm], device=dev)
        for a in (self.x, self.v):  # a1 is rewritten by stage 1 before it is read
            self._gather(a, "vec")
        self._gather(self.ids, "i")
        if self._counts_known:
            self._gather(self.nbr_count, "i")
        if self.wall_groups is not None:
            self._gather(self.mat.group, "i")
        for name in self._per_particle:
            self._gather(getattr(self.mat, name), "s")
        wp.launch(k.to_grid_points, n, inputs=[self.x, self.grid_points], device=dev)
        self.grid.build(self.grid_points, float(self.max_reach))
        overflow = True
        if self._counts_known:
            # one pass: room from the last build's counts (carried through the sort above)
            wp.launch(k.room_from_counts, n, inputs=[self.nbr_count, self.counts], device=dev)
            overflow = self._fill_lists()
            self.one_pass_builds += int(not overflow)
            self.list_overflows += int(overflow)
        if overflow:
            if self._counts_known:
                # the overflowed fill still counted every particle's neighbours in full
                # (nbr_count): that is the exact room, no recount needed
                wp.copy(self.counts, self.nbr_count)
            else:
                # count, then fill into exactly that room (cannot overflow)
                wp.launch(k.count_neighbours, n, inputs=[self.grid.id, self.grid_points, self.x, self.mat,
                                                         float(self.max_reach), k.scalar(self.skin), self.counts],
                          device=dev)
            self._fill_lists()
        self._counts_known = self.one_pass
        wp.copy(self.x_build, self.x)
        self.rebuilds += 1
        self._steps_to_check = 0
        if self.network_damping_rate is not None:
            pairs = self.n_pairs_listed
            if self.rebuilds == 1:
                self._refresh_pairs = DAMPING_REFRESH_GROWTH * pairs
            elif pairs > self._refresh_pairs:
                self._refresh_damping_step(pairs)

    def _refresh_damping_step(self, pairs: int):
        """Bound the dashpot network's decay rate again on the body as it stands, and
        shorten the step if the rule (rate * dt <= 1.5) now asks for it."""
        net = network_damping_rate(self.to_body(), self.units, self.force, self.walls) + self.drag
        self.network_damping_rate = max(self.network_damping_rate, net)
        self.damping_refreshes += 1
        self._refresh_pairs = DAMPING_REFRESH_GROWTH * pairs
        if net * self.dt > 1.5:
            self.dt = 1.5 / net
            self.dt_limited_by = "damping"
            self._graphs = {}  # captured steps hold the old dt

    def _fill_lists(self) -> bool:
        """List every particle's neighbours into room ``self.counts`` (CSR starts from its
        prefix sum); stops on coincident centres.  Returns True if some particle had too
        little room (its list is then incomplete)."""
        k, dev, n = self.k, self.device, self.n
        wp.utils.array_scan(self.counts, self.nbr_start[:n], inclusive=False)
        last = int(self.nbr_start[n - 1: n].numpy()[0] + self.counts[n - 1: n].numpy()[0])
        self.nbr_start[n: n + 1].fill_(last)
        if last > self.nbr.shape[0]:
            self.nbr = wp.zeros(int(last * 1.2) + 16, dtype=wp.int32, device=dev)
            self._graphs = {}  # captured steps point at the old list
        self.overflow.zero_()
        self.coincident.zero_()
        wp.launch(k.fill_neighbours, n, inputs=[self.grid.id, self.grid_points, self.x, self.mat,
                                                float(self.max_reach), k.scalar(self.skin), self.nbr_start,
                                                self.nbr, self.nbr_count, self.overflow, self.coincident],
                  device=dev)
        overflow, coincident = int(self.overflow.numpy()[0]), int(self.coincident.numpy()[0])
        if coincident:
            pid = int(self.ids.numpy()[coincident - 1])
            raise InstabilityError(self.step_count, f"particle {pid} sits on top of another particle (same centre)",
                                   "Move one of them: the direction between coincident centres is undefined.")
        return bool(overflow)

    def _maybe_rebuild(self):
        """Skin rule: rebuild once any particle has moved half the skin since the last build.

        The maxima are read every few steps; the gap is chosen so that a particle moving at
        the largest speed and acceleration seen could cover at most half the remaining
        margin before the next look."""
        if self._steps_to_check > 0:
            self._steps_to_check -= 1
            return
        self.maxima.zero_()
        wp.launch(self.k.motion_maxima, self.n, inputs=[self.x, self.x_build, self.v, self.a1, self.maxima],
                  device=self.device)
        mx = self.maxima.numpy().max(axis=1)
        disp, vmax, amax = math.sqrt(mx[0]), math.sqrt(mx[1]), math.sqrt(mx[2])
        if not all(map(math.isfinite, (disp, vmax, amax))):
            self._raise_unstable("positions or velocities became non-finite")
        if disp > 0.5 * self.skin:
            self.rebuild()
            disp = 0.0
        margin = 0.5 * (0.5 * self.skin - disp)
        dt = self.dt
        # largest K with vmax K dt + amax (K dt)^2 / 2 <= margin
        if amax > 0:
            K = (-vmax + math.sqrt(vmax * vmax + 2 * amax * margin)) / (amax * dt)
        else:
            K = margin / (vmax * dt) if vmax > 0 else 1e9
        self._steps_to_check = int(max(0, min(K - 1, 1000)))

    # ---- stepping ---------------------------------------------------------------------------
    def _stage_inputs(self):
        return [self.x, self.v, self.nbr_start, self.nbr, self.nbr_count, self.mat, self.wall_point, self.wall_normal,
                self.wall_vel, self.wall_inv_k, self.wall_c, self.wall_force]

    def _launch_steps(self, m: int):
        """Launch m RK2 steps (no checks in between): plain launches, or on a GPU the
        captured graphs of 64, 32, ..., 1 steps that add up to m."""
        k, dev = self.k, self.device
        ins = self._stage_inputs()
        tail = [self.clock, k.scalar(self.dt), self.x1, self.v1, self.a1]

        def launch_one():
            wp.launch(k.rk2_stage1, self.n, inputs=ins + tail, device=dev)
            wp.launch(k.rk2_stage2, self.n, inputs=ins + tail, device=dev)
            wp.launch(k.advance_clock, 1, inputs=[self.clock, wp.float64(self.dt)], device=dev)

        if not self.graphs:
            for _ in range(m):
                launch_one()
            return
        while m > 0:
            c = 1 << min(6, m.bit_length() - 1)
            g = self._graphs.get(c)
            if g is None:
                wp.capture_begin(device=dev, force_module_load=False)
                try:
                    for _ in range(c):
                        launch_one()
                finally:
                    g = wp.capture_end(device=dev)
                self._graphs[c] = g
            wp.capture_launch(g)
            m -= c

    def step(self, n_steps: int = 1):
        """Advance ``n_steps`` RK2 steps."""
        remaining = int(n_steps)
        while remaining > 0:
            # steps up to and including the next neighbour check run back to back
            m = min(remaining, self._steps_to_check + 1)
            self._launch_steps(m)
            for _ in range(m):
                self.t += self.dt  # the device clock's additions, on the host
            self.step_count += m
            remaining -= m
            self._steps_to_check -= m - 1
            self._maybe_rebuild()  # after the step: a1 then holds this step's accelerations
        if self.walls:
            # the force arrays accumulate over all steps since the last read: average per step
            wf = self.wall_force.numpy().reshape(2, -1, self.dim)
            self._wall_force_sum += 0.5 * (wf[0] + wf[1])
            self._wall_force_steps += int(n_steps)
            self.wall_force.zero_()

    def reset_wall_forces(self):
        """Forget the wall forces accumulated so far: the next diagnostics() averages only the
        steps taken after this call."""
        if self.walls:
            self.wall_force.zero_()
            self._wall_force_sum[:] = 0
            self._wall_force_steps = 0

    # ---- diagnostics and the stability guard -----------------------------------------------------
    def diagnostics(self) -> Diagnostics:
        k, dev, u = self.k, self.device, self.units
        sums = wp.zeros(4, dtype=wp.float64, device=dev)
        mom = wp.zeros(3, dtype=wp.float64, device=dev)
        vmax2 = wp.zeros(1, dtype=wp.float64, device=dev)
        min_gap = wp.full(1, 1e300, dtype=wp.float64, device=dev)
        wp.launch(k.diagnostics, self.n, inputs=[self.x, self.v, self.nbr_start, self.nbr, self.nbr_count, self.mat,
                                                 self.wall_point, self.wall_normal, self.wall_vel, self.wall_inv_k,
                                                 k.scalar(self.t), sums, mom, vmax2, min_gap], device=dev)
        s = sums.numpy()
        self._min_gap = float(min_gap.numpy()[0])
        wall_forces = []
        if self.walls:
            steps = max(self._wall_force_steps, 1)
            wall_forces = (self._wall_force_sum / steps * u.force).tolist()
            self._wall_force_sum[:] = 0
            self._wall_force_steps = 0
        return Diagnostics(step=self.step_count, time=self.t / u.omega0, kinetic=float(s[0]) * u.energy,
                           elastic=float(s[1] + s[2]) * u.energy,
                           momentum=(mom.numpy()[: self.dim] * u.m0 * u.velocity).tolist(),
                           max_speed=math.sqrt(float(vmax2.numpy()[0])) * u.velocity, contacts=int(round(s[3])),
                           wall_forces=wall_forces, rebuilds=self.rebuilds)

    def _check_start(self):
        d = self.diagnostics()
        self._start_overlap = 1.0 - self._min_gap if self._min_gap < 1e299 else 0.0
        self._start_rg = _gyration_radius(self.body.position)
        self._E_ref = d.total / self.units.energy
        self._E_scale = (abs(d.kinetic) + abs(d.elastic)) / self.units.energy
        self._last_d = d

    def _likely_causes(self) -> tuple[str, str]:
        causes, advice = [], []
        if self.steps_per_period < 20:
            causes.append(f"steps per period ({self.steps_per_period:g}) too low for the stiffest pair")
            advice.append("raise integrator.steps_per_period (50 is the default)")
        if "k_t" in self.force.fields and self.body.has_tension:
            # The band edge at R_i + R_j turns k_t (R - r) into 0 over ~1/beta: an extra
            # (negative) stiffness of about k_t (lam - 1)(r_i + r_j) beta / sqrt(pi).  Name it when
            # the step resolves that edge's time scale with fewer than ~12 steps.
            beta = float(np.max(self._nondim("beta", self.body.beta))) / 2.0
            lam = float(np.max(self.body.attraction_radii() / self.body.radius))
            rs = 2 * float(np.max(self.body.radius)) / self.units.D0
            k_t = float(np.max(self._nondim("k_t", self.body.k_t))) / 2.0
            k_edge = k_t * (lam - 1.0) * rs * beta / math.sqrt(math.pi)
            steps_edge = 2 * math.pi / (math.sqrt(2 * k_edge) * self.dt) if k_edge > 0 else math.inf
            if steps_edge < 12:
                causes.append(f"the band is too sharp for the step (beta*D0 = {2 * beta:g}: the tensile band's "
                              f"edge is resolved by only {steps_edge:.1f} steps per period)")
                advice.append("lower material.beta or raise integrator.steps_per_period")
        if self._start_overlap > 0.5:
            causes.append(f"overlapping particles at start (largest overlap {self._start_overlap:.0%} of r_i + r_j)")
            advice.append("start from a body with smaller overlaps (lower fill.o_max) or add damping")
        if not causes:
            causes.append("steps per period too low for the stiffest pair, or a band too sharp for the step")
            advice.append("raise integrator.steps_per_period or lower material.beta")
        return "; ".join(causes), "Change: " + "; ".join(advice) + "."

    def _collapse(self, d: Diagnostics, blew_up: bool) -> CollapseError | None:
        """A body whose attraction outweighs its repulsion shrinks, pairs overlapping ever
        deeper: to a dense state no DEM material has, or until particles pass through each
        other and the step fails at any size.  Call it a collapse when particles overlap by
        more than COLLAPSE_OVERLAP of r_i + r_j (beyond the start's) and the body's radius of
        gyration has shrunk to COLLAPSE_RG of the start's, or to 0.9 with particles passing
        through each other (overlap > 0.9), or when the step already failed (``blew_up``)
        with the energy fallen since the start (a step too large makes energy; a collapse
        releases it)."""
        if self._min_gap >= 1e299:
            return None
        overlap = 1.0 - self._min_gap
        if overlap <= max(COLLAPSE_OVERLAP, self._start_overlap + 0.1):
            return None
        rg = _gyration_radius(self.positions()) / self._start_rg  # host copy: rare, only this deep
        fell = math.isfinite(d.total) and d.total / self.units.energy < self._E_ref + self._wall_work
        if not (rg < COLLAPSE_RG or (rg < 0.9 and overlap > 0.9) or (blew_up and fell)):
            return None
        what = (f"the body is collapsing: it shrank to {rg:.0%} of its radius of gyration, particles overlapping "
                f"by up to {overlap:.0%} of r_i + r_j ({self._start_overlap:.0%} at the start), so the model holds "
                f"no sound equilibrium here and a smaller step does not help")
        causes, advice = [], []
        tension = "k_t" in self.force.fields and self.body.has_tension
        q = float(np.max(np.asarray(self.body.k_t) / np.asarray(self.body.k_c))) if tension else 0.0
        if q > 0.34:  # above the thesis's k_c / 3
            causes.append(f"the tensile band (k_t / k_c up to {q:.3g}) outweighs the repulsion")
            advice.append("lower material.k_t (the thesis's k_c / 3 holds; k_c / 2 collapses a GRF body, see "
                          "docs/accuracy.md) or material.attraction_ratio")
        k = np.asarray(self.body.k_c, np.float64)
        if k.size > 1 and float(k.max()) > 1e3 * float(k.min()):
            causes.append(f"a stiffness ratio of {float(k.max() / k.min()):.3g} between particles (pairs take the "
                          f"series stiffness, so stiff particles attract strongly but soft ones barely resist)")
            advice.append("narrow the stiffness range between particles")
        beta_d0 = float(np.min(self.body.beta))  # beta is per D0 already
        if beta_d0 < 20:
            causes.append(f"smooth band edges (beta D0 = {beta_d0:.3g}: the bands' tails attract well beyond contact)")
            advice.append("raise material.beta (50 / D0 is the default)")
        if causes:
            what += " (likely cause: " + "; ".join(causes) + ")"
        return CollapseError(self.step_count, what, "Change: " + ("; ".join(advice) or "lower the load") + ".")

    def _raise_unstable(self, what: str, d: Diagnostics | None = None):
        collapse = self._collapse(d, blew_up=True) if d is not None else None
        if collapse is not None:
            raise collapse
        cause, advice = self._likely_causes()
        raise InstabilityError(self.step_count, f"{what} (likely cause: {cause})", advice)

    def check(self, d: Diagnostics):
        """The stability guard: a collapsing body, non-finite values, a particle jumping
        more than half a diameter in a step, or energy grown without external work."""
        u = self.units
        collapse = self._collapse(d, blew_up=False)
        if collapse is not None:
            raise collapse
        if not all(math.isfinite(v) for v in (d.kinetic, d.elastic, d.max_speed)):
            self._raise_unstable("energy or speed became non-finite", d)
        if d.max_speed / u.velocity * self.dt > 0.5:
            self._raise_unstable(f"a particle moved {d.max_speed / u.velocity * self.dt:.2f} D0 in one step", d)
        E = d.total / u.energy
        if self.walls:
            # work done by the walls on the particles since the last sample: -F_on_wall . v_wall dt
            dt_s = (self.step_count - self._last_d.step) * self.dt
            for w, f in zip(self.walls, d.wall_forces):
                self._wall_work += -float(np.dot(np.asarray(f) / u.force, w.velocity / u.velocity)) * dt_s
        # energy may only fall (damping) or grow by the walls' work; allow a fraction of its scale
        expected = self._E_ref + self._wall_work
        scale = max(abs(expected), self._E_scale, self.n * 1e-6)
        if E > expected + self.energy_growth_tolerance * scale:
            self._raise_unstable(f"energy grew from {self._E_ref * u.energy:.4g} to {d.total:.4g} "
                                 f"with no external work to explain it")
        self._last_d = d

    def run(self, steps: int, sample_every: int | None = None, progress=None, callback=None) -> list[Diagnostics]:
        """Run ``steps`` steps, sampling diagnostics every ``sample_every`` steps (checked by
        the stability guard). ``progress(done, total)`` and ``callback(diag)`` are optional."""
        if steps < 0:
            raise InputError("steps", f"must be >= 0, got {steps}")
        sample_every = int(sample_every or max(1, steps // 20))
        out = []
        done = 0
        while done < steps:
            n = min(sample_every, steps - done)
            self.step(n)
            done += n
            d = self.diagnostics()
            self.check(d)
            out.append(d)
            if callback:
                callback(d)
            if progress:
                progress(done, steps)
        return out

    # ---- results, in user units and original order ------------------------------------------------
    def _unsort(self, a: wp.array, scale: float) -> np.ndarray:
        """A per-particle vector array in the original particle order (the permutation runs on
        the device: a host scatter of 1e8 rows took 20 s)."""
        # x1 is free outside a step (stage 1 rewrites it before it is read)
        wp.launch(self.k.scatter_vec, self.n, inputs=[a, self.ids, self.x1], device=self.device)
        return self.x1.numpy().astype(np.float64).reshape(self.n, self.dim) * scale

    def positions(self) -> np.ndarray:
        """(n, dim) positions in the user's length unit, original particle order."""
        return self._unsort(self.x, self.units.D0)

    def velocities(self) -> np.ndarray:
        return self._unsort(self.v, self.units.velocity)

    @property
    def time(self) -> float:
        return self.t / self.units.omega0

    def to_body(self) -> Body:
        return self.body.with_state(self.positions(), self.velocities())

    def forces(self) -> np.ndarray:
        """(n, dim) total force on each particle at the current state (pairs, walls and the
        drag), in the user's force unit and the original particle order."""
        k, dev = self.k, self.device
        saved = wp.clone(self.wall_force)  # stage 1 adds to the walls' force sums: keep them
        ins = self._stage_inputs() + [self.clock, k.scalar(0.0), self.x1, self.v1, self.a1]
        wp.launch(k.rk2_stage1, self.n, inputs=ins, device=dev)
        wp.copy(self.wall_force, saved)
        a = self._unsort(self.a1, self.units.D0 * self.units.omega0**2)
        return a * self.body.masses()[:, None]

    def bytes_per_particle(self) -> float:
        arrays = [self.x, self.v, self.x1, self.v1, self.a1, self.x_build, self.ids, self.grid_points, self.counts,
                  self.nbr_start, self.nbr, self.perm, self._scratch_s, self.nbr_count]
        arrays += [getattr(self.mat, nm) for nm in self._per_particle]
        total = sum(a.capacity for a in arrays)
        # hash grid: cell and point ids, doubled for the radix sort, and cell starts/ends
        total += self.n * 16 + 8 * int(np.prod(self.grid_dims))
        return total / self.n


SAMPLE_LIMIT = 200_000  # particles the network damping estimate looks at


def _pair_value(body: Body, value, scale: float) -> float:
    """Largest pair value of a band law's k (a material field in series, or a constant)."""
    if isinstance(value, str):
        return _largest_pair(body.material(value)) / scale
    return float(value) / scale


def band_slope_ratio(body: Body, force: BandedForce, units) -> float:
    """How much stiffer the banded force can be than the thesis's step rule assumes:
    band_slope_bound(sharp=True) over the same bound with the beta-growing terms left out and
    the largest k taken as the material's (what omega0 is built on: 1/2, non-dimensional).
    1 for the bilinear model at any beta; above 1 for a stiffening edge away from contact or
    a band constant stiffer than the material."""
    return max(1.0, band_slope_bound(body, force, units) / band_slope_bound(body, force, units, sharp=False))


def band_slope_bound(body: Body, force: BandedForce, units, sharp: bool = True) -> float:
    """Upper bound of the slope df/dD of the banded pair force (non-dimensional stiffness).

    f = sum_r k_r g B_r(D), g = D - (r_i + r_j), B_r = (E_r - E_r+1) / 2, E_e = erf(beta (D - e)):
        df/dD = sum_r k_r B_r + g sum_e dk_e (beta / sqrt(pi)) exp(-beta^2 (D - e)^2),
    dk_e = k(band starting at e) - k(band ending at e).  The first sum is at most max_r k_r.
    Near edge e, g = g_e + u and the edge's term is at most
        max(0, g_e dk_e) beta / sqrt(pi) + 0.242 |dk_e|     (max |u| beta exp(-beta^2 u^2) = e^-1/2 / sqrt 2).
    Only an edge away from contact where the force steps up in the restoring sense
    (g_e dk_e > 0) grows with beta.  The bilinear model has none: at contact g_e = 0 (a
    bounded 0.242 |k_c - k_t|), at the attraction edge the tension ends (g_e > 0, dk < 0:
    softening, and a pair just inside is pulled away from the edge, so none rests there).
    Summed over edges (an upper bound when edges are close).  ``sharp=False``: without the
    beta-growing terms, with the material's stiffest pair (1/2) as the largest k."""
    u = units
    ks = [_pair_value(body, b.k, u.stiffness) for b in force.bands]
    r = np.asarray(body.radius, np.float64) / u.D0
    R = np.broadcast_to(np.asarray(body.attraction_radii(), np.float64) / u.D0, r.shape)
    beta = _largest_pair(body.beta)  # the kernels' pair beta: the series value, largest over pairs
    bound = max(ks) if sharp else 0.5
    for e_idx, edge in enumerate(force.edges):
        k_in = ks[e_idx - 1] if e_idx > 0 else 0.0
        k_out = ks[e_idx] if e_idx < len(ks) else 0.0
        dk = k_out - k_in
        if edge.base == "zero":
            g = -2.0 * r  # pairs of equal particles: the extremes of g_e over the body
        elif edge.base == "contact":
            g = (edge.scale - 1.0) * 2.0 * r
        else:
            g = edge.scale * 2.0 * R - 2.0 * r
        steep = max(0.0, float(np.max(g * dk))) if sharp else 0.0
        bound += steep * beta / math.sqrt(math.pi) + 0.242 * abs(dk)
    return bound


def network_damping_rate(body: Body, units, force: BandedForce, walls, iterations: int = 60) -> float:
    """Largest decay rate (non-dimensional) of the dashpot network of ``body`` as it stands:
    the top eigenvalue of M^-1/2 C M^-1/2, C the damping matrix of every pair within
    reach (each with the larger of its series c_c and c_t, band weight 1: an upper bound of
    the banded operator), found by power iteration; plus a wall contact's c / m.  O(n z)."""
    from .isotropy import contact_pairs

    u = units
    x = np.asarray(body.position, np.float64) / u.D0
    n, dim = x.shape
    keep = None
    if n > SAMPLE_LIMIT:
        # a large body: the estimate from the SAMPLE_LIMIT particles nearest its centroid
        # (host numpy, ~3 s per 1e5 particles: a 1.6e7 body would take minutes at every set-up).
        # The bulk sets the fastest mode of a homogeneous body; the 1.5 of 2 margin covers
        # the sampling and contacts that change later.
        d2 = np.sum((x - x.mean(axis=0)) ** 2, axis=1)
        keep = np.argpartition(d2, SAMPLE_LIMIT)[:SAMPLE_LIMIT]
        x = x[keep]
        n = SAMPLE_LIMIT
    m = np.broadcast_to(np.asarray(body.masses(), np.float64) / u.m0, (body.n,))
    m = m if keep is None else m[keep]
    beta_min = float(np.min(np.asarray(body.beta, np.float64)))
    reach = np.asarray(body.attraction_radii(), np.float64) / u.D0 + BAND_TAIL / beta_min
    reach = reach if keep is None else reach[keep]
    i, j = contact_pairs(x, reach)
    cmax = np.zeros(i.size)
    for name in ("c_c", "c_t"):
        if name in force.fields:
            c = np.broadcast_to(np.asarray(body.material(name), np.float64) / u.damping, (body.n,))
            c = c if keep is None else c[keep]
            with np.errstate(divide="ignore", invalid="ignore"):
                cij = np.where(c[i] + c[j] > 0, c[i] * c[j] / (c[i] + c[j]), 0.0)
            cmax = np.maximum(cmax, cij)
    wall = 0.0
    if walls:
        c = np.asarray(body.material("c_c"), np.float64) / u.damping
        wall = float(np.max(c)) / float(np.min(m))
    if i.size == 0:
        return wall
    d = x[j] - x[i]
    nv = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    sm = np.sqrt(m)
    rng = np.random.default_rng(12345)
    w = rng.standard_normal((n, dim))
    lam = 0.0
    for _ in range(iterations):
        w /= np.linalg.norm(w)
        v = w / sm[:, None]
        rel = np.einsum("pk,pk->p", v[i] - v[j], nv) * cmax  # c_ij n . (v_i - v_j)
        f = rel[:, None] * nv
        y = np.zeros_like(w)
        for a in range(dim):
            y[:, a] = np.bincount(i, f[:, a], minlength=n) - np.bincount(j, f[:, a], minlength=n)
        y /= sm[:, None]
        lam = float(np.linalg.norm(y))
        w = y
    return 1.05 * lam + wall  # power iteration approaches from below: a margin
