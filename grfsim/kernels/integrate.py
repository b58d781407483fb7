"""The equations of motion and RK2 (Heun, SPEC section 3) as two fused kernels a step.

Neighbour lists are full (each pair stored from both sides), so every particle sums its own
force and no atomics are needed for it: results are bitwise reproducible run to run.
"""
import warp as wp

from .pair import PairLaw
from .spec import KernelSpec, N_STAGES, lists_struct, material_struct, walls_struct
from .walls import WallLaw


def time_funcs(spec: KernelSpec):
    """(step_of, time_of): step_of(m, i, dt) -> particle i's step (its body's in an ensemble,
    FIRE's on the device, else dt); time_of(m, i, clock) -> its clock (its body's, else clock[0])."""
    s = spec.scalar
    Material = material_struct(spec.dtype)
    bodies = spec.bodies
    device_dt = spec.integrator.device_step  # FIRE's step lives on the device (kernels/fire.py)

    @wp.func
    def step_of(m: Material, i: int, dt: s) -> s:
        h = dt
        if wp.static(bodies):
            h = s(m.body_dt[m.body[i]])
        elif wp.static(device_dt):
            h = s(m.body_dt[0])
        return h

    @wp.func
    def time_of(m: Material, i: int, clock: wp.array(dtype=wp.float64)) -> s:
        b = int(0)
        if wp.static(bodies):
            b = m.body[i]
        return s(clock[b])

    return step_of, time_of


def acceleration_funcs(spec: KernelSpec, law: PairLaw, walls_law: WallLaw):
    """(accel, pair_term, external):
    accel(i, X, V, lists, m, walls, stage, t) -> particle i's acceleration: the banded pair
    forces over its full list, the wall contacts (their reactions summed into walls.force row
    ``stage``) and the background drag;
    pair_term(i, j, near, xi, vi, ri, X, V, m) -> the force on i from j (zero beyond the pair's
    range; near: i's seam, law.seam);
    external(i, f, xi, vi, ri, m, walls, stage, t) -> the acceleration from the pair sum f."""
    s, vec = spec.scalar, spec.vec
    Material = material_struct(spec.dtype)
    Walls = walls_struct(spec.dim, spec.dtype)
    Lists = lists_struct()
    damping, drag = spec.damping, spec.drag
    NW, wall_damping = spec.n_walls, spec.wall_damping
    NWL = walls_law.per_particle

    @wp.func
    def pair_term(i: int, j: int, near: int, xi: vec, vi: vec, ri: s, X: wp.array(dtype=vec),
                  V: wp.array(dtype=vec), m: Material) -> vec:
        f = vec()
        d = wp.static(law.separation)(m, near, xi, X[j])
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
            f = fs[0] * n
        return f

    @wp.func
    def pair_force(i: int, xi: vec, vi: vec, ri: s, X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists,
                   m: Material) -> vec:
        f = vec()
        near = wp.static(law.seam)(m, xi)
        q0 = lists.start[i]
        for q in range(q0, q0 + lists.count[i]):
            f = f + pair_term(i, lists.nbr[q], near, xi, vi, ri, X, V, m)
        return f

    @wp.func
    def external(i: int, f0: vec, xi: vec, vi: vec, ri: s, m: Material, walls: Walls, stage: int, t: s) -> vec:
        f = f0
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
        if wp.static(drag and spec.bodies):
            a = a - m.body_drag[m.body[i]] * vi
        elif wp.static(drag):
            a = a - m.drag * vi
        return a

    @wp.func
    def accel(i: int, X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
              stage: int, t: s) -> vec:
        xi = X[i]
        vi = V[i]
        ri = m.radius[i]
        return external(i, pair_force(i, xi, vi, ri, X, V, lists, m), xi, vi, ri, m, walls, stage, t)

    return accel, pair_term, external


