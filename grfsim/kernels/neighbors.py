"""Neighbour lists from a ``wp.HashGrid``, the cell sort of the state, and the motion maxima
the skin rule reads (SPEC section 3)."""
import warp as wp

from .pair import PairLaw
from .spec import (MAX_ACCELERATION, MAX_DISPLACEMENT, MAX_SLOTS, MAX_SPEED, MAX_STEP, KernelSpec, lists_struct,
                   material_struct)


def list_funcs(spec: KernelSpec, law: PairLaw):
    """(pair_reach(m, i, j, skin): the pair's range plus the skin; same_body(m, i, j): False
    for two bodies of an ensemble)."""
    s = spec.scalar
    Material = material_struct(spec.dtype)

    @wp.func
    def pair_reach(m: Material, i: int, j: int, skin: s) -> s:
        rs = m.radius[i] + m.radius[j]
        Rs = wp.static(law.attraction_sum)(m, i, j, rs)
        beta = wp.static(law.beta)(m.beta, m.beta0, i, j)
        return wp.static(law.range)(rs, Rs, beta) + skin

    @wp.func
    def same_body(m: Material, i: int, j: int) -> bool:
        """In an ensemble the bodies may overlap in space: no pair is listed across two."""
        same = True
        if wp.static(spec.bodies):
            same = m.body[i] == m.body[j]
        return same

    return pair_reach, same_body


