"""The fill's cell lists: the cells of a grid no smaller than the largest interaction
distance, a list per cell running newest first, the overlap test against them, and the
parallel insertion of a batch's new particles."""
import warp as wp

from .pair import min_image_func


def cell_funcs(dim: int, periodic: bool = False):
    """(cell_of, cell_index, clears) for one dimension.  ``periodic``: the grid tiles a
    periodic cell (glo its corner, dims[a] cells of at least the interaction distance along
    axis a, the last one wider), neighbour cells wrap and distances take the minimum image
    (``L``: the cell's edge lengths; unused in free space)."""
    d = wp.float64
    vec = wp.types.vector(dim, d)
    sep = min_image_func(dim, "float64", (True,) * dim if periodic else ())

    @wp.func
    def cell_of(x: vec, glo: vec, inv_h: d, dims: wp.vec3i) -> wp.vec3i:
        # the cell only has to be the same for a particle and for a trial at its position
        # (cells are wider than any interaction distance), so a multiply does, not a divide
        c = wp.vec3i(0, 0, 0)
        for a in range(wp.static(dim)):
            ia = int((x[a] - glo[a]) * inv_h)
            c[a] = wp.clamp(ia, 0, dims[a] - 1)
        return c

    @wp.func
    def wrap_cell(c: int, n: int) -> int:
        out = c
        if c < 0:
            out = c + n
        elif c >= n:
            out = c - n
        return out

    @wp.func
    def cell_index(c: wp.vec3i, dims: wp.vec3i) -> int:
        return (c[2] * dims[1] + c[1]) * dims[0] + c[0]

    @wp.func
    def clears(x: vec, r: d, j_from: int, glo: vec, h: d, dims: wp.vec3i, head: wp.array(dtype=wp.int32),
               nxt: wp.array(dtype=wp.int32), pos: wp.array(dtype=vec), rad: wp.array(dtype=d), keep: d,
               r_lo: d, L: wp.vec3d) -> bool:
        """True if no particle j >= j_from overlaps x (radius r) beyond O_max:
        D^2 >= ((1 - O_max)(r + r_j))^2 for all j (keep = 1 - O_max).  r_lo <= every r_j
        visited: a pair closer than (1 - O_max)(r + r_lo) conflicts without loading r_j (a
        cache miss on a large body), and exactly so, since rounding is monotone."""
        c = cell_of(x, glo, h, dims)
        lo = keep * (r + r_lo)
        lo2 = lo * lo
        ok = bool(True)
        zr = int(0)
        if wp.static(dim == 3):
            zr = 1
        # visit the trial's own cell first (offsets 0, 1, -1): most conflicts are found there
        for iz in range(2 * zr + 1):
            for iy in range(3):
                for ix in range(3):
                    cx = c[0] + ix - 3 * (ix // 2)
                    cy = c[1] + iy - 3 * (iy // 2)
                    cz = c[2] + iz - 3 * (iz // 2)
                    if wp.static(periodic):
                        # wrap (offsets are -1, 0, 1); an axis of fewer than 3 cells visits each once
                        live = ix < dims[0] and iy < dims[1] and iz < dims[2]
                        cx = wrap_cell(cx, dims[0])
                        cy = wrap_cell(cy, dims[1])
                        cz = wrap_cell(cz, dims[2])
                    else:
                        live = cx >= 0 and cy >= 0 and cz >= 0 and cx < dims[0] and cy < dims[1] and cz < dims[2]
                    if ok and live:
                        # a cell's list runs newest first: stop at the first particle before j_from
                        j = head[cell_index(wp.vec3i(cx, cy, cz), dims)]
                        while j >= j_from:
                            dv = wp.static(sep)(pos[j] - x, L)
                            D2 = wp.dot(dv, dv)
                            hit = D2 < lo2
                            if not hit:
                                lim = keep * (r + rad[j])
                                hit = D2 < lim * lim
                            if hit:
                                ok = bool(False)
                                j = -1
                            else:
                                j = nxt[j]
        return ok

    return cell_of, cell_index, clears


def insertion_kernels(dim: int, kernel, cell_of, cell_index) -> dict:
    """The batch's new particles into the cell lists, in parallel.  Lists must run newest
    first (``clears`` stops at the first particle before j_from): sort the new particles by
    cell (a stable sort keeps index order inside a cell) and chain each to the one before it
    in its cell, the oldest to the cell's old head."""
    d = wp.float64
    vec = wp.types.vector(dim, d)

    @kernel
    def new_cells(pos: wp.array(dtype=vec), i0: int, glo: vec, h: d, dims: wp.vec3i, keys: wp.array(dtype=wp.int32),
                  vals: wp.array(dtype=wp.int32)):
        i = wp.tid()
        keys[i] = cell_index(cell_of(pos[i0 + i], glo, h, dims), dims)
        vals[i] = i0 + i

    @kernel
    def link_next(keys: wp.array(dtype=wp.int32), vals: wp.array(dtype=wp.int32), head: wp.array(dtype=wp.int32),
                  nxt: wp.array(dtype=wp.int32)):
        i = wp.tid()
        ci = keys[i]
        if i > 0 and keys[i - 1] == ci:
            nxt[vals[i]] = vals[i - 1]
        else:
            nxt[vals[i]] = head[ci]

    @kernel
    def link_head(keys: wp.array(dtype=wp.int32), vals: wp.array(dtype=wp.int32), m: int,
                  head: wp.array(dtype=wp.int32)):
        i = wp.tid()
        ci = keys[i]
        if i == m - 1 or keys[i + 1] != ci:
            head[ci] = vals[i]

    return {"new_cells": new_cells, "link_next": link_next, "link_head": link_head}
