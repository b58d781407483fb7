"""All of grfsim's Warp kernels, generated for a scene.

``engine_kernels(spec)`` builds (once per spec, cached) the kernels a simulation needs:
the neighbour-list build, the two fused RK2 stages and the diagnostics.  Everything the
scene does not use is decided in Python at code-generation time through ``wp.static``:
2D or 3D, float32 or float64, the band list, damping, walls, and whether each material
constant is one scalar for all particles or an array.  No kernel branches per pair on a
feature the scene lacks.

All quantities inside kernels are non-dimensional (SPEC section 2): lengths in D0, masses
in m0, time in 1/omega0.  Neighbour lists are full (each pair stored from both sides), so
every particle sums its own force and no atomics are needed in the force kernels: results
are bitwise reproducible run to run.
"""
import functools
import hashlib
from dataclasses import dataclass

import warp as wp

wp.config.log_level = 30  # warnings only: no per-module load lines

# Beyond 6/beta past the last edge the band is below erfc(6) ~ 2e-17: below float64 rounding.
BAND_TAIL = 6.0
# Slots for the displacement/speed maxima (spread atomics to avoid one hot address).
MAX_SLOTS = 1024

FIELDS = ("mass", "k_c", "k_t", "c_c", "c_t", "beta")


@dataclass(frozen=True)
class KernelSpec:
    """What the generated kernels are specialised to (hashable: one compile per spec)."""

    dim: int
    dtype: str  # "float32" | "float64"
    edges: tuple  # ((base, scale), ...) p+1 edges
    laws: tuple  # ((k_ref, c_ref), ...) p laws; ref = ("f", field) | ("v", value) | None
    uniform: frozenset  # names in FIELDS that are one scalar for all particles
    attraction: str  # "ratio" (R = lambda r) | "array"
    n_walls: int = 0
    wall_damping: bool = False
    wall_groups: bool = False  # particle i meets only walls 2 g_i and 2 g_i + 1 (specimens side by side)
    drag: bool = False  # background damping on absolute velocity (a cure accelerator)
    # skip erf where it rounds to +-1: "all" edges (faster on the CPU; a branch per edge),
    # "zero" only the edge at D = 0 (erf(beta D) is 1 for every pair not overlapping by more
    # than 1 - 4 / (beta D0): a branch all threads take alike; not yet timed on a GPU), or "none"
    erf_tails: str = "none"
    # Warp module options for these kernels, as sorted (name, value) pairs: e.g. fast_math,
    # block_dim, default_grid_stride (tuning on a GPU; bench/step.py --kernel-options)
    module_options: tuple = ()

    @property
    def damping(self) -> bool:
        return any(c is not None for _, c in self.laws)


def _scalar(spec):
    return wp.float64 if spec.dtype == "float64" else wp.float32


@functools.lru_cache(maxsize=None)
def material_struct(dtype_name: str):
    """Per-particle data. A uniform field has a 1-element array and its value in ``<name>0``."""
    s = wp.float64 if dtype_name == "float64" else wp.float32

    @wp.struct
    class Material:
        radius: wp.array(dtype=s)
        attraction: wp.array(dtype=s)  # R_i (only read when attraction == "array")
        ratio: s  # lambda (R = lambda r) when attraction == "ratio"
        mass: wp.array(dtype=s)
        mass0: s
        k_c: wp.array(dtype=s)
        k_c0: s
        k_t: wp.array(dtype=s)
        k_t0: s
        c_c: wp.array(dtype=s)
        c_c0: s
        c_t: wp.array(dtype=s)
        c_t0: s
        beta: wp.array(dtype=s)
        beta0: s
        group: wp.array(dtype=wp.int32)  # wall group of each particle (wall_groups only)
        drag: s  # background drag rate gamma: a -= gamma v (drag only)

    return Material


def _series_func(uniform: bool, s):
    """Pair value of a material field: series rule 1/k = 1/k_i + 1/k_j (eq. 12)."""
    if uniform:
        @wp.func
        def pair(arr: wp.array(dtype=s), v0: s, i: int, j: int) -> s:
            return s(0.5) * v0
    else:
        @wp.func
        def pair(arr: wp.array(dtype=s), v0: s, i: int, j: int) -> s:
            a = arr[i]
            b = arr[j]
            out = s(0.0)
            if a + b > s(0.0):
                out = a * b / (a + b)
            return out
    return pair