def rk2_kernels(spec: KernelSpec, accel, kernel):
    """(stage1, stage2, advance_clock): g1 = F(z), z1 = z + dt g1; g2 = F(z1),
    z_new = z + dt/2 (g1 + g2).  The time lives on the device (``clock``, float64) so that
    steps can be captured in a CUDA graph."""
    s, vec = spec.scalar, spec.vec
    Material = material_struct(spec.dtype)
    Walls = walls_struct(spec.dim, spec.dtype)
    Lists = lists_struct()
    step_of, time_of = time_funcs(spec)
    assert N_STAGES == 2

    @kernel
    def rk2_stage1(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
                   clock: wp.array(dtype=wp.float64), dt_all: s,
                   X1: wp.array(dtype=vec), V1: wp.array(dtype=vec), A1: wp.array(dtype=vec)):
        i = wp.tid()
        t = time_of(m, i, clock)
        dt = step_of(m, i, dt_all)
        a = accel(i, X, V, lists, m, walls, 0, t)
        A1[i] = a
        X1[i] = X[i] + dt * V[i]
        V1[i] = V[i] + dt * a

    @kernel
    def rk2_stage2(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
                   clock: wp.array(dtype=wp.float64), dt_all: s,
                   X1: wp.array(dtype=vec), V1: wp.array(dtype=vec), A1: wp.array(dtype=vec)):
        # reads only X1, V1 of neighbours, so the in-place update of X, V (own index only)
        # is race-free
        i = wp.tid()
        t = time_of(m, i, clock)
        dt = step_of(m, i, dt_all)
        a = accel(i, X1, V1, lists, m, walls, 1, t + dt)
        h = s(0.5) * dt
        X[i] = X[i] + h * (V[i] + V1[i])
        V[i] = V[i] + h * (A1[i] + a)

    return rk2_stage1, rk2_stage2, clock_kernel(spec, kernel)


def clock_kernel(spec: KernelSpec, kernel):
    """advance_clock(clock, dt, body_dt), one thread per clock: clock[0] += dt, or in an
    ensemble each body's clock[b] += body_dt[b] (the host's t += dt, the same float64
    addition); FIRE's clock adds its step on the device, body_dt[0]."""
    bodies = spec.bodies or spec.integrator.device_step

    @kernel
    def advance_clock(clock: wp.array(dtype=wp.float64), dt: wp.float64, body_dt: wp.array(dtype=wp.float64)):
        b = wp.tid()
        h = dt
        if wp.static(bodies):
            h = body_dt[b]
        clock[b] = clock[b] + h

    return advance_clock


def vv_kernels(spec: KernelSpec, accel, kernel):
    """(vv_drift, vv_kick, force_eval): velocity Verlet, one force evaluation a step, the
    dashpots seeing the half-step velocity (as LAMMPS's velocity Verlet does):
        v' = v + dt/2 a,   x <- x + dt v',   a <- a(x, v'; t + dt),   v <- v' + dt/2 a.
    ``A`` holds each particle's acceleration from step to step (``force_eval`` primes it)."""
    s, vec = spec.scalar, spec.vec
    Material = material_struct(spec.dtype)
    Walls = walls_struct(spec.dim, spec.dtype)
    Lists = lists_struct()
    step_of, time_of = time_funcs(spec)

    vv_drift = drift_kernel(spec, kernel)

    @kernel
    def vv_kick(X: wp.array(dtype=vec), V1: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
                clock: wp.array(dtype=wp.float64), dt_all: s, V: wp.array(dtype=vec), A: wp.array(dtype=vec)):
        # reads the half-step velocities V1 of neighbours, writes V and A of its own only
        i = wp.tid()
        t = time_of(m, i, clock)
        dt = step_of(m, i, dt_all)
        a = accel(i, X, V1, lists, m, walls, 0, t + dt)
        A[i] = a
        V[i] = V1[i] + s(0.5) * dt * a

    @kernel
    def force_eval(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
                   clock: wp.array(dtype=wp.float64), A: wp.array(dtype=vec)):
        i = wp.tid()
        A[i] = accel(i, X, V, lists, m, walls, 0, time_of(m, i, clock))

    return vv_drift, vv_kick, force_eval


def drift_kernel(spec: KernelSpec, kernel):
    """velocity Verlet's first half: v' = v + dt/2 a (into V1), x <- x + dt v'."""
    s, vec = spec.scalar, spec.vec
    Material = material_struct(spec.dtype)
    step_of = time_funcs(spec)[0]

    @kernel
    def vv_drift(X: wp.array(dtype=vec), V: wp.array(dtype=vec), A: wp.array(dtype=vec), m: Material, dt_all: s,
                 V1: wp.array(dtype=vec)):
        i = wp.tid()
        dt = step_of(m, i, dt_all)
        vh = V[i] + s(0.5) * dt * A[i]
        V1[i] = vh
        X[i] = X[i] + dt * vh

    return vv_drift
