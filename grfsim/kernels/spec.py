"""What the engine's kernels are specialised to, the structs they take, and the slot names
that Python and the kernels share.

All quantities inside kernels are non-dimensional (SPEC section 2): lengths in D0, masses
in m0, time in 1/omega0.
"""
import functools
from dataclasses import dataclass

import warp as wp

wp.config.log_level = 30  # warnings only: no per-module load lines

# Beyond 6/beta past the last edge the band is below erfc(6) ~ 2e-17: below float64 rounding.
BAND_TAIL = 6.0
# a pair is in contact while its gap is under this many band widths 1 / beta (grfsim.contacts)
CONTACT_WIDTHS = 1.0
# Slots for the displacement/speed maxima (spread atomics to avoid one hot address).
MAX_SLOTS = 1024
# Rows of the motion maxima (each a squared length): since the last build, speed, acceleration
MAX_DISPLACEMENT, MAX_SPEED, MAX_ACCELERATION = 0, 1, 2
MAX_STEP = 3  # (not a maximum: the step on the device, m.body_dt[0], FIRE's, read with the maxima)
N_MAXIMA = 4
# The diagnostics kernel's float64 sums
SUM_KINETIC, SUM_ELASTIC_PAIRS, SUM_ELASTIC_WALLS, SUM_CONTACTS = 0, 1, 2, 3
N_SUMS = 4
# The RK2 stages write the force on each wall into its own row (stage * n_walls + wall)
N_STAGES = 2

FIELDS = ("mass", "k_c", "k_t", "c_c", "c_t", "beta")


@dataclass(frozen=True)
class KernelSpec:
    """What the generated kernels are specialised to (hashable: one compile per spec)."""

    dim: int
    dtype: str  # "float32" | "float64"
    edges: tuple  # ((base, scale), ...) p+1 edges
    laws: tuple  # ((k_ref, c_ref), ...) p laws; ref = ("f", field) | ("v", value) | None
    uniform: frozenset  # names in FIELDS that are one scalar for all particles
    attraction: str  # "ratio" (R = lambda r) | "array"
    n_walls: int = 0
    wall_damping: bool = False
    wall_groups: bool = False  # particle i meets only walls 2 g_i and 2 g_i + 1 (specimens side by side)
    drag: bool = False  # background damping on absolute velocity (a cure accelerator)
    # skip erf where it rounds to +-1: "all" edges (faster on the CPU; a branch per edge),
    # "zero" only the edge at D = 0 (erf(beta D) is 1 for every pair not overlapping by more
    # than 1 - 4 / (beta D0): a branch all threads take alike), or "none"
    erf_tails: str = "none"
    # Warp module options for these kernels, as sorted (name, value) pairs: e.g. fast_math,
    # block_dim, default_grid_stride (tuning on a GPU; bench/step.py --kernel-options)
    module_options: tuple = ()
    # the time integration: a registered method (grfsim.engine.integrators: its kernels and
    # traits; it prints as its name, "rk2", "velocity_verlet", "fire", ...)
    integrator: object = None
    # each pair's band chain evaluated once a force evaluation (a pair buffer gathered per
    # particle) instead of from both sides of the full lists
    pair_once: bool = False
    # the periodic axes (grfsim.cell), one flag per axis; () in free space.  Pair vectors take
    # the minimum image on the periodic axes (``pair.min_image_func``) and the hash grid wraps
    periodic: tuple = ()
    # several bodies in one simulation (an ensemble, grfsim.engine.ensemble): each particle's
    # body m.body[i] gives its step m.body_dt, its clock and its drag m.body_drag, so every
    # body runs in its own time as if alone; no pair is listed across bodies
    bodies: bool = False
    # the contact law (grfsim.laws): "banded" (edges and laws above) or "hertz"
    law: str = "banded"

    @property
    def damping(self) -> bool:
        return any(c is not None for _, c in self.laws)

    @property
    def scalar(self):
        return wp.float64 if self.dtype == "float64" else wp.float32

    @property
    def vec(self):
        return wp.types.vector(self.dim, self.scalar)


@functools.lru_cache(maxsize=None)
def material_struct(dtype_name: str):
    """Per-particle data. A uniform field has a 1-element array and its value in ``<name>0``."""
    s = wp.float64 if dtype_name == "float64" else wp.float32

    @wp.struct
    class Material:
        radius: wp.array(dtype=s)
        attraction: wp.array(dtype=s)  # R_i (only read when attraction == "array")
        ratio: s  # lambda (R = lambda r) when attraction == "ratio"
        mass: wp.array(dtype=s)
        mass0: s
        k_c: wp.array(dtype=s)
        k_c0: s
        k_t: wp.array(dtype=s)
        k_t0: s
        c_c: wp.array(dtype=s)
        c_c0: s
        c_t: wp.array(dtype=s)
        c_t0: s
        beta: wp.array(dtype=s)
        beta0: s
        modulus: wp.array(dtype=s)  # E' = E / (1 - nu^2) (the Hertz law, grfsim.laws.hertz)
        modulus0: s
        group: wp.array(dtype=wp.int32)  # wall group of each particle (wall_groups only)
        drag: s  # background drag rate gamma: a -= gamma v (drag only)
        cell: wp.types.vector(3, s)  # the periodic cell's edge lengths (periodic only; grfsim.cell)
        # the seam bands (periodic only): a particle below seam_lo or above seam_hi on a periodic
        # axis may have a pair across that axis's seam; one inside has none (no minimum image)
        seam_lo: wp.types.vector(3, s)
        seam_hi: wp.types.vector(3, s)
        # an ensemble's bodies (bodies only): each particle's body, and per body its step
        # (float64, as its clock adds it; 0 holds the body still) and its drag rate
        body: wp.array(dtype=wp.int32)
        body_dt: wp.array(dtype=wp.float64)
        body_drag: wp.array(dtype=s)

    return Material


@functools.lru_cache(maxsize=None)
def walls_struct(dim: int, dtype_name: str):
    """The walls of a simulation (at least one entry, unused when there are none)."""
    s = wp.float64 if dtype_name == "float64" else wp.float32
    vec = wp.types.vector(dim, s)

    @wp.struct
    class Walls:
        point: wp.array(dtype=vec)  # a point of the plane at t = 0
        normal: wp.array(dtype=vec)  # unit, into the particles
        vel: wp.array(dtype=vec)
        inv_k: wp.array(dtype=s)  # 1 / the wall's stiffness (0: rigid)
        c: wp.array(dtype=s)  # the wall's damping
        force: wp.array(dtype=vec)  # N_STAGES x n_walls sums of the force ON each wall

    return Walls


@functools.lru_cache(maxsize=None)
def lists_struct():
    """Full neighbour lists in CSR form: particle i's ``count[i]`` neighbours are
    ``nbr[start[i] : start[i] + count[i]]`` (room up to ``start[i + 1]``)."""

    @wp.struct
    class Lists:
        start: wp.array(dtype=wp.int32)
        nbr: wp.array(dtype=wp.int32)
        count: wp.array(dtype=wp.int32)

    return Lists
