"""A batch of trials, in parallel: each evaluated against the particles placed before the
batch, the few candidates gathered in order, and those near an earlier candidate marked."""
import warp as wp

from .fill_stream import BIG, NEAR_SLOTS
from .pair import min_image_func


def trial_kernels(dim: int, sampling_region: bool, kernel, trial_point, inside, cell_of, cell_index,
                  clears) -> dict:
    d = wp.float64
    vec = wp.types.vector(dim, d)

    @kernel
    def evaluate_trials(key: wp.uint64, t0: wp.int64, lo: vec, w: vec, q: wp.array(dtype=d), nq: int,
                        glo: vec, h: d, dims: wp.vec3i, head: wp.array(dtype=wp.int32),
                        nxt: wp.array(dtype=wp.int32), pos: wp.array(dtype=vec), rad: wp.array(dtype=d),
                        keep: d, i0: int, amax: int,
                        need: wp.array(dtype=wp.int32), cand: wp.array(dtype=wp.int32),
                        counted: wp.array(dtype=wp.int32), order: wp.array(dtype=wp.int32), use_order: int,
                        L: wp.vec3d):
        """need[b]: the smallest number a of particles accepted earlier in the batch such that
        trial b, carrying radius r[i0 + a], overlaps no particle placed before the batch by
        more than O_max (radii only shrink, so the test is monotone in a; BIG: none within
        the batch's accept cap); cand[b] = need[b] <= amax; counted[b]: b is a trial (with
        region sampling, draws outside the region are not).  ``L``: a periodic cell's edges."""
        # trials are independent here, so any order gives the same need[]; on the CPU the
        # order of their cells (``order``, from trial_cells) keeps the lists in cache
        b = wp.tid()
        if use_order != 0:
            b = order[b]
        x = trial_point(key, t0 + wp.int64(b), lo, w)
        nd = int(BIG)
        inr = inside(x, q, nq)
        if inr:
            # every particle in the lists (0 .. i0-1) is at least as large as the last one
            r_lo = rad[wp.max(i0 - 1, 0)]
            # fails even with the smallest radius this batch can give it: never accepted here
            if clears(x, rad[i0 + amax], 0, glo, h, dims, head, nxt, pos, rad, keep, r_lo, L):
                if clears(x, rad[i0], 0, glo, h, dims, head, nxt, pos, rad, keep, r_lo, L):
                    nd = 0
                else:
                    lo_a = int(0)  # fails at lo_a, passes at hi_a
                    hi_a = amax
                    while hi_a - lo_a > 1:
                        mid = (lo_a + hi_a) // 2
                        if clears(x, rad[i0 + mid], 0, glo, h, dims, head, nxt, pos, rad, keep, r_lo, L):
                            hi_a = mid
                        else:
                            lo_a = mid
                    nd = hi_a
        need[b] = nd
        cand[b] = 0
        if nd <= amax:
            cand[b] = 1
        counted[b] = 1
        if wp.static(sampling_region):
            if not inr:
                counted[b] = 0  # draws outside the region are not trials

    @kernel
    def trial_cells(key: wp.uint64, t0: wp.int64, lo: vec, w: vec, glo: vec, h: d, dims: wp.vec3i,
                    keys: wp.array(dtype=wp.int32), vals: wp.array(dtype=wp.int32)):
        """Each trial's cell, to evaluate the batch in cell order."""
        b = wp.tid()
        keys[b] = cell_index(cell_of(trial_point(key, t0 + wp.int64(b), lo, w), glo, h, dims), dims)
        vals[b] = b

    return {"evaluate_trials": evaluate_trials, "trial_cells": trial_cells}


def candidate_kernels(dim: int, kernel, trial_point, periodic: bool = False) -> dict:
    """The batch's candidates laid out in trial order, and the near ones marked.  In a
    periodic cell the candidates' grid points are (x - lo) * gscale (the cell mapped onto the
    grid's wrap, gscale <= 1 per axis) and distances take the minimum image."""
    d = wp.float64
    vec = wp.types.vector(dim, d)
    sep = min_image_func(dim, "float64", (True,) * dim if periodic else ())

    @kernel
    def compact(flag: wp.array(dtype=wp.int32), slot: wp.array(dtype=wp.int32), out: wp.array(dtype=wp.int32)):
        b = wp.tid()
        if flag[b] == 1:
            out[slot[b]] = b

    @kernel
    def gather_candidates(key: wp.uint64, t0: wp.int64, lo: vec, w: vec, cand_list: wp.array(dtype=wp.int32),
                          need: wp.array(dtype=wp.int32), counted_prefix: wp.array(dtype=wp.int32),
                          cx: wp.array(dtype=vec), cpt: wp.array(dtype=wp.vec3), cneed: wp.array(dtype=wp.int32),
                          cpre: wp.array(dtype=wp.int32), near: wp.array(dtype=wp.int32), gscale: wp.vec3d):
        """Lay the candidates out contiguously (point, float32 grid point, need, counted
        trials before it) so that the serial scan reads them in order."""
        c = wp.tid()
        b = cand_list[c]
        x = trial_point(key, t0 + wp.int64(b), lo, w)
        cx[c] = x
        p = wp.vec3(0.0, 0.0, 0.0)
        for a in range(wp.static(dim)):
            if wp.static(periodic):
                p[a] = float((x[a] - lo[a]) * gscale[a])
            else:
                p[a] = float(x[a])
        cpt[c] = p
        cneed[c] = need[b]
        cpre[c] = counted_prefix[b]
        near[c] = 0

    @kernel
    def near_candidates(grid: wp.uint64, cx: wp.array(dtype=vec), cpt: wp.array(dtype=wp.vec3), query: float,
                        lim: d, near: wp.array(dtype=wp.int32), nlist: wp.array(dtype=wp.int32),
                        nd2: wp.array(dtype=d), ncount: wp.array(dtype=wp.int32), L: wp.vec3d):
        """near[c] = 1 if an earlier candidate of the batch lies within lim (float64) of
        candidate c: lim = (1 - O_max) * 2 * r_i0 bounds every in-batch overlap distance, so a
        candidate with near = 0 clears the batch's accepted particles without looking.  The
        first NEAR_SLOTS such candidates and their squared distances go to nlist / nd2
        (ncount[c] of them in all), so that the serial scan need not query the grid again."""
        c = wp.tid()
        x = cx[c]
        found = int(0)
        q = wp.hash_grid_query(grid, cpt[c], query)
        j = int(0)
        while wp.hash_grid_query_next(q, j):
            if j < c:
                dv = wp.static(sep)(cx[j] - x, L)
                D2 = wp.dot(dv, dv)
                if D2 < lim * lim:
                    if found < NEAR_SLOTS:
                        nlist[c * NEAR_SLOTS + found] = j
                        nd2[c * NEAR_SLOTS + found] = D2
                    found += 1
        near[c] = 0
        if found > 0:
            near[c] = 1
        ncount[c] = found

    return {"compact": compact, "gather_candidates": gather_candidates, "near_candidates": near_candidates}
