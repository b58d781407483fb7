"""The fill's shared pieces: its Warp modules (no FMA contraction), the counter-based trial
stream, the region test, and the slot names Python and the kernels share.

All fill arithmetic is float64 in modules compiled with ``fuse_fp = False``, so CPU, CUDA
and numpy evaluate every test with the same IEEE operations."""
import functools

import warp as wp

wp.config.log_level = 30

# region kinds (``regions.KINDS``); a periodic box holds every trial (SPEC section 10)
REGION_DISK, REGION_RECTANGLE, REGION_POLYGON, REGION_SPHERE, REGION_BOX, REGION_CYLINDER, REGION_PERIODIC = range(7)
# the fill's int64 state: particles placed, the rejection count k, rejections in all, stopped, trials
ST_N, ST_K, ST_REJECTIONS, ST_STOPPED, ST_TRIALS = range(5)
N_STATE = 5
BIG = 1 << 30  # "never accepted in this batch"
NEAR_SLOTS = 4  # earlier near candidates listed per candidate (more: the serial scan queries the grid)
_OPTS = {"fuse_fp": False, "enable_backward": False}


def fill_module(name: str) -> str:
    """A named Warp module compiled without FMA contraction (exact, device-independent)."""
    wp.get_module(name).options.update(_OPTS)
    return name


@wp.func
def splitmix64(x: wp.uint64) -> wp.uint64:
    z = x + wp.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> wp.uint64(30))) * wp.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> wp.uint64(27))) * wp.uint64(0x94D049BB133111EB)
    return z ^ (z >> wp.uint64(31))


def trial_point_func(dim: int):
    """trial_point(key, t, lo, w) -> trial t's point: lo + u * w, u of 53 bits per axis."""
    d = wp.float64
    vec = wp.types.vector(dim, d)

    @wp.func
    def trial_point(key: wp.uint64, t: wp.int64, lo: vec, w: vec) -> vec:
        x = vec()
        for a in range(wp.static(dim)):
            h = splitmix64(key + wp.uint64(t) * wp.uint64(wp.static(dim)) + wp.uint64(a))
            u = d(h >> wp.uint64(11)) * d(1.1102230246251565e-16)  # 2^-53
            x[a] = lo[a] + u * w[a]
        return x
    return trial_point


def inside_func(dim: int, kind: int):
    """inside(x, q, nq) -> whether x lies in the region of parameters q (the same operation
    order as ``regions.Region.contains``, numpy)."""
    d = wp.float64
    vec = wp.types.vector(dim, d)

    @wp.func
    def inside(x: vec, q: wp.array(dtype=d), nq: int) -> bool:
        if wp.static(kind == REGION_PERIODIC):
            return True
        elif wp.static(kind == REGION_DISK):
            dx = x[0] - q[0]
            dy = x[1] - q[1]
            return dx * dx + dy * dy <= q[2] * q[2]
        elif wp.static(kind == REGION_SPHERE):
            dx = x[0] - q[0]
            dy = x[1] - q[1]
            dz = x[2] - q[2]
            return dx * dx + dy * dy + dz * dz <= q[3] * q[3]
        elif wp.static(kind == REGION_RECTANGLE or kind == REGION_BOX):
            ok = bool(True)
            for a in range(wp.static(dim)):
                if x[a] < q[a] or x[a] > q[wp.static(dim) + a]:
                    ok = bool(False)
            return ok
        elif wp.static(kind == REGION_CYLINDER):  # axis along z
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
    return inside


@functools.lru_cache(maxsize=None)
def stream_kernel(dim: int):
    """The trial stream alone (for tests and for looking at it)."""
    d = wp.float64
    vec = wp.types.vector(dim, d)

    @wp.kernel(module=fill_module(f"grfsim_stream_{dim}"))
    def stream(key: wp.uint64, t0: wp.int64, lo: vec, w: vec, out: wp.array(dtype=vec)):
        b = wp.tid()
        x = vec()
        for a in range(wp.static(dim)):
            h = splitmix64(key + wp.uint64(t0 + wp.int64(b)) * wp.uint64(wp.static(dim)) + wp.uint64(a))
            u = d(h >> wp.uint64(11)) * d(1.1102230246251565e-16)
            x[a] = lo[a] + u * w[a]
        out[b] = x

    return stream, vec