def _own_func(uniform: bool, s):
    """A particle's own value of a material field."""
    if uniform:
        @wp.func
        def own(arr: wp.array(dtype=s), v0: s, i: int) -> s:
            return v0
    else:
        @wp.func
        def own(arr: wp.array(dtype=s), v0: s, i: int) -> s:
            return arr[i]
    return own


def _edge_func(base: str, scale: float, s):
    """Edge distance of a pair from its contact (r_i + r_j) and attraction (R_i + R_j) sums."""
    c = s(scale)
    if base == "zero":
        @wp.func
        def edge(rs: s, Rs: s) -> s:
            return s(0.0)
    elif base == "contact":
        @wp.func
        def edge(rs: s, Rs: s) -> s:
            return wp.static(c) * rs
    else:
        @wp.func
        def edge(rs: s, Rs: s) -> s:
            return wp.static(c) * Rs
    return edge


def _coef_func(ref, s, v4):
    """A law coefficient: a pair material value (component of pm) or a constant."""
    comp = {"k_c": 0, "k_t": 1, "c_c": 2, "c_t": 3}
    if ref is None:
        @wp.func
        def coef(pm: v4) -> s:
            return s(0.0)
    elif ref[0] == "f":
        idx = comp[ref[1]]

        @wp.func
        def coef(pm: v4) -> s:
            return pm[wp.static(idx)]
    else:
        val = s(ref[1])

        @wp.func
        def coef(pm: v4) -> s:
            return wp.static(val)
    return coef


@functools.lru_cache(maxsize=None)
def _erf_func(dtype: str, tails: bool):
    """erf, or erf with its tails cut where it rounds to +-1 in this precision:
    erfc(6) = 2e-17 is under half a float64 ulp of 1, erfc(4) = 1.5e-8 under half a float32
    ulp, so the cut changes no result; most pairs sit far from a band edge."""
    s = wp.float64 if dtype == "float64" else wp.float32
    T = 6.0 if dtype == "float64" else 4.0
    if not tails:
        @wp.func
        def erf_full(x: s) -> s:
            return wp.erf(x)
        return erf_full

    @wp.func
    def erf_cut(x: s) -> s:
        if x >= s(T):
            return s(1.0)
        if x <= s(-T):
            return s(-1.0)
        return wp.erf(x)
    return erf_cut


def _band_chain(spec, r: int):
    """f-sum of bands r..p-1 and erf at edge r, as a vec2 (recursion unrolls the patchwork)."""
    s = _scalar(spec)
    erf = _erf_func(spec.dtype, spec.erf_tails == "all" or (spec.erf_tails == "zero" and spec.edges[r][0] == "zero"))
    v2 = wp.types.vector(2, s)
    v4 = wp.types.vector(4, s)
    edge = _edge_func(*spec.edges[r], s)
    p = len(spec.laws)
    if r == p:
        @wp.func
        def link(D: s, beta: s, rs: s, Rs: s, g: s, gd: s, pm: v4) -> v2:
            e = wp.static(erf)(beta * (D - wp.static(edge)(rs, Rs)))
            return v2(s(0.0), e)
        return link
    nxt = _band_chain(spec, r + 1)
    kf = _coef_func(spec.laws[r][0], s, v4)
    cf = _coef_func(spec.laws[r][1], s, v4)
    damped = spec.laws[r][1] is not None

    @wp.func
    def link(D: s, beta: s, rs: s, Rs: s, g: s, gd: s, pm: v4) -> v2:
        e = wp.static(erf)(beta * (D - wp.static(edge)(rs, Rs)))
        rest = wp.static(nxt)(D, beta, rs, Rs, g, gd, pm)
        law = wp.static(kf)(pm) * g
        if wp.static(damped):
            law = law + wp.static(cf)(pm) * gd
        return v2(law * s(0.5) * (e - rest[1]) + rest[0], e)
    return link


