"""The one-at-a-time loop's decisions for a batch's candidates.

``scan_candidates``: one thread walks every candidate in trial order, accepting trial t when
a >= need[t] (a = particles accepted earlier in the batch) and, if an earlier candidate is
near, it clears the earlier accepted ones; it counts rejections (the gaps between candidates
in bulk) exactly as the one-at-a-time loop does, and may stop the fill.  The fast path
(``classify`` .. ``finish``) for a batch that can neither stop the fill nor fill its radius
table: one thread decides only the candidates whose fate depends on others.
"""
import warp as wp

from .fill_stream import NEAR_SLOTS, N_STATE, ST_K, ST_N, ST_REJECTIONS, ST_STOPPED, ST_TRIALS
from .pair import min_image_func


STV = wp.types.vector(N_STATE, wp.int64)  # the fill's state (ST_* slots)


def scan_funcs(dim: int, periodic: bool) -> tuple:
    """(rejections, clears_accepted): the serial scan's two steps, as Warp functions."""
    d = wp.float64
    vec = wp.types.vector(dim, d)
    sep = min_image_func(dim, "float64", (True,) * dim if periodic else ())

    @wp.func
    def rejections(gap: wp.int64, s: STV, max_rej: wp.int64) -> STV:
        """Count ``gap`` rejections; s[ST_STOPPED] becomes 1 if the fill stops among them."""
        out = s
        if gap > wp.int64(0):
            k = s[ST_K]
            if k + gap <= max_rej:
                out[ST_K] = k + gap
                out[ST_REJECTIONS] = s[ST_REJECTIONS] + gap
                out[ST_TRIALS] = s[ST_TRIALS] + gap
            else:
                used = max_rej - k + wp.int64(1)  # the last of these is the rejection that stops the fill
                out[ST_K] = max_rej
                out[ST_REJECTIONS] = s[ST_REJECTIONS] + used
                out[ST_TRIALS] = s[ST_TRIALS] + used
                out[ST_STOPPED] = wp.int64(1)
        return out

    @wp.func
    def clears_accepted(grid: wp.uint64, pt: wp.vec3, query: float, c: int, x: vec, r: d, keep: d,
                        acc: wp.array(dtype=wp.int32), pos: wp.array(dtype=vec), rad: wp.array(dtype=d),
                        L: wp.vec3d) -> bool:
        """Candidate c (at x, radius r) clears every candidate accepted before it in the batch
        (looked up among the candidates on the hash grid: the same float64 test as ``clears``)."""
        ok = bool(True)
        q = wp.hash_grid_query(grid, pt, query)
        j = int(0)
        while wp.hash_grid_query_next(q, j):
            if ok and j < c:
                nj = acc[j]
                if nj >= 0:
                    dv = wp.static(sep)(pos[nj] - x, L)
                    lim = keep * (r + rad[nj])
                    if wp.dot(dv, dv) < lim * lim:
                        ok = bool(False)
        return ok

    return rejections, clears_accepted


