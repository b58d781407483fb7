"""Wall contact (SPEC section 5, test): a compression-only spring-dashpot between a particle
and a rigid plane, the particle's k_c (and c_c) in series with the wall's.  One function
gives the spring of a contact to both the force and the diagnostics kernels."""
from dataclasses import dataclass

import warp as wp

from .spec import KernelSpec, material_struct, walls_struct


@dataclass(frozen=True)
class WallLaw:
    """first(m, i) -> the first wall particle i meets (2 g_i for wall groups, else 0);
    spring(xi, ri, kc, w, walls, t) -> vec2 (overlap, series stiffness), overlap <= 0 off
    contact; force(xi, vi, ri, kc, cc, w, walls, t) -> the normal force on the particle
    (>= 0 pushes it along the wall's normal; 0 off contact or where the dashpot would pull)."""

    first: object
    spring: object
    force: object
    per_particle: int  # walls each particle looks at


def wall_law(spec: KernelSpec) -> WallLaw:
    s, vec = spec.scalar, spec.vec
    v2 = wp.types.vector(2, s)
    Material = material_struct(spec.dtype)
    Walls = walls_struct(spec.dim, spec.dtype)
    grouped = spec.wall_groups
    damped = spec.wall_damping

    @wp.func
    def first_wall(m: Material, i: int) -> int:
        w0 = int(0)
        if wp.static(grouped):
            w0 = 2 * m.group[i]
        return w0

    @wp.func
    def wall_spring(xi: vec, ri: s, kc: s, w: int, walls: Walls, t: s) -> v2:
        ov = ri - wp.dot(xi - (walls.point[w] + walls.vel[w] * t), walls.normal[w])
        k = s(0.0)
        if ov > s(0.0):
            k = s(1.0) / (s(1.0) / kc + walls.inv_k[w])
        return v2(ov, k)

    @wp.func
    def wall_force(xi: vec, vi: vec, ri: s, kc: s, cc: s, w: int, walls: Walls, t: s) -> s:
        sk = wall_spring(xi, ri, kc, w, walls, t)
        fn = s(0.0)
        if sk[0] > s(0.0):
            fn = sk[1] * sk[0]
            if wp.static(damped):
                cw = walls.c[w]
                c = s(0.0)
                if cc + cw > s(0.0) and cw > s(0.0):
                    c = cc * cw / (cc + cw)
                fn = fn - c * wp.dot(vi - walls.vel[w], walls.normal[w])
        return fn

    return WallLaw(first=first_wall, spring=wall_spring, force=wall_force,
                   per_particle=2 if grouped else spec.n_walls)