def _energy_chain(spec, r: int):
    """Elastic energy of bands r..p-1 for one pair (float64), exact for erf bands.

    U(D) = int_{Dc}^{D} f_el(s) ds with f_el = sum_r k_r (s - rs) band_r(s) and Dc the end of
    the pair's range, so that dU/dD = f (positive f attracts) and U(Dc) = 0.  Uses
    H(s; e) = int (s - rs) erf(beta (s - e)) ds
            = (u^2/2 - 1/(4 beta^2)) erf(beta u) + u exp(-beta^2 u^2)/(2 beta sqrt(pi))
              + (e - rs) (u erf(beta u) + exp(-beta^2 u^2)/(beta sqrt(pi))),   u = s - e.
    """
    d = wp.float64
    v4 = wp.types.vector(4, d)
    p = len(spec.laws)
    if r == p:
        @wp.func
        def link(D: d, Dc: d, beta: d, rs: d, Rs: d, pm: v4) -> d:
            return d(0.0)
        return link
    a_edge = _edge_func(*spec.edges[r], d)
    b_edge = _edge_func(*spec.edges[r + 1], d)
    kf = _coef_func(spec.laws[r][0], d, v4)
    nxt = _energy_chain(spec, r + 1)

    @wp.func
    def link(D: d, Dc: d, beta: d, rs: d, Rs: d, pm: v4) -> d:
        a = wp.static(a_edge)(rs, Rs)
        b = wp.static(b_edge)(rs, Rs)
        k = wp.static(kf)(pm)
        du = (H(D, a, rs, beta) - H(D, b, rs, beta)) - (H(Dc, a, rs, beta) - H(Dc, b, rs, beta))
        return d(0.5) * k * du + wp.static(nxt)(D, Dc, beta, rs, Rs, pm)
    return link


@wp.func
def H(x: wp.float64, e: wp.float64, rs: wp.float64, beta: wp.float64) -> wp.float64:
    u = x - e
    ef = wp.erf(beta * u)
    ex = wp.exp(-beta * beta * u * u)
    sp = wp.float64(1.7724538509055159)  # sqrt(pi)
    t1 = (wp.float64(0.5) * u * u - wp.float64(0.25) / (beta * beta)) * ef + u * ex / (wp.float64(2.0) * beta * sp)
    t2 = (e - rs) * (u * ef + ex / (beta * sp))
    return t1 + t2


