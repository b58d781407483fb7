"""Kernels of the graduated random fill (SPEC section 4), exact and device-independent.

Trial t takes its coordinates from a counter-based stream keyed by (seed, t): splitmix64
of (splitmix64(seed) + t * dim + axis), 53 bits -> u in [0, 1), x = lo + u * (hi - lo).
All fill arithmetic is float64 in a module compiled with ``fuse_fp = False`` (no FMA
contraction), so CPU, CUDA and numpy evaluate every test with the same IEEE operations.

A batch of B consecutive trials is evaluated in parallel against the particles placed
before the batch (``evaluate_trials``): for each trial, ``need`` is the smallest number a of
particles accepted earlier in the batch such that the trial, carrying radius r[i0 + a],
overlaps no earlier particle by more than O_max (radii only shrink, so the test is
monotone in a).  The few candidate trials are gathered in order and those with an earlier
candidate close enough to overlap are marked, in parallel (``near_candidates``, a hash grid
of the candidates).  One thread (``scan_candidates``) then walks the candidates in order,
accepting trial t when a >= need[t] and, if marked, it clears the batch's accepted
particles, and counts rejections (the gaps between candidates in bulk) exactly as the
one-at-a-time loop does.  The accepted particles then enter the cell lists in parallel.
"""
import functools

import warp as wp

wp.config.log_level = 30

BIG = 1 << 30
NEAR_SLOTS = 4  # earlier near candidates listed per candidate (more: the serial scan queries the grid)
_OPTS = {"fuse_fp": False, "enable_backward": False}


def _module(name: str) -> str:
    """A named Warp module compiled without FMA contraction (exact, device-independent)."""
    wp.get_module(name).options.update(_OPTS)
    return name


@wp.func
def splitmix64(x: wp.uint64) -> wp.uint64:
    z = x + wp.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> wp.uint64(30))) * wp.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> wp.uint64(27))) * wp.uint64(0x94D049BB133111EB)
    return z ^ (z >> wp.uint64(31))


