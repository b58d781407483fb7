"""The engine's kernels of one scene, built once per ``KernelSpec`` (cached).

Everything the scene does not use is decided in Python at code-generation time through
``wp.static``: 2D or 3D, float32 or float64, the band list, damping, walls, and whether each
material constant is one scalar for all particles or an array.  No kernel branches per pair
on a feature the scene lacks.  The kernels of a spec share one Warp module (they compile
together and land in Warp's kernel cache); the network operator of the step rule's bounds has
a module of its own, compiled only where it runs (a GPU's simulations).
"""
import dataclasses
import functools
import hashlib
from dataclasses import dataclass
from types import SimpleNamespace

import warp as wp

from .diagnostics import diagnostics_kernel
from .fire import reduction_kernels
from .integrate import acceleration_funcs
from .layers import layer_kernels
from .neighbors import neighbor_kernels, order_kernels, permute_kernels
from .network import network_kernels
from .pair_once import half_list_kernels, pair_once_kernels
from .pair import pair_law
from .spec import KernelSpec, lists_struct, material_struct, walls_struct
from .walls import wall_law


@dataclass(frozen=True)
class EngineKernels:
    """The kernels of one scene and the types they take; ``steps``: its integrator's."""

    diagnostics: wp.Kernel
    to_grid_points: wp.Kernel
    count_neighbours: wp.Kernel
    fill_neighbours: wp.Kernel
    room_from_counts: wp.Kernel
    overflowed: wp.Kernel
    relocate: wp.Kernel
    motion_maxima: wp.Kernel
    cell_order: wp.Kernel
    gather_vec: wp.Kernel
    scatter_vec: wp.Kernel
    gather_scalar: wp.Kernel
    gather_int: wp.Kernel
    slot_of: wp.Kernel
    layer_sums: wp.Kernel
    network_apply: wp.Kernel
    Material: type
    Walls: type
    Lists: type
    vec: type
    scalar: type
    steps: SimpleNamespace  # the integrator's kernels, by name (its ``kernels``: engine/integrators)
    force_partials: wp.Kernel | None = None  # every spec: the force residual's block maxima
    bond_flags: wp.Kernel | None = None  # every spec: the listed pairs that are bonds
    half_counts: wp.Kernel | None = None  # pair_once
    half_fill: wp.Kernel | None = None
    pair_forces: wp.Kernel | None = None  # every integrator's pair pass and gathers
    gather_stage1: wp.Kernel | None = None
    gather_stage2: wp.Kernel | None = None
    gather_kick: wp.Kernel | None = None
    gather_accel: wp.Kernel | None = None
    wrap_to_grid: wp.Kernel | None = None  # a periodic cell
    gather_ivec: wp.Kernel | None = None


@dataclass(frozen=True)
class StepParts:
    """What an integrator's kernels are built from: the pair law and the full lists'
    acceleration (``integrate.acceleration_funcs``).  With each pair once, every
    integrator shares the pair pass and the gathers (``pair_once.pair_once_kernels``: RK2's
    stages, the kick, the accelerations), fields of ``EngineKernels``."""

    law: object
    accel: object


def module_name(spec: KernelSpec) -> str:
    # the uniform fields sorted: a frozenset's repr follows the process's string hashing, so
    # the name (and Warp's kernel cache, keyed by it) would change from one process to the next
    canonical = dataclasses.replace(spec, uniform=tuple(sorted(spec.uniform)))
    return "grfsim_" + hashlib.sha1(repr(canonical).encode()).hexdigest()[:12]


@functools.lru_cache(maxsize=None)
def engine_kernels(spec: KernelSpec) -> EngineKernels:
    module = module_name(spec)
    if spec.module_options:
        wp.set_module_options(dict(spec.module_options), module=module)
        wp.set_module_options(dict(spec.module_options), module=module + "_network")

    def kernel(f):
        return wp.kernel(f, module=module, enable_backward=False)

    def network_kernel(f):  # (its own module: compiled only where a GPU's step rule asks for it)
        return wp.kernel(f, module=module + "_network", enable_backward=False)

    law = pair_law(spec)
    walls = wall_law(spec)
    accel, pair_term, external = acceleration_funcs(spec, law, walls)
    shared = {}
    if spec.pair_once:
        shared = {**half_list_kernels(kernel), **pair_once_kernels(spec, law, pair_term, external, kernel)}
    steps = SimpleNamespace(**spec.integrator.kernels(spec, StepParts(law, accel), kernel))
    shared.update(reduction_kernels(spec, law, kernel))
    return EngineKernels(**shared, steps=steps, diagnostics=diagnostics_kernel(spec, law, walls, kernel),
                         **neighbor_kernels(spec, law, kernel), **order_kernels(spec, kernel), **permute_kernels(spec, kernel),
                         **layer_kernels(spec, kernel), **network_kernels(spec, law, network_kernel),
                         Material=material_struct(spec.dtype), Walls=walls_struct(spec.dim, spec.dtype),
                         Lists=lists_struct(), vec=spec.vec, scalar=spec.scalar)
