"""The equations of motion and RK2 (Heun, SPEC section 3) as two fused kernels a step.

Neighbour lists are full (each pair stored from both sides), so every particle sums its own
force and no atomics are needed for it: results are bitwise reproducible run to run.
"""
import warp as wp

from .pair import PairLaw
from .spec import KernelSpec, N_STAGES, lists_struct, material_struct, walls_struct
from .walls import WallLaw


def acceleration_func(spec: KernelSpec, law: PairLaw, walls_law: WallLaw):
    """accel(i, X, V, lists, m, walls, stage, t) -> particle i's acceleration: the banded
    pair forces, the wall contacts (their reactions summed into walls.force row ``stage``)
    and the background drag."""
    s, vec = spec.scalar, spec.vec
    Material = material_struct(spec.dtype)
    Walls = walls_struct(spec.dim, spec.dtype)
    Lists = lists_struct()
    damping, drag = spec.damping, spec.drag
    NW, wall_damping = spec.n_walls, spec.wall_damping
    NWL = walls_law.per_particle

    @wp.func
    def pair_force(i: int, xi: vec, vi: vec, ri: s, X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists,
                   m: Material) -> vec:
        f = vec()
        q0 = lists.start[i]
        for q in range(q0, q0 + lists.count[i]):
            j = lists.nbr[q]
            d = X[j] - xi
            D = wp.length(d)
            rs = ri + m.radius[j]
            Rs = wp.static(law.attraction_sum)(m, i, j, rs)
            beta = wp.static(law.beta)(m.beta, m.beta0, i, j)
            if D < wp.static(law.range)(rs, Rs, beta) and D > s(0.0):
                n = d / D
                gd = s(0.0)
                if wp.static(damping):
                    gd = wp.dot(n, V[j] - vi)
                pm = wp.static(law.material)(m, i, j)
                fs = wp.static(law.chain)(D, beta, rs, Rs, D - rs, gd, pm)
                f = f + fs[0] * n
        return f

    @wp.func
    def accel(i: int, X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
              stage: int, t: s) -> vec:
        xi = X[i]
        vi = V[i]
        ri = m.radius[i]
        f = pair_force(i, xi, vi, ri, X, V, lists, m)
        if wp.static(NW > 0):
            kc = wp.static(law.own_k_c)(m.k_c, m.k_c0, i)
            cc = s(0.0)
            if wp.static(wall_damping):
                cc = wp.static(law.own_c_c)(m.c_c, m.c_c0, i)
            w0 = wp.static(walls_law.first)(m, i)
            for wl in range(wp.static(NWL)):
                w = w0 + wl
                fn = wp.static(walls_law.force)(xi, vi, ri, kc, cc, w, walls, t)
                if fn > s(0.0):
                    nw = walls.normal[w]
                    f = f + fn * nw
                    wp.atomic_add(walls.force, stage * wp.static(max(NW, 1)) + w, -fn * nw)
        a = f / wp.static(law.own_mass)(m.mass, m.mass0, i)
        if wp.static(drag):
            a = a - m.drag * vi
        return a

    return accel


def rk2_kernels(spec: KernelSpec, accel, kernel):
    """(stage1, stage2, advance_clock): g1 = F(z), z1 = z + dt g1; g2 = F(z1),
    z_new = z + dt/2 (g1 + g2).  The time lives on the device (``clock``, float64) so that
    steps can be captured in a CUDA graph."""
    s, vec = spec.scalar, spec.vec
    Material = material_struct(spec.dtype)
    Walls = walls_struct(spec.dim, spec.dtype)
    Lists = lists_struct()
    assert N_STAGES == 2

    @kernel
    def rk2_stage1(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
                   clock: wp.array(dtype=wp.float64), dt: s,
                   X1: wp.array(dtype=vec), V1: wp.array(dtype=vec), A1: wp.array(dtype=vec)):
        i = wp.tid()
        t = s(clock[0])
        a = accel(i, X, V, lists, m, walls, 0, t)
        A1[i] = a
        X1[i] = X[i] + dt * V[i]
        V1[i] = V[i] + dt * a

    @kernel
    def rk2_stage2(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
                   clock: wp.array(dtype=wp.float64), dt: s,
                   X1: wp.array(dtype=vec), V1: wp.array(dtype=vec), A1: wp.array(dtype=vec)):
        # reads only X1, V1 of neighbours, so the in-place update of X, V (own index only)
        # is race-free
        i = wp.tid()
        t = s(clock[0])
        a = accel(i, X1, V1, lists, m, walls, 1, t + dt)
        h = s(0.5) * dt
        X[i] = X[i] + h * (V[i] + V1[i])
        V[i] = V[i] + h * (A1[i] + a)

    @kernel
    def advance_clock(clock: wp.array(dtype=wp.float64), dt: wp.float64):
        clock[0] = clock[0] + dt  # the host's t += dt, the same float64 addition

    return rk2_stage1, rk2_stage2, advance_clock
