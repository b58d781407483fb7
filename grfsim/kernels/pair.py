"""The pair law as Warp functions: the pair's geometry (the seam bands, the minimum image,
the attraction sum) here, and the contact law's constants, range, force and energy from its
module in ``grfsim.laws`` (``spec.law``).

``pair_law(spec)`` returns the functions a scene's kernels call per pair; everything the
scene does not use is decided here, at code-generation time, through ``wp.static``.
"""
import functools
from dataclasses import dataclass

import warp as wp

from .. import laws
from ..laws.mixing import own_func
from .spec import KernelSpec, material_struct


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


@dataclass(frozen=True)
class PairLaw:
    """The per-pair Warp functions of one scene (call them through ``wp.static``).

    seam(m, xi) -> bit a set where particle i (at xi) lies in the seam band of periodic axis a
    (its pairs may cross that seam); 0 inside the bands and always in free space;
    separation(m, near, xi, xj) -> x_j - x_i, by the minimum image on the axes of near (i's
    seam) (every kernel forms its pair vectors through it: the minimum image costs ~a third of
    a pair's time on a CPU, so particles inside the bands skip it);
    attraction_sum(m, i, j, rs) -> R_i + R_j;
    from the contact law (``grfsim.laws``, e.g. the banded law's): material(m, i, j) -> vec4,
    the pair's constants mixed (banded: k_c, k_t, c_c, c_t in series); beta(m.beta, m.beta0,
    i, j) -> the pair's band sharpness (it sets the contact rule's width, CONTACT_WIDTHS /
    beta); range(rs, Rs, beta) -> the distance beyond which the force is zero to rounding;
    chain(D, beta, rs, Rs, g, g', pm) -> vec2 (f, law-specific): f > 0 attracts;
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
    """The material fields a scene's law (and its walls) read."""
    used = set(laws.get(spec.law).used_fields(spec))
    if spec.n_walls:
        used |= {"k_c"} | ({"c_c"} if spec.wall_damping else set())
    return used


def pair_law(spec: KernelSpec) -> PairLaw:
    s = spec.scalar
    Material = material_struct(spec.dtype)
    U = spec.uniform
    use = {f: (f in used_fields(spec)) for f in ("k_c", "k_t", "c_c", "c_t")}
    law = laws.get(spec.law).kernel_funcs(spec, use, Material)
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
    def attraction_sum(m: Material, i: int, j: int, rs: s) -> s:
        if wp.static(ratio_mode):
            return m.ratio * rs
        return m.attraction[i] + m.attraction[j]

    return PairLaw(seam=seam, separation=separation, attraction_sum=attraction_sum,
                   own_mass=own_func("mass" in U, s), own_k_c=own_func("k_c" in U, s),
                   own_c_c=own_func("c_c" in U, s), **law)