@functools.lru_cache(maxsize=None)
def fill_kernels(dim: int, kind: int, sampling_region: bool, consecutive: bool):
    """Kernels for one (dimension, region kind, sampling, rejection counting) variant."""
    d = wp.float64
    vec = wp.types.vector(dim, d)
    module = _module(f"grfsim_fill_{dim}_{kind}_{int(sampling_region)}_{int(consecutive)}")

    def kernel(f):
        return wp.kernel(f, module=module)

    @wp.func
    def trial_point(key: wp.uint64, t: wp.int64, lo: vec, w: vec) -> vec:
        x = vec()
        for a in range(wp.static(dim)):
            h = splitmix64(key + wp.uint64(t) * wp.uint64(wp.static(dim)) + wp.uint64(a))
            u = d(h >> wp.uint64(11)) * d(1.1102230246251565e-16)  # 2^-53
            x[a] = lo[a] + u * w[a]
        return x

    @wp.func
    def inside(x: vec, q: wp.array(dtype=d), nq: int) -> bool:
        # same operation order as regions.Region.contains (numpy)
        if wp.static(kind == 0):  # disk
            dx = x[0] - q[0]
            dy = x[1] - q[1]
            return dx * dx + dy * dy <= q[2] * q[2]
        elif wp.static(kind == 3):  # sphere
            dx = x[0] - q[0]
            dy = x[1] - q[1]
            dz = x[2] - q[2]
            return dx * dx + dy * dy + dz * dz <= q[3] * q[3]
        elif wp.static(kind == 1 or kind == 4):  # rectangle, box
            ok = bool(True)
            for a in range(wp.static(dim)):
                if x[a] < q[a] or x[a] > q[wp.static(dim) + a]:
                    ok = bool(False)
            return ok
        elif wp.static(kind == 5):  # cylinder along z
            dx = x[0] - q[0]
            dy = x[1] - q[1]
            return dx * dx + dy * dy <= q[2] * q[2] and x[2] >= q[3] and x[2] <= q[4]
        else:  # polygon, even-odd rule
            m = nq // 2
            c = bool(False)
            for e in range(m):
                xa = q[2 * e]
                ya = q[2 * e + 1]
                e2 = (e + 1) % m
                xb = q[2 * e2]
                yb = q[2 * e2 + 1]
                if (ya > x[1]) != (yb > x[1]):
                    xc = xa + (x[1] - ya) * (xb - xa) / (yb - ya)
                    if x[0] < xc:
                        c = not c
            return c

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
    def cell_index(c: wp.vec3i, dims: wp.vec3i) -> int:
        return (c[2] * dims[1] + c[1]) * dims[0] + c[0]

    @wp.func
    def clears(x: vec, r: d, j_from: int, glo: vec, h: d, dims: wp.vec3i, head: wp.array(dtype=wp.int32),
               nxt: wp.array(dtype=wp.int32), pos: wp.array(dtype=vec), rad: wp.array(dtype=d), keep: d,
               r_lo: d) -> bool:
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
                    if ok and cx >= 0 and cy >= 0 and cz >= 0 and cx < dims[0] and cy < dims[1] and cz < dims[2]:
                        # a cell's list runs newest first: stop at the first particle before j_from
                        j = head[cell_index(wp.vec3i(cx, cy, cz), dims)]
                        while j >= j_from:
                            dv = pos[j] - x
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

    @kernel
    def evaluate_trials(key: wp.uint64, t0: wp.int64, lo: vec, w: vec, q: wp.array(dtype=d), nq: int,
                        glo: vec, h: d, dims: wp.vec3i, head: wp.array(dtype=wp.int32),
                        nxt: wp.array(dtype=wp.int32), pos: wp.array(dtype=vec), rad: wp.array(dtype=d),
                        keep: d, i0: int, amax: int,
                        need: wp.array(dtype=wp.int32), cand: wp.array(dtype=wp.int32),
                        counted: wp.array(dtype=wp.int32), order: wp.array(dtype=wp.int32), use_order: int):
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
            if clears(x, rad[i0 + amax], 0, glo, h, dims, head, nxt, pos, rad, keep, r_lo):
                if clears(x, rad[i0], 0, glo, h, dims, head, nxt, pos, rad, keep, r_lo):
                    nd = 0
                else:
                    lo_a = int(0)  # fails at lo_a, passes at hi_a
                    hi_a = amax
                    while hi_a - lo_a > 1:
                        mid = (lo_a + hi_a) // 2
                        if clears(x, rad[i0 + mid], 0, glo, h, dims, head, nxt, pos, rad, keep, r_lo):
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

    @kernel
    def compact(flag: wp.array(dtype=wp.int32), slot: wp.array(dtype=wp.int32), out: wp.array(dtype=wp.int32)):
        b = wp.tid()
        if flag[b] == 1:
            out[slot[b]] = b

    @kernel
    def gather_candidates(key: wp.uint64, t0: wp.int64, lo: vec, w: vec, cand_list: wp.array(dtype=wp.int32),
                          need: wp.array(dtype=wp.int32), counted_prefix: wp.array(dtype=wp.int32),
                          cx: wp.array(dtype=vec), cpt: wp.array(dtype=wp.vec3), cneed: wp.array(dtype=wp.int32),
                          cpre: wp.array(dtype=wp.int32), near: wp.array(dtype=wp.int32)):
        """Lay the candidates out contiguously (point, float32 grid point, need, counted
        trials before it) so that the serial scan reads them in order."""
        c = wp.tid()
        b = cand_list[c]
        x = trial_point(key, t0 + wp.int64(b), lo, w)
        cx[c] = x
        p = wp.vec3(0.0, 0.0, 0.0)
        for a in range(wp.static(dim)):
            p[a] = float(x[a])
        cpt[c] = p
        cneed[c] = need[b]
        cpre[c] = counted_prefix[b]
        near[c] = 0

    @kernel
    def near_candidates(grid: wp.uint64, cx: wp.array(dtype=vec), cpt: wp.array(dtype=wp.vec3), query: float,
                        lim: d, near: wp.array(dtype=wp.int32), nlist: wp.array(dtype=wp.int32),
                        nd2: wp.array(dtype=d), ncount: wp.array(dtype=wp.int32)):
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
                dv = cx[j] - x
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

    stv = wp.types.vector(5, wp.int64)  # [n, k, total rejections, stopped, trials]

    @wp.func
    def rejections(gap: wp.int64, s: stv, max_rej: wp.int64) -> stv:
        """Count ``gap`` rejections; s[3] becomes 1 if the fill stops among them."""
        out = s
        if gap > wp.int64(0):
            k = s[1]
            if k + gap <= max_rej:
                out[1] = k + gap
                out[2] = s[2] + gap
                out[4] = s[4] + gap
            else:
                used = max_rej - k + wp.int64(1)  # the last of these is the rejection that stops the fill
                out[1] = max_rej
                out[2] = s[2] + used
                out[4] = s[4] + used
                out[3] = wp.int64(1)
        return out

    @kernel
    def scan_candidates(nb: int, ncand: int, cand_list: wp.array(dtype=wp.int32), cx: wp.array(dtype=vec),
                        cpt: wp.array(dtype=wp.vec3), cneed: wp.array(dtype=wp.int32),
                        cpre: wp.array(dtype=wp.int32), near: wp.array(dtype=wp.int32), grid: wp.uint64,
                        query: float, counted_prefix: wp.array(dtype=wp.int32), counted: wp.array(dtype=wp.int32),
                        pos: wp.array(dtype=vec), rad: wp.array(dtype=d), rej_at: wp.array(dtype=wp.int64),
                        acc: wp.array(dtype=wp.int32), keep: d, i0: int, amax: int, max_rej: wp.int64,
                        st: wp.array(dtype=wp.int64), consumed: wp.array(dtype=wp.int32)):
        """One thread walks the candidates in trial order: the one-at-a-time loop's decisions.
        A candidate is accepted when a >= need (a = particles accepted earlier in the batch)
        and, if an earlier candidate is near, it clears the earlier accepted ones (looked up
        among the candidates on the hash grid: the same float64 test as ``clears``)."""
        total_counted = counted_prefix[nb - 1] + counted[nb - 1]
        s = stv(st[0], st[1], st[2], st[3], st[4])
        prev_counted = int(0)  # counted trials before the current position
        done = int(nb)
        stopped = bool(False)
        for c in range(ncand):
            if not stopped:
                b = cand_list[c]
                pre = cpre[c]
                # every counted trial between the previous candidate and this one is a rejection
                s = rejections(wp.int64(pre - prev_counted), s, max_rej)
                if s[3] != wp.int64(0):
                    stopped = bool(True)
                    done = b
                if not stopped:
                    n = int(s[0])
                    a = n - i0
                    if a > amax - 1:
                        done = b  # radii beyond this batch's table: finish here, resume at b
                        stopped = bool(True)
                    else:
                        prev_counted = pre + 1
                        x = cx[c]
                        ok = cneed[c] <= a
                        if ok and near[c] != 0:
                            r = rad[n]
                            q = wp.hash_grid_query(grid, cpt[c], query)
                            j = int(0)
                            while wp.hash_grid_query_next(q, j):
                                if ok and j < c:
                                    nj = acc[j]
                                    if nj >= 0:
                                        dv = pos[nj] - x
                                        D2 = wp.dot(dv, dv)
                                        lim = keep * (r + rad[nj])
                                        if D2 < lim * lim:
                                            ok = bool(False)
                        if ok:
                            pos[n] = x
                            rej_at[n] = s[2]
                            acc[c] = n
                            s[0] = wp.int64(n + 1)
                            s[4] = s[4] + wp.int64(1)
                            if wp.static(consecutive):
                                s[1] = wp.int64(0)
                        else:
                            acc[c] = -1
                            s = rejections(wp.int64(1), s, max_rej)
                            if s[3] != wp.int64(0):
                                stopped = bool(True)
                                done = b + 1
        if not stopped:
            s = rejections(wp.int64(total_counted - prev_counted), s, max_rej)
            if s[3] != wp.int64(0):
                done = nb  # stopped inside the tail (exact index not needed)
        for e in range(5):
            st[e] = s[e]
        consumed[0] = done

    # ---- the fast path: a batch that can neither stop the fill nor fill its radius table -------
    # (ncand <= amax and k + counted trials <= M, checked on the host).  Every candidate with
    # need 0 and no near earlier candidate ("sure") is accepted whatever the others do, so
    # one thread decides only the rest ("hard": need > 0 or near), in order; a_c, the
    # particles accepted before candidate c, is then a prefix sum, and the accepted ones
    # are written in parallel.  For any j < c: a_j = (j - hs_j) + hcum[hs_j], hs_j the hard
    # candidates before j, hcum[h] the hard ones accepted among the first h.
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
                  hcum: wp.array(dtype=wp.int32)):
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
                            dv = cx[j] - x
                            if hard_conflict(j, wp.dot(dv, dv), r, hard, hard_slot, hres, hcum, rad, keep, i0):
                                ok = bool(False)
            hres[h] = 0
            if ok:
                hres[h] = 1
                hacc += 1
        hcum[nhard] = hacc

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
            rej_at[i0 + a] = st[2] + wp.int64(cpre[c] - a)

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
        st[0] = st[0] + wp.int64(acc)
        st[2] = st[2] + rej
        st[4] = st[4] + wp.int64(total_counted)
        if wp.static(consecutive):
            if last >= 0:
                st[1] = wp.int64(total_counted - (cpre[last] + 1))
            else:
                st[1] = st[1] + wp.int64(total_counted)
        else:
            st[1] = st[1] + rej
        consumed[0] = nb

    # ---- the batch's new particles into the cell lists, in parallel ----------------------------
    # Lists must run newest first (``clears`` stops at the first particle before j_from): sort
    # the new particles by cell (a stable sort keeps index order inside a cell) and chain each
    # to the one before it in its cell, the oldest to the cell's old head.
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

    class K:
        pass

    k = K()
    k.evaluate_trials, k.compact, k.gather_candidates = evaluate_trials, compact, gather_candidates
    k.near_candidates, k.scan_candidates = near_candidates, scan_candidates
    k.new_cells, k.link_next, k.link_head = new_cells, link_next, link_head
    k.classify, k.scan_hard, k.accept_flags, k.commit, k.finish = classify, scan_hard, accept_flags, commit, finish
    k.trial_cells = trial_cells
    k.vec = vec
    return k


@functools.lru_cache(maxsize=None)
def stream_kernel(dim: int):
    """The trial stream alone (for tests and for looking at it)."""
    d = wp.float64
    vec = wp.types.vector(dim, d)

    @wp.kernel(module=_module(f"grfsim_stream_{dim}"))
    def stream(key: wp.uint64, t0: wp.int64, lo: vec, w: vec, out: wp.array(dtype=vec)):
        b = wp.tid()
        x = vec()
        for a in range(wp.static(dim)):
            h = splitmix64(key + wp.uint64(t0 + wp.int64(b)) * wp.uint64(wp.static(dim)) + wp.uint64(a))
            u = d(h >> wp.uint64(11)) * d(1.1102230246251565e-16)
            x[a] = lo[a] + u * w[a]
        out[b] = x

    return stream, vec
