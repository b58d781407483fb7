"""Each pair evaluated once a force evaluation: the band chain of pair (i, j), i < j, written
to a pair buffer, then gathered per particle in the order of its full list.

The half list holds each particle's neighbours j > i (CSR, ``half``); ``slots[q]`` maps
entry q of the full list (particle i, neighbour j) to its pair: +(h + 1) when the pair is
i's own (j > i), -(h + 1) when it is j's (its force on i is minus the buffer's).  The sums
run in the full list's order with no atomics, so they are reproducible run to run, and a
pair's two forces are exactly opposite (the buffer holds one value).
"""
import warp as wp

from .integrate import time_funcs
from .spec import KernelSpec, lists_struct, material_struct, walls_struct


def half_list_kernels(kernel) -> dict:
    Lists = lists_struct()

    @kernel
    def half_counts(lists: Lists, half_count: wp.array(dtype=wp.int32)):
        i = wp.tid()
        c = int(0)
        q0 = lists.start[i]
        for q in range(q0, q0 + lists.count[i]):
            if lists.nbr[q] > i:
                c += 1
        half_count[i] = c

    @kernel
    def half_fill(lists: Lists, half: Lists, slots: wp.array(dtype=wp.int32)):
        """half.nbr and every full-list entry's slot (half.start from the scan of the counts)."""
        i = wp.tid()
        own = half.start[i]
        q0 = lists.start[i]
        for q in range(q0, q0 + lists.count[i]):
            j = lists.nbr[q]
            if j > i:
                half.nbr[own] = j
                slots[q] = own + 1
                own += 1
            else:
                # pair (j, i) is j's: its place among j's neighbours above j, in j's order
                h = half.start[j]
                p0 = lists.start[j]
                for p in range(p0, p0 + lists.count[j]):
                    k = lists.nbr[p]
                    if k == i:
                        slots[q] = -(h + 1)
                        break  # i is listed once: the rest of j's list cannot hold it
                    if k > j:
                        h += 1

    return {"half_counts": half_counts, "half_fill": half_fill}


def gather_funcs(spec: KernelSpec, external):
    """accel(i, X, V, lists, slots, P, m, walls, stage, t): particle i's acceleration from
    its pairs' entries in the pair buffer P, gathered in its full list's order."""
    s, vec = spec.scalar, spec.vec
    Material = material_struct(spec.dtype)
    Walls = walls_struct(spec.dim, spec.dtype)
    Lists = lists_struct()

    @wp.func
    def gathered(i: int, lists: Lists, slots: wp.array(dtype=wp.int32), P: wp.array(dtype=vec)) -> vec:
        f = vec()
        q0 = lists.start[i]
        for q in range(q0, q0 + lists.count[i]):
            h = slots[q]
            if h > 0:
                f = f + P[h - 1]
            else:
                f = f - P[-h - 1]
        return f

    @wp.func
    def accel(i: int, X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, slots: wp.array(dtype=wp.int32),
              P: wp.array(dtype=vec), m: Material, walls: Walls, stage: int, t: s) -> vec:
        xi = X[i]
        vi = V[i]
        return external(i, gathered(i, lists, slots, P), xi, vi, m.radius[i], m, walls, stage, t)

    return accel


def pair_once_kernels(spec: KernelSpec, law, pair_term, external, kernel) -> dict:
    """(pair_forces, gather_stage1, gather_stage2, gather_kick, gather_accel): the pair pass
    and the per-particle passes of RK2's two stages, velocity Verlet's kick and a plain
    force evaluation (their updates as in ``integrate.rk2_kernels`` / ``vv_kernels``)."""
    s, vec = spec.scalar, spec.vec
    Material = material_struct(spec.dtype)
    Walls = walls_struct(spec.dim, spec.dtype)
    Lists = lists_struct()
    step_of, time_of = time_funcs(spec)

    @kernel
    def pair_forces(X: wp.array(dtype=vec), V: wp.array(dtype=vec), half: Lists, m: Material, lanes: int,
                    P: wp.array(dtype=vec)):
        """Thread (i, lane) writes i's half-list entries lane, lane + lanes, ...: a small
        body's particles spread their pairs over several threads (each entry's value is the
        same whatever the lanes)."""
        i, lane = wp.tid()
        xi = X[i]
        vi = V[i]
        ri = m.radius[i]
        near = wp.static(law.seam)(m, xi)
        q0 = half.start[i]
        for q in range(q0 + lane, q0 + half.count[i], lanes):
            P[q] = pair_term(i, half.nbr[q], near, xi, vi, ri, X, V, m)

    accel = gather_funcs(spec, external)

    @kernel
    def gather_stage1(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, slots: wp.array(dtype=wp.int32),
                      P: wp.array(dtype=vec), m: Material, walls: Walls, clock: wp.array(dtype=wp.float64), dt_all: s,
                      X1: wp.array(dtype=vec), V1: wp.array(dtype=vec), A1: wp.array(dtype=vec)):
        i = wp.tid()
        dt = step_of(m, i, dt_all)
        a = accel(i, X, V, lists, slots, P, m, walls, 0, time_of(m, i, clock))
        A1[i] = a
        X1[i] = X[i] + dt * V[i]
        V1[i] = V[i] + dt * a

    @kernel
    def gather_stage2(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, slots: wp.array(dtype=wp.int32),
                      P: wp.array(dtype=vec), m: Material, walls: Walls, clock: wp.array(dtype=wp.float64), dt_all: s,
                      X1: wp.array(dtype=vec), V1: wp.array(dtype=vec), A1: wp.array(dtype=vec)):
        i = wp.tid()
        dt = step_of(m, i, dt_all)
        a = accel(i, X1, V1, lists, slots, P, m, walls, 1, time_of(m, i, clock) + dt)
        h = s(0.5) * dt
        X[i] = X[i] + h * (V[i] + V1[i])
        V[i] = V[i] + h * (A1[i] + a)

    @kernel
    def gather_kick(X: wp.array(dtype=vec), V1: wp.array(dtype=vec), lists: Lists, slots: wp.array(dtype=wp.int32),
                    P: wp.array(dtype=vec), m: Material, walls: Walls, clock: wp.array(dtype=wp.float64), dt_all: s,
                    V: wp.array(dtype=vec), A: wp.array(dtype=vec)):
        i = wp.tid()
        dt = step_of(m, i, dt_all)
        a = accel(i, X, V1, lists, slots, P, m, walls, 0, time_of(m, i, clock) + dt)
        A[i] = a
        V[i] = V1[i] + s(0.5) * dt * a

    @kernel
    def gather_accel(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, slots: wp.array(dtype=wp.int32),
                     P: wp.array(dtype=vec), m: Material, walls: Walls, clock: wp.array(dtype=wp.float64),
                     A: wp.array(dtype=vec)):
        i = wp.tid()
        A[i] = accel(i, X, V, lists, slots, P, m, walls, 0, time_of(m, i, clock))

    return {"pair_forces": pair_forces, "gather_stage1": gather_stage1, "gather_stage2": gather_stage2,
            "gather_kick": gather_kick, "gather_accel": gather_accel}
