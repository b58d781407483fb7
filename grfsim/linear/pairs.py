"""The pair list of a body: every pair (i < j) whose distance is under the pair's reach.

The reach is the engine's: the last band edge plus ``BAND_TAIL / beta_ij`` (beyond it the
band is below float64 rounding and the engine cuts the pair).  Built on the device with a
Warp hash grid: count each particle's partners j > i, a prefix sum, then fill, so the list is
ordered by i and, within i, by the grid's query order (deterministic for a given device).
Lengths are non-dimensional (D0) as in the engine.
"""

import functools
import math

import numpy as np
import warp as wp

from ..kernels import BAND_TAIL
from ..kernels.pair import min_image_func
from ..laws.banded import EDGE_CODES, edge_at, series

QUERY_MARGIN = 0.05  # D0, far above float32 rounding of positions up to ~1e5 D0


@functools.lru_cache(maxsize=None)
def _kernels(dim: int, periodic: bool = False):
    """grid_points, count, fill; ``periodic``: the grid's points the cell mapped onto its wrap
    ((x - lo) * scale) and distances by the minimum image (``L`` the cell's edges)."""
    vec = wp.types.vector(dim, wp.float64)
    d = wp.float64
    module = f"grfsim_linear_pairs_{dim}d" + ("_periodic" if periodic else "")
    sep = min_image_func(dim, "float64", (True,) * dim if periodic else ())

    @wp.func
    def reach(radius: wp.array(dtype=d), attraction: wp.array(dtype=d), beta: wp.array(dtype=d),
              top_base: int, top_scale: d, i: int, j: int) -> d:
        rs = radius[i] + radius[j]
        Rs = attraction[i] + attraction[j]
        return edge_at(top_base, top_scale, rs, Rs) + d(BAND_TAIL) / series(beta[i], beta[j])

    @wp.kernel(enable_backward=False, module=module)
    def grid_points(X: wp.array(dtype=vec), lo: wp.vec3d, scale: wp.vec3d, out: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        x = X[i]
        p = wp.vec3(float(x[0]), float(x[1]), 0.0)
        if wp.static(dim == 3):
            p = wp.vec3(float(x[0]), float(x[1]), float(x[2]))
        if wp.static(periodic):
            for a in range(wp.static(dim)):
                p[a] = float((x[a] - lo[a]) * scale[a])
        out[i] = p

    @wp.kernel(enable_backward=False, module=module)
    def count(grid: wp.uint64, G: wp.array(dtype=wp.vec3), X: wp.array(dtype=vec), radius: wp.array(dtype=d),
              attraction: wp.array(dtype=d), beta: wp.array(dtype=d), top_base: int, top_scale: d,
              query_radius: float, L: wp.vec3d, counts: wp.array(dtype=wp.int32)):
        i = wp.tid()
        c = int(0)
        query = wp.hash_grid_query(grid, G[i], query_radius)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if j > i:
                if wp.length(wp.static(sep)(X[j] - X[i], L)) < reach(radius, attraction, beta, top_base, top_scale, i, j):
                    c += 1
        counts[i] = c

    @wp.kernel(enable_backward=False, module=module)
    def fill(grid: wp.uint64, G: wp.array(dtype=wp.vec3), X: wp.array(dtype=vec), radius: wp.array(dtype=d),
             attraction: wp.array(dtype=d), beta: wp.array(dtype=d), top_base: int, top_scale: d,
             query_radius: float, L: wp.vec3d, start: wp.array(dtype=wp.int32), pi: wp.array(dtype=wp.int32),
             pj: wp.array(dtype=wp.int32)):
        i = wp.tid()
        q = start[i]
        query = wp.hash_grid_query(grid, G[i], query_radius)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if j > i:
                if wp.length(wp.static(sep)(X[j] - X[i], L)) < reach(radius, attraction, beta, top_base, top_scale, i, j):
                    pi[q] = i
                    pj[q] = j
                    q += 1

    return grid_points, count, fill


def pair_list(X: wp.array, radius: wp.array, attraction: wp.array, beta: wp.array, top: tuple[str, float],
              device: str, cell=None) -> tuple[wp.array, wp.array]:
    """Pairs (i < j) closer than their reach.

    ``X``: (n,) float64 vectors (D0 units); ``radius``, ``attraction`` (R_i), ``beta``: (n,)
    float64 (D0 units, beta per D0); ``top``: the last band edge, (base, scale); ``cell``: a
    periodic ``grfsim.cell.Cell`` in D0 units, every axis periodic (distances by the minimum
    image; X inside it).  Returns two (n_pairs,) int32 arrays i, j on ``device``.
    """
    n = X.shape[0]
    dim = X.dtype._length_
    grid_points, count, fill = _kernels(dim, cell is not None)
    r, R, b = radius.numpy(), attraction.numpy(), beta.numpy()
    base, scale = EDGE_CODES[top[0]], float(top[1])
    top_max = scale * (2 * r.max() if base == 1 else 2 * R.max() if base == 2 else 0.0)
    # pair beta is a series value, >= min(beta) / 2; the grid holds float32 points: a margin
    # (the exact test is in float64, so the margin changes no pair, only the candidates)
    query = top_max + BAND_TAIL / (b.min() / 2.0) + QUERY_MARGIN
    x = X.numpy()
    extent = np.ptp(x, axis=0) if n > 1 else np.zeros(dim)
    dims = [max(1, int(math.ceil(e / query)) + 1) for e in extent]
    if cell is not None:  # cells that tile the cell: floor(L / query) per axis
        cell.check_range(query - QUERY_MARGIN, "cell")
        dims = [max(1, int(math.floor(e / query))) for e in cell.lengths]
    while np.prod(dims) > max(2 * n, 8):
        dims = [max(1, (k + 1) // 2) for k in dims]
    dims += [1] * (3 - dim)
    lo, gscale, L = wp.vec3d(0.0, 0.0, 0.0), wp.vec3d(1.0, 1.0, 1.0), wp.vec3d(0.0, 0.0, 0.0)
    if cell is not None:  # the cell mapped onto the grid's wrap: dims * query = L * scale
        lo = wp.vec3d(*(list(cell.lo) + [0.0] * (3 - dim)))
        gscale = wp.vec3d(*[dims[a] * query / cell.lengths[a] if a < dim else 1.0 for a in range(3)])
        L = wp.vec3d(*cell.kernel_lengths())
    G = wp.zeros(n, dtype=wp.vec3, device=device)
    wp.launch(grid_points, n, inputs=[X, lo, gscale, G], device=device)
    grid = wp.HashGrid(*dims, device=device)
    grid.build(G, float(query))
    counts = wp.zeros(n, dtype=wp.int32, device=device)
    args = [grid.id, G, X, radius, attraction, beta, base, wp.float64(scale), float(query), L]
    wp.launch(count, n, inputs=args + [counts], device=device)
    start = wp.zeros(n, dtype=wp.int32, device=device)
    wp.utils.array_scan(counts, start, inclusive=False)
    total = int(start.numpy()[-1] + counts.numpy()[-1])
    pi = wp.zeros(total, dtype=wp.int32, device=device)
    pj = wp.zeros(total, dtype=wp.int32, device=device)
    if total:
        wp.launch(fill, n, inputs=args + [start, pi, pj], device=device)
    return pi, pj