def serial_scan_kernels(dim: int, consecutive: bool, kernel, periodic: bool = False) -> dict:
    """The one-at-a-time walk of every candidate of a batch (one that may stop the fill);
    ``periodic``: distances by the minimum image (``L`` the cell's edges)."""
    d = wp.float64
    vec = wp.types.vector(dim, d)
    rejections, clears_accepted = scan_funcs(dim, periodic)

    @kernel
    def scan_candidates(nb: int, ncand: int, cand_list: wp.array(dtype=wp.int32), cx: wp.array(dtype=vec),
                        cpt: wp.array(dtype=wp.vec3), cneed: wp.array(dtype=wp.int32),
                        cpre: wp.array(dtype=wp.int32), near: wp.array(dtype=wp.int32), grid: wp.uint64,
                        query: float, counted_prefix: wp.array(dtype=wp.int32), counted: wp.array(dtype=wp.int32),
                        pos: wp.array(dtype=vec), rad: wp.array(dtype=d), rej_at: wp.array(dtype=wp.int64),
                        acc: wp.array(dtype=wp.int32), keep: d, i0: int, amax: int, max_rej: wp.int64,
                        st: wp.array(dtype=wp.int64), consumed: wp.array(dtype=wp.int32), L: wp.vec3d):
        """One thread walks the candidates in trial order: the one-at-a-time loop's decisions.
        A candidate is accepted when a >= need (a = particles accepted earlier in the batch)
        and, if an earlier candidate is near, it clears the earlier accepted ones."""
        total_counted = counted_prefix[nb - 1] + counted[nb - 1]
        s = STV(st[ST_N], st[ST_K], st[ST_REJECTIONS], st[ST_STOPPED], st[ST_TRIALS])
        prev_counted = int(0)  # counted trials before the current position
        done = int(nb)
        stopped = bool(False)
        for c in range(ncand):
            if not stopped:
                b = cand_list[c]
                pre = cpre[c]
                # every counted trial between the previous candidate and this one is a rejection
                s = rejections(wp.int64(pre - prev_counted), s, max_rej)
                if s[ST_STOPPED] != wp.int64(0):
                    stopped = bool(True)
                    done = b
                if not stopped:
                    n = int(s[ST_N])
                    a = n - i0
                    if a > amax - 1:
                        done = b  # radii beyond this batch's table: finish here, resume at b
                        stopped = bool(True)
                    else:
                        prev_counted = pre + 1
                        x = cx[c]
                        ok = cneed[c] <= a
                        if ok and near[c] != 0:
                            ok = clears_accepted(grid, cpt[c], query, c, x, rad[n], keep, acc, pos, rad, L)
                        if ok:
                            pos[n] = x
                            rej_at[n] = s[ST_REJECTIONS]
                            acc[c] = n
                            s[ST_N] = wp.int64(n + 1)
                            s[ST_TRIALS] = s[ST_TRIALS] + wp.int64(1)
                            if wp.static(consecutive):
                                s[ST_K] = wp.int64(0)
                        else:
                            acc[c] = -1
                            s = rejections(wp.int64(1), s, max_rej)
                            if s[ST_STOPPED] != wp.int64(0):
                                stopped = bool(True)
                                done = b + 1
        if not stopped:
            s = rejections(wp.int64(total_counted - prev_counted), s, max_rej)
            if s[ST_STOPPED] != wp.int64(0):
                done = nb  # stopped inside the tail (exact index not needed)
        for e in range(N_STATE):
            st[e] = s[e]
        consumed[0] = done

    return {"scan_candidates": scan_candidates}


def hard_scan_kernels(dim: int, kernel, periodic: bool = False) -> dict:
    """The fast path of a batch that can neither stop the fill nor fill its radius table
    (ncand <= amax and k + counted trials <= M, checked on the host).  Every candidate with
    need 0 and no near earlier candidate ("sure") is accepted whatever the others do, so
    one thread decides only the rest ("hard": need > 0 or near), in order; a_c, the
    particles accepted before candidate c, is then a prefix sum, and the accepted ones
    are written in parallel.  For any j < c: a_j = (j - hs_j) + hcum[hs_j], hs_j the hard
    candidates before j, hcum[h] the hard ones accepted among the first h."""
    d = wp.float64
    vec = wp.types.vector(dim, d)
    sep = min_image_func(dim, "float64", (True,) * dim if periodic else ())

    @kernel
    def classify(cneed: wp.array(dtype=wp.int32), near: wp.array(dtype=wp.int32), hard: wp.array(dtype=wp.int32)):
        c = wp.tid()
        hard[c] = 0
        if cneed[c] != 0 or near[c] != 0:
            hard[c] = 1

    @wp.func
    def hard_conflict(j: int, D2: d, r: d, hard: wp.array(dtype=wp.int32), hard_slot: wp.array(dtype=wp.int32),
                      hres: wp.array(dtype=wp.int32), hcum: wp.array(dtype=wp.int32), rad: wp.array(dtype=d),
                      keep: d, i0: int) -> bool:
        """Earlier candidate j, at squared distance D2, is accepted and overlaps a trial of
        radius r beyond O_max (j's radius from its place among the accepted: a_j)."""
        hs = hard_slot[j]
        taken = bool(True)
        if hard[j] != 0:
            taken = hres[hs] != 0
        out = bool(False)
        if taken:
            lim = keep * (r + rad[i0 + j - hs + hcum[hs]])
            out = D2 < lim * lim
        return out

    @kernel
    def scan_hard(ncand: int, hard: wp.array(dtype=wp.int32), hard_slot: wp.array(dtype=wp.int32),
                  hard_list: wp.array(dtype=wp.int32), cx: wp.array(dtype=vec), cpt: wp.array(dtype=wp.vec3),
                  cneed: wp.array(dtype=wp.int32), near: wp.array(dtype=wp.int32), grid: wp.uint64, query: float,
                  nlist: wp.array(dtype=wp.int32), nd2: wp.array(dtype=d), ncount: wp.array(dtype=wp.int32),
                  rad: wp.array(dtype=d), keep: d, i0: int, hres: wp.array(dtype=wp.int32),
                  hcum: wp.array(dtype=wp.int32), L: wp.vec3d):
        nhard = hard_slot[ncand - 1] + hard[ncand - 1]
        hacc = int(0)
        for h in range(nhard):
            c = hard_list[h]
            hcum[h] = hacc
            a = c - h + hacc
            ok = cneed[c] <= a
            if ok and near[c] != 0:
                x = cx[c]
                r = rad[i0 + a]
                cnt = ncount[c]
                if cnt <= NEAR_SLOTS:
                    # the earlier candidates within reach, listed by near_candidates
                    for s_ in range(cnt):
                        if ok and hard_conflict(nlist[c * NEAR_SLOTS + s_], nd2[c * NEAR_SLOTS + s_], r, hard,
                                                hard_slot, hres, hcum, rad, keep, i0):
                            ok = bool(False)
                else:
                    q = wp.hash_grid_query(grid, cpt[c], query)
                    j = int(0)
                    while wp.hash_grid_query_next(q, j):
                        if ok and j < c:
                            dv = wp.static(sep)(cx[j] - x, L)
                            if hard_conflict(j, wp.dot(dv, dv), r, hard, hard_slot, hres, hcum, rad, keep, i0):
                                ok = bool(False)
            hres[h] = 0
            if ok:
                hres[h] = 1
                hacc += 1
        hcum[nhard] = hacc

    return {"classify": classify, "scan_hard": scan_hard}


