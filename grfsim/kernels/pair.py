"""The pair law as Warp functions: the series rule, the band chain of the banded force
(SPEC section 1, eq. 5-9) and its elastic energy.

``pair_law(spec)`` returns the functions a scene's kernels call per pair; everything the
scene does not use is decided here, at code-generation time, through ``wp.static``.
"""
import functools
from dataclasses import dataclass

import warp as wp

from .spec import BAND_TAIL, KernelSpec, material_struct


def series_func(uniform: bool, s):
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


def own_func(uniform: bool, s):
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


@functools.lru_cache(maxsize=None)
def min_image_func(dim: int, dtype: str, periodic: tuple = (), with_axes: bool = False):
    """min_image(d, L) -> the minimum image of a pair vector d = x_j - x_i (SPEC section 10):
    on each periodic axis a, d[a] - L[a] where d[a] > L[a] / 2, d[a] + L[a] where
    d[a] < -L[a] / 2 (``grfsim.cell.Cell.separation`` does the same operations in numpy).
    ``L``: a vec3 of edge lengths; ``periodic``: flags per axis, () for free space (d as it
    is).  Every kernel that forms a pair vector in a periodic cell calls this one function;
    ``with_axes``: min_image(d, L, axes), only on the axes whose bit is set in ``axes``."""
    s = wp.float64 if dtype == "float64" else wp.float32
    vec = wp.types.vector(dim, s)
    v3 = wp.types.vector(3, s)
    flags = tuple(bool(p) for p in periodic) + (False,) * 3
    if not any(flags):
        @wp.func
        def min_image_free(d: vec, L: v3) -> vec:
            return d

        @wp.func
        def min_image_axes_free(d: vec, L: v3, axes: int) -> vec:
            return d
        return min_image_axes_free if with_axes else min_image_free

    @wp.func
    def image(c: s, L: s) -> s:
        h = s(0.5) * L
        out = c
        if c > h:
            out = c - L
        elif c < -h:
            out = c + L
        return out

    @wp.func
    def min_image(d: vec, L: v3) -> vec:
        out = d
        if wp.static(flags[0]):
            out[0] = image(d[0], L[0])
        if wp.static(flags[1]):
            out[1] = image(d[1], L[1])
        if wp.static(dim == 3 and flags[2]):
            out[2] = image(d[2], L[2])
        return out

    @wp.func
    def min_image_axes(d: vec, L: v3, axes: int) -> vec:
        out = d
        if wp.static(flags[0]):
            if (axes & 1) != 0:
                out[0] = image(d[0], L[0])
        if wp.static(flags[1]):
            if (axes & 2) != 0:
                out[1] = image(d[1], L[1])
        if wp.static(dim == 3 and flags[2]):
            if (axes & 4) != 0:
                out[2] = image(d[2], L[2])
        return out

    return min_image_axes if with_axes else min_image


def edge_func(base: str, scale: float, s):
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


def coef_func(ref, s, v4):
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
def erf_func(dtype: str, tails: bool):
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


def band_chain(spec: KernelSpec, r: int):
    """f-sum of bands r..p-1 and erf at edge r, as a vec2 (recursion unrolls the patchwork)."""
    s = spec.scalar
    erf = erf_func(spec.dtype, spec.erf_tails == "all" or (spec.erf_tails == "zero" and spec.edges[r][0] == "zero"))
    v2 = wp.types.vector(2, s)
    v4 = wp.types.vector(4, s)
    edge = edge_func(*spec.edges[r], s)
    p = len(spec.laws)
    if r == p:
        @wp.func
        def link(D: s, beta: s, rs: s, Rs: s, g: s, gd: s, pm: v4) -> v2:
            e = wp.static(erf)(beta * (D - wp.static(edge)(rs, Rs)))
            return v2(s(0.0), e)
        return link
    nxt = band_chain(spec, r + 1)
    kf = coef_func(spec.laws[r][0], s, v4)
    cf = coef_func(spec.laws[r][1], s, v4)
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


def energy_chain(spec: KernelSpec, r: int):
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
    a_edge = edge_func(*spec.edges[r], d)
    b_edge = edge_func(*spec.edges[r + 1], d)
    kf = coef_func(spec.laws[r][0], d, v4)
    nxt = energy_chain(spec, r + 1)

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


