"""The mixing rule for unlike particles: pair constants in series, 1/k = 1/k_i + 1/k_j
(SPEC eq. 12).  The banded law mixes k_c, k_t, c_c, c_t and beta so; the Hertz law mixes
E' = E / (1 - nu^2) (1/E* = 1/E'_i + 1/E'_j), the radii (R*) and the masses (mu) by the
same rule.  In numpy (``series``) and as Warp functions (``series_func``, ``own_func``)."""
import numpy as np
import warp as wp


def series(a, b):
    """Pair constant of two particles in series, 1/k = 1/a + 1/b (0 if either is 0)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where((a > 0) & (b > 0), a * b / (a + b), 0.0)
    return out


def largest_pair_constant(values) -> float:
    """Largest series combination over distinct pairs: series is increasing in both
    arguments, so it is the series of the two largest values."""
    a = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if a.size == 1:
        return float(a[0]) / 2.0
    top = np.partition(a, -2)[-2:]
    return float(series(top[0], top[1]))


def series_func(uniform: bool, s):
    """Warp: pair value of a material field, series rule 1/k = 1/k_i + 1/k_j (eq. 12);
    ``uniform``: one value v0 for all particles (its pair value v0 / 2)."""
    if uniform:
        @wp.func
        def pair(arr: wp.array(dtype=s), v0: s, i: int, j: int) -> s:
            return s(0.5) * v0
    else:
        @wp.func
        def pair(arr: wp.array(dtype=s), v0: s, i: int, j: int) -> s:
            a = arr[i]
            b = arr[j]
            out = s(0.0)
            if a + b > s(0.0):
                out = a * b / (a + b)
            return out
    return pair


def own_func(uniform: bool, s):
    """Warp: a particle's own value of a material field."""
    if uniform:
        @wp.func
        def own(arr: wp.array(dtype=s), v0: s, i: int) -> s:
            return v0
    else:
        @wp.func
        def own(arr: wp.array(dtype=s), v0: s, i: int) -> s:
            return arr[i]
    return own