def commit_kernels(dim: int, consecutive: bool, kernel) -> dict:
    """The fast path's decisions written in parallel: the accepted candidates placed, the
    state advanced by the whole batch."""
    d = wp.float64
    vec = wp.types.vector(dim, d)

    @kernel
    def accept_flags(hard: wp.array(dtype=wp.int32), hard_slot: wp.array(dtype=wp.int32),
                     hres: wp.array(dtype=wp.int32), flag: wp.array(dtype=wp.int32)):
        c = wp.tid()
        flag[c] = 1
        if hard[c] != 0:
            flag[c] = hres[hard_slot[c]]

    @kernel
    def commit(flag: wp.array(dtype=wp.int32), before: wp.array(dtype=wp.int32), cx: wp.array(dtype=vec),
               cpre: wp.array(dtype=wp.int32), i0: int, st: wp.array(dtype=wp.int64), pos: wp.array(dtype=vec),
               rej_at: wp.array(dtype=wp.int64)):
        c = wp.tid()
        if flag[c] != 0:
            a = before[c]
            pos[i0 + a] = cx[c]
            # rejections so far: every counted trial before this one that was not accepted
            rej_at[i0 + a] = st[ST_REJECTIONS] + wp.int64(cpre[c] - a)

    @kernel
    def finish(ncand: int, nb: int, flag: wp.array(dtype=wp.int32), before: wp.array(dtype=wp.int32),
               cpre: wp.array(dtype=wp.int32), counted_prefix: wp.array(dtype=wp.int32),
               counted: wp.array(dtype=wp.int32), st: wp.array(dtype=wp.int64), consumed: wp.array(dtype=wp.int32)):
        total_counted = counted_prefix[nb - 1] + counted[nb - 1]
        acc = int(0)
        last = int(-1)  # the last accepted candidate
        if ncand > 0:
            acc = before[ncand - 1] + flag[ncand - 1]
            c = ncand - 1
            while c >= 0 and last < 0:
                if flag[c] != 0:
                    last = c
                c -= 1
        rej = wp.int64(total_counted - acc)
        st[ST_N] = st[ST_N] + wp.int64(acc)
        st[ST_REJECTIONS] = st[ST_REJECTIONS] + rej
        st[ST_TRIALS] = st[ST_TRIALS] + wp.int64(total_counted)
        if wp.static(consecutive):
            if last >= 0:
                st[ST_K] = wp.int64(total_counted - (cpre[last] + 1))
            else:
                st[ST_K] = st[ST_K] + wp.int64(total_counted)
        else:
            st[ST_K] = st[ST_K] + rej
        consumed[0] = nb

    return {"accept_flags": accept_flags, "commit": commit, "finish": finish}