@functools.lru_cache(maxsize=None)
def engine_kernels(spec: KernelSpec):
    """Build the kernels of one scene. Returns a namespace of kernels and the struct types."""
    s = _scalar(spec)
    dim = spec.dim
    vec = wp.types.vector(dim, s)
    v4 = wp.types.vector(4, s)
    Material = material_struct(spec.dtype)
    U = spec.uniform
    used = {ref[1] for law in spec.laws for ref in law if ref is not None and ref[0] == "f"}
    if spec.n_walls:
        used |= {"k_c"} | ({"c_c"} if spec.wall_damping else set())
    pair_k_c = _series_func("k_c" in U, s)
    pair_k_t = _series_func("k_t" in U, s)
    pair_c_c = _series_func("c_c" in U, s)
    pair_c_t = _series_func("c_t" in U, s)
    pair_beta = _series_func("beta" in U, s)
    own_mass = _own_func("mass" in U, s)
    own_k_c = _own_func("k_c" in U, s)
    own_c_c = _own_func("c_c" in U, s)
    use = {f: (f in used) for f in ("k_c", "k_t", "c_c", "c_t")}
    top = _edge_func(*spec.edges[-1], s)
    chain = _band_chain(spec, 0)
    energy = _energy_chain(spec, 0)
    # one Warp module per spec: its kernels compile together and land in Warp's kernel cache
    module = "grfsim_" + hashlib.sha1(repr(spec).encode()).hexdigest()[:12]
    if spec.module_options:
        wp.set_module_options(dict(spec.module_options), module=module)

    def kernel(f):
        return wp.kernel(f, module=module, enable_backward=False)

    ratio_mode = spec.attraction == "ratio"
    damping = spec.damping
    NW = spec.n_walls
    wall_damping = spec.wall_damping
    grouped = spec.wall_groups
    NWL = 2 if grouped else NW  # walls each particle looks at
    drag = spec.drag
    tail = s(BAND_TAIL)

    @wp.func
    def pair_material(m: Material, i: int, j: int) -> v4:
        pm = v4()
        if wp.static(use["k_c"]):
            pm[0] = wp.static(pair_k_c)(m.k_c, m.k_c0, i, j)
        if wp.static(use["k_t"]):
            pm[1] = wp.static(pair_k_t)(m.k_t, m.k_t0, i, j)
        if wp.static(use["c_c"]):
            pm[2] = wp.static(pair_c_c)(m.c_c, m.c_c0, i, j)
        if wp.static(use["c_t"]):
            pm[3] = wp.static(pair_c_t)(m.c_t, m.c_t0, i, j)
        return pm

    @wp.func
    def attraction_sum(m: Material, i: int, j: int, rs: s) -> s:
        if wp.static(ratio_mode):
            return m.ratio * rs
        return m.attraction[i] + m.attraction[j]

    @wp.func
    def accel(i: int, X: wp.array(dtype=vec), V: wp.array(dtype=vec), nbr_start: wp.array(dtype=wp.int32),
              nbr: wp.array(dtype=wp.int32), nbr_count: wp.array(dtype=wp.int32), m: Material,
              wall_point: wp.array(dtype=vec), wall_normal: wp.array(dtype=vec), wall_vel: wp.array(dtype=vec),
              wall_inv_k: wp.array(dtype=s), wall_c: wp.array(dtype=s), wall_force: wp.array(dtype=vec),
              stage: int, t: s) -> vec:
        xi = X[i]
        vi = V[i]
        ri = m.radius[i]
        f = vec()
        q0 = nbr_start[i]
        for q in range(q0, q0 + nbr_count[i]):
            j = nbr[q]
            d = X[j] - xi
            D = wp.length(d)
            rs = ri + m.radius[j]
            Rs = attraction_sum(m, i, j, rs)
            beta = wp.static(pair_beta)(m.beta, m.beta0, i, j)
            if D < wp.static(top)(rs, Rs) + tail / beta and D > s(0.0):
                n = d / D
                gd = s(0.0)
                if wp.static(damping):
                    gd = wp.dot(n, V[j] - vi)
                pm = pair_material(m, i, j)
                fs = wp.static(chain)(D, beta, rs, Rs, D - rs, gd, pm)
                f = f + fs[0] * n
        if wp.static(NW > 0):
            kc = wp.static(own_k_c)(m.k_c, m.k_c0, i)
            cc = s(0.0)
            if wp.static(wall_damping):
                cc = wp.static(own_c_c)(m.c_c, m.c_c0, i)
            w0 = int(0)
            if wp.static(grouped):
                w0 = 2 * m.group[i]
            for wl in range(wp.static(NWL)):
                w = w0 + wl
                nw = wall_normal[w]
                vw = wall_vel[w]
                gap = wp.dot(xi - (wall_point[w] + vw * t), nw)
                if gap < ri:
                    k = s(1.0) / (s(1.0) / kc + wall_inv_k[w])
                    fn = k * (ri - gap)
                    if wp.static(wall_damping):
                        cw = wall_c[w]
                        c = s(0.0)
                        if cc + cw > s(0.0) and cw > s(0.0):
                            c = cc * cw / (cc + cw)
                        fn = fn - c * wp.dot(vi - vw, nw)
                    if fn > s(0.0):
                        f = f + fn * nw
                        wp.atomic_add(wall_force, stage * wp.static(max(NW, 1)) + w, -fn * nw)
        a = f / wp.static(own_mass)(m.mass, m.mass0, i)
        if wp.static(drag):
            a = a - m.drag * vi
        return a

    @kernel
    def rk2_stage1(X: wp.array(dtype=vec), V: wp.array(dtype=vec), nbr_start: wp.array(dtype=wp.int32),
                   nbr: wp.array(dtype=wp.int32), nbr_count: wp.array(dtype=wp.int32), m: Material,
                   wall_point: wp.array(dtype=vec), wall_normal: wp.array(dtype=vec), wall_vel: wp.array(dtype=vec),
                   wall_inv_k: wp.array(dtype=s), wall_c: wp.array(dtype=s), wall_force: wp.array(dtype=vec),
                   clock: wp.array(dtype=wp.float64), dt: s,
                   X1: wp.array(dtype=vec), V1: wp.array(dtype=vec), A1: wp.array(dtype=vec)):
        # g1 = F(z); z1 = z + dt g1.  The time lives on the device (clock, float64) so that
        # steps can be captured in a CUDA graph.
        i = wp.tid()
        t = s(clock[0])
        a = accel(i, X, V, nbr_start, nbr, nbr_count, m, wall_point, wall_normal, wall_vel, wall_inv_k, wall_c,
                  wall_force, 0, t)
        A1[i] = a
        X1[i] = X[i] + dt * V[i]
        V1[i] = V[i] + dt * a

    @kernel
    def rk2_stage2(X: wp.array(dtype=vec), V: wp.array(dtype=vec), nbr_start: wp.array(dtype=wp.int32),
                   nbr: wp.array(dtype=wp.int32), nbr_count: wp.array(dtype=wp.int32), m: Material,
                   wall_point: wp.array(dtype=vec), wall_normal: wp.array(dtype=vec), wall_vel: wp.array(dtype=vec),
                   wall_inv_k: wp.array(dtype=s), wall_c: wp.array(dtype=s), wall_force: wp.array(dtype=vec),
                   clock: wp.array(dtype=wp.float64), dt: s,
                   X1: wp.array(dtype=vec), V1: wp.array(dtype=vec), A1: wp.array(dtype=vec)):
        # g2 = F(z1); z_new = z + dt/2 (g1 + g2).  Reads only X1, V1 of neighbours, so the
        # in-place update of X, V (own index only) is race-free.
        i = wp.tid()
        t = s(clock[0])
        a = accel(i, X1, V1, nbr_start, nbr, nbr_count, m, wall_point, wall_normal, wall_vel, wall_inv_k, wall_c,
                  wall_force, 1, t + dt)
        h = s(0.5) * dt
        X[i] = X[i] + h * (V[i] + V1[i])
        V[i] = V[i] + h * (A1[i] + a)

    @kernel
    def advance_clock(clock: wp.array(dtype=wp.float64), dt: wp.float64):
        clock[0] = clock[0] + dt  # the host's t += dt, the same float64 addition

    @kernel
    def to_grid_points(X: wp.array(dtype=vec), out: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        x = X[i]
        p = wp.vec3(float(x[0]), float(x[1]), 0.0)
        if wp.static(dim == 3):
            p = wp.vec3(float(x[0]), float(x[1]), float(x[2]))
        out[i] = p

    @wp.func
    def pair_reach(m: Material, i: int, j: int, skin: s) -> s:
        rs = m.radius[i] + m.radius[j]
        Rs = attraction_sum(m, i, j, rs)
        beta = wp.static(pair_beta)(m.beta, m.beta0, i, j)
        return wp.static(top)(rs, Rs) + tail / beta + skin

    @kernel
    def count_neighbours(grid: wp.uint64, G: wp.array(dtype=wp.vec3), X: wp.array(dtype=vec), m: Material,
                         query_radius: float, skin: s, counts: wp.array(dtype=wp.int32)):
        i = wp.tid()
        xi = X[i]
        c = int(0)
        query = wp.hash_grid_query(grid, G[i], query_radius)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if j != i:
                if wp.length(X[j] - xi) < pair_reach(m, i, j, skin):
                    c += 1
        counts[i] = c

    @kernel
    def fill_neighbours(grid: wp.uint64, G: wp.array(dtype=wp.vec3), X: wp.array(dtype=vec), m: Material,
                        query_radius: float, skin: s, nbr_start: wp.array(dtype=wp.int32),
                        nbr: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32),
                        overflow: wp.array(dtype=wp.int32), coincident: wp.array(dtype=wp.int32)):
        """Particle i's neighbours into its room nbr_start[i] .. nbr_start[i + 1], in query
        order; counts[i] = how many there are (the kernels read that many).  overflow[0] = 1 if
        a particle had too little room; coincident[0] = i + 1 for a centre on another's."""
        i = wp.tid()
        xi = X[i]
        q0 = nbr_start[i]
        room = nbr_start[i + 1] - q0
        c = int(0)
        query = wp.hash_grid_query(grid, G[i], query_radius)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if j != i:
                D = wp.length(X[j] - xi)
                if D < pair_reach(m, i, j, skin):
                    if c < room:
                        nbr[q0 + c] = j
                    c += 1
                    if D <= s(1.0e-6) * (m.radius[i] + m.radius[j]):
                        coincident[0] = i + 1
        counts[i] = c
        if c > room:
            overflow[0] = 1

    @kernel
    def room_from_counts(counts: wp.array(dtype=wp.int32), room: wp.array(dtype=wp.int32)):
        i = wp.tid()
        c = counts[i]
        room[i] = c + c / 8 + 2  # 12% and two more than last time

    @kernel
    def motion_maxima(X: wp.array(dtype=vec), X0: wp.array(dtype=vec), V: wp.array(dtype=vec),
                      A: wp.array(dtype=vec), out: wp.array(dtype=s, ndim=2)):
        # max displacement since the last build, max speed, max acceleration (squared)
        i = wp.tid()
        slot = i % wp.static(MAX_SLOTS)
        wp.atomic_max(out, 0, slot, wp.length_sq(X[i] - X0[i]))
        wp.atomic_max(out, 1, slot, wp.length_sq(V[i]))
        wp.atomic_max(out, 2, slot, wp.length_sq(A[i]))

    d = wp.float64
    d4 = wp.types.vector(4, d)

    @kernel
    def diagnostics(X: wp.array(dtype=vec), V: wp.array(dtype=vec), nbr_start: wp.array(dtype=wp.int32),
                    nbr: wp.array(dtype=wp.int32), nbr_count: wp.array(dtype=wp.int32), m: Material,
                    wall_point: wp.array(dtype=vec), wall_normal: wp.array(dtype=vec), wall_vel: wp.array(dtype=vec),
                    wall_inv_k: wp.array(dtype=s), t: s,
                    sums: wp.array(dtype=d), momentum: wp.array(dtype=d), vmax2: wp.array(dtype=d),
                    min_gap: wp.array(dtype=d)):
        # sums: [kinetic, elastic (pairs), elastic (walls), contacts (pairs, D < r_i + r_j)]
        i = wp.tid()
        xi = X[i]
        vi = V[i]
        mi = d(wp.static(own_mass)(m.mass, m.mass0, i))
        v2 = d(wp.length_sq(vi))
        wp.atomic_add(sums, 0, d(0.5) * mi * v2)
        wp.atomic_max(vmax2, 0, v2)
        for c in range(wp.static(dim)):
            wp.atomic_add(momentum, c, mi * d(vi[c]))
        ri = m.radius[i]
        e = d(0.0)
        contacts = int(0)
        q0 = nbr_start[i]
        for q in range(q0, q0 + nbr_count[i]):
            j = nbr[q]
            D = wp.length(X[j] - xi)
            rs = ri + m.radius[j]
            Rs = attraction_sum(m, i, j, rs)
            beta = wp.static(pair_beta)(m.beta, m.beta0, i, j)
            Dc = wp.static(top)(rs, Rs) + tail / beta
            if D < rs:
                contacts += 1
            wp.atomic_min(min_gap, 0, d(D / rs))
            if D < Dc:
                pm = pair_material(m, i, j)
                pmd = d4(d(pm[0]), d(pm[1]), d(pm[2]), d(pm[3]))
                e += wp.static(energy)(d(D), d(Dc), d(beta), d(rs), d(Rs), pmd)
        wp.atomic_add(sums, 1, d(0.5) * e)  # each pair is seen from both sides
        wp.atomic_add(sums, 3, d(0.5) * d(contacts))
        if wp.static(NW > 0):
            kc = wp.static(own_k_c)(m.k_c, m.k_c0, i)
            w0 = int(0)
            if wp.static(grouped):
                w0 = 2 * m.group[i]
            for wl in range(wp.static(NWL)):
                w = w0 + wl
                gap = wp.dot(xi - (wall_point[w] + wall_vel[w] * t), wall_normal[w])
                if gap < ri:
                    k = s(1.0) / (s(1.0) / kc + wall_inv_k[w])
                    wp.atomic_add(sums, 2, d(0.5) * d(k) * d(ri - gap) * d(ri - gap))

    @kernel
    def gather_vec(src: wp.array(dtype=vec), perm: wp.array(dtype=wp.int32), dst: wp.array(dtype=vec)):
        i = wp.tid()
        dst[i] = src[perm[i]]

    @kernel
    def scatter_vec(src: wp.array(dtype=vec), perm: wp.array(dtype=wp.int32), dst: wp.array(dtype=vec)):
        # back to the original particle order: slot i holds particle perm[i]
        i = wp.tid()
        dst[perm[i]] = src[i]

    @kernel
    def gather_scalar(src: wp.array(dtype=s), perm: wp.array(dtype=wp.int32), dst: wp.array(dtype=s)):
        i = wp.tid()
        dst[i] = src[perm[i]]

    @kernel
    def gather_int(src: wp.array(dtype=wp.int32), perm: wp.array(dtype=wp.int32), dst: wp.array(dtype=wp.int32)):
        i = wp.tid()
        dst[i] = src[perm[i]]

    @kernel
    def cell_order(grid: wp.uint64, perm: wp.array(dtype=wp.int32)):
        i = wp.tid()
        perm[i] = wp.hash_grid_point_id(grid, i)

    class K:
        pass

    k = K()
    for name, obj in list(locals().items()):
        if isinstance(obj, wp.Kernel):
            setattr(k, name, obj)
    k.Material = Material
    k.vec = vec
    k.scalar = s
    return k