def neighbor_kernels(spec: KernelSpec, law: PairLaw, kernel) -> dict:
    s, vec, dim = spec.scalar, spec.vec, spec.dim
    Material = material_struct(spec.dtype)
    Lists = lists_struct()

    pair_reach, same_body = list_funcs(spec, law)

    @kernel
    def to_grid_points(X: wp.array(dtype=vec), out: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        x = X[i]
        p = wp.vec3(float(x[0]), float(x[1]), 0.0)
        if wp.static(dim == 3):
            p = wp.vec3(float(x[0]), float(x[1]), float(x[2]))
        out[i] = p

    @kernel
    def count_neighbours(grid: wp.uint64, G: wp.array(dtype=wp.vec3), X: wp.array(dtype=vec), m: Material,
                         query_radius: float, skin: s, counts: wp.array(dtype=wp.int32)):
        i = wp.tid()
        xi = X[i]
        c = int(0)
        near = wp.static(law.seam)(m, xi)
        query = wp.hash_grid_query(grid, G[i], query_radius)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if j != i and same_body(m, i, j):
                if wp.length(wp.static(law.separation)(m, near, xi, X[j])) < pair_reach(m, i, j, skin):
                    c += 1
        counts[i] = c

    @kernel
    def fill_neighbours(grid: wp.uint64, G: wp.array(dtype=wp.vec3), X: wp.array(dtype=vec), m: Material,
                        query_radius: float, skin: s, lists: Lists, rooms: wp.array(dtype=wp.int32),
                        only: wp.array(dtype=wp.int32), use_only: int,
                        overflow: wp.array(dtype=wp.int32), coincident: wp.array(dtype=wp.int32)):
        """Particle i's neighbours into its room start[i] .. start[i] + rooms[i], in query
        order; count[i] = how many there are (the kernels read that many).  overflow[0] = 1 if
        a particle had too little room (its count is then still its full count);
        coincident[0] = i + 1 for a centre on another's.  use_only: only particles with
        only[i] != 0 (the overflowed ones, moved to new room)."""
        i = wp.tid()
        if use_only != 0:
            if only[i] == 0:
                return
        xi = X[i]
        q0 = lists.start[i]
        room = rooms[i]
        c = int(0)
        near = wp.static(law.seam)(m, xi)
        query = wp.hash_grid_query(grid, G[i], query_radius)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if j != i and same_body(m, i, j):
                D = wp.length(wp.static(law.separation)(m, near, xi, X[j]))
                if D < pair_reach(m, i, j, skin):
                    if c < room:
                        lists.nbr[q0 + c] = j
                    c += 1
                    if D <= s(1.0e-6) * (m.radius[i] + m.radius[j]):
                        coincident[0] = i + 1
        lists.count[i] = c
        if c > room:
            overflow[0] = 1

    out = {"to_grid_points": to_grid_points, "count_neighbours": count_neighbours, "fill_neighbours": fill_neighbours}
    if any(spec.periodic):
        out["wrap_to_grid"] = wrap_kernel(spec, kernel)
    return out


def wrap_kernel(spec: KernelSpec, kernel):
    """wrap_to_grid(X, image, lo, L, scale, out): positions moved into the periodic cell
    (x -= k L, image += k, k = floor((x - lo) / L), on each periodic axis) and the hash
    grid's points, the periodic axes mapped onto the grid's wrap: p = (x - lo) * scale with
    dims * cell width = L * scale, so the grid's cells tile the cell exactly."""
    s, vec, dim = spec.scalar, spec.vec, spec.dim
    ivec = wp.types.vector(dim, wp.int32)
    flags = tuple(spec.periodic) + (False,) * 3

    @kernel
    def wrap_to_grid(X: wp.array(dtype=vec), image: wp.array(dtype=ivec), lo: vec, L: vec, scale: wp.vec3,
                     out: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        x = X[i]
        im = image[i]
        p = wp.vec3(0.0, 0.0, 0.0)
        for a in range(wp.static(dim)):
            p[a] = float(x[a])
        if wp.static(flags[0]):
            k = wp.floor((x[0] - lo[0]) / L[0])
            x[0] = x[0] - k * L[0]
            im[0] = im[0] + int(k)
            p[0] = float((x[0] - lo[0]) * s(scale[0]))
        if wp.static(flags[1]):
            k = wp.floor((x[1] - lo[1]) / L[1])
            x[1] = x[1] - k * L[1]
            im[1] = im[1] + int(k)
            p[1] = float((x[1] - lo[1]) * s(scale[1]))
        if wp.static(dim == 3 and flags[2]):
            k = wp.floor((x[2] - lo[2]) / L[2])
            x[2] = x[2] - k * L[2]
            im[2] = im[2] + int(k)
            p[2] = float((x[2] - lo[2]) * s(scale[2]))
        X[i] = x
        image[i] = im
        out[i] = p

    return wrap_to_grid


def order_kernels(spec: KernelSpec, kernel) -> dict:
    """The lists' room from the last counts, the motion maxima of the skin rule, and the
    grid's cell order."""
    s, vec = spec.scalar, spec.vec

    @kernel
    def room_from_counts(counts: wp.array(dtype=wp.int32), room: wp.array(dtype=wp.int32)):
        i = wp.tid()
        c = counts[i]
        room[i] = c + c / 8 + 2  # 12% and two more than last time

    @kernel
    def overflowed(counts: wp.array(dtype=wp.int32), rooms: wp.array(dtype=wp.int32),
                   flags: wp.array(dtype=wp.int32), extra: wp.array(dtype=wp.int32)):
        """flags[i] = 1 where particle i's neighbours outgrew its room; extra[i]: the room it
        needs then (its full count), else 0."""
        i = wp.tid()
        flags[i] = 0
        extra[i] = 0
        if counts[i] > rooms[i]:
            flags[i] = 1
            extra[i] = counts[i]

    @kernel
    def relocate(flags: wp.array(dtype=wp.int32), extra: wp.array(dtype=wp.int32), offset: wp.array(dtype=wp.int32),
                 base: int, start: wp.array(dtype=wp.int32), rooms: wp.array(dtype=wp.int32)):
        """An overflowed particle's new room: its full count, past the lists' end."""
        i = wp.tid()
        if flags[i] != 0:
            start[i] = base + offset[i]
            rooms[i] = extra[i]

    @kernel
    def motion_maxima(X: wp.array(dtype=vec), X0: wp.array(dtype=vec), V: wp.array(dtype=vec),
                      A: wp.array(dtype=vec), body_dt: wp.array(dtype=wp.float64), out: wp.array(dtype=s, ndim=2)):
        i = wp.tid()
        slot = i % wp.static(MAX_SLOTS)
        if i == 0:
            out[wp.static(MAX_STEP), 0] = s(body_dt[0])
        wp.atomic_max(out, wp.static(MAX_DISPLACEMENT), slot, wp.length_sq(X[i] - X0[i]))
        wp.atomic_max(out, wp.static(MAX_SPEED), slot, wp.length_sq(V[i]))
        wp.atomic_max(out, wp.static(MAX_ACCELERATION), slot, wp.length_sq(A[i]))

    @kernel
    def cell_order(grid: wp.uint64, perm: wp.array(dtype=wp.int32)):
        i = wp.tid()
        perm[i] = wp.hash_grid_point_id(grid, i)

    return {"room_from_counts": room_from_counts, "overflowed": overflowed, "relocate": relocate,
            "motion_maxima": motion_maxima, "cell_order": cell_order}


def permute_kernels(spec: KernelSpec, kernel) -> dict:
    """Gathers into cell order (dst[i] = src[perm[i]]) and the scatter back."""
    s, vec = spec.scalar, spec.vec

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

    out = {"gather_vec": gather_vec, "scatter_vec": scatter_vec, "gather_scalar": gather_scalar,
           "gather_int": gather_int}
    if any(spec.periodic):
        ivec = wp.types.vector(spec.dim, wp.int32)

        @kernel
        def gather_ivec(src: wp.array(dtype=ivec), perm: wp.array(dtype=wp.int32), dst: wp.array(dtype=ivec)):
            i = wp.tid()
            dst[i] = src[perm[i]]

        out["gather_ivec"] = gather_ivec
    return out