@dataclass(frozen=True)
class PairLaw:
    """The per-pair Warp functions of one scene (call them through ``wp.static``).

    seam(m, xi) -> bit a set where particle i (at xi) lies in the seam band of periodic axis a
    (its pairs may cross that seam); 0 inside the bands and always in free space;
    separation(m, near, xi, xj) -> x_j - x_i, by the minimum image on the axes of near (i's
    seam) (every kernel forms its pair vectors through it: the minimum image costs ~a third of
    a pair's time on a CPU, so particles inside the bands skip it);
    material(m, i, j) -> vec4 (k_c, k_t, c_c, c_t) in series; attraction_sum(m, i, j, rs) ->
    R_i + R_j; beta(m.beta, m.beta0, i, j) -> the pair's beta; range(rs, Rs, beta) -> the
    distance beyond which the force is zero to rounding (last edge + BAND_TAIL / beta);
    chain(D, beta, rs, Rs, g, g', pm) -> vec2 (f, erf at edge 0): f > 0 attracts;
    energy(D, Dc, beta, rs, Rs, pm) -> the pair's elastic energy (float64), 0 at Dc;
    own_mass, own_k_c, own_c_c(arr, v0, i) -> a particle's own value."""

    seam: object
    separation: object
    material: object
    attraction_sum: object
    beta: object
    range: object
    chain: object
    energy: object
    own_mass: object
    own_k_c: object
    own_c_c: object


def used_fields(spec: KernelSpec) -> set:
    """The material fields a scene's laws (and its walls) read."""
    used = {ref[1] for law in spec.laws for ref in law if ref is not None and ref[0] == "f"}
    if spec.n_walls:
        used |= {"k_c"} | ({"c_c"} if spec.wall_damping else set())
    return used


def pair_law(spec: KernelSpec) -> PairLaw:
    s = spec.scalar
    v4 = wp.types.vector(4, s)
    Material = material_struct(spec.dtype)
    U = spec.uniform
    use = {f: (f in used_fields(spec)) for f in ("k_c", "k_t", "c_c", "c_t")}
    pair_k_c = series_func("k_c" in U, s)
    pair_k_t = series_func("k_t" in U, s)
    pair_c_c = series_func("c_c" in U, s)
    pair_c_t = series_func("c_t" in U, s)
    top = edge_func(*spec.edges[-1], s)
    tail = s(BAND_TAIL)
    ratio_mode = spec.attraction == "ratio"
    vec = spec.vec
    periodic = any(spec.periodic)
    min_image = min_image_func(spec.dim, spec.dtype, spec.periodic, with_axes=True)

    flags = tuple(bool(p) for p in spec.periodic) + (False,) * 3

    @wp.func
    def seam(m: Material, xi: vec) -> int:
        near = int(0)
        if wp.static(flags[0]):
            if xi[0] < m.seam_lo[0] or xi[0] > m.seam_hi[0]:
                near = near | 1
        if wp.static(flags[1]):
            if xi[1] < m.seam_lo[1] or xi[1] > m.seam_hi[1]:
                near = near | 2
        if wp.static(spec.dim == 3 and flags[2]):
            if xi[2] < m.seam_lo[2] or xi[2] > m.seam_hi[2]:
                near = near | 4
        return near

    @wp.func
    def separation(m: Material, near: int, xi: vec, xj: vec) -> vec:
        d = xj - xi
        if wp.static(periodic):
            if near != 0:
                d = wp.static(min_image)(d, m.cell, near)
        return d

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
    def pair_range(rs: s, Rs: s, beta: s) -> s:
        return wp.static(top)(rs, Rs) + tail / beta

    return PairLaw(seam=seam, separation=separation, material=pair_material, attraction_sum=attraction_sum, beta=series_func("beta" in U, s),
                   range=pair_range, chain=band_chain(spec, 0), energy=energy_chain(spec, 0),
                   own_mass=own_func("mass" in U, s), own_k_c=own_func("k_c" in U, s),
                   own_c_c=own_func("c_c" in U, s))
