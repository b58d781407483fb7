"""The graduated random fill's kernels (SPEC section 4), exact and device-independent, built
once per (dimension, region kind, sampling, rejection counting) in one Warp module without
FMA contraction.

A batch of B consecutive trials is evaluated in parallel against the particles placed
before the batch (``fill_trials``: for each trial, ``need`` is the smallest number a of
particles accepted earlier in the batch such that the trial, carrying radius r[i0 + a],
overlaps no earlier particle by more than O_max).  The few candidate trials are gathered in
order and those with an earlier candidate close enough to overlap are marked, in parallel.
One thread (``fill_scan``) then walks the candidates in order as the one-at-a-time loop
would.  The accepted particles then enter the cell lists in parallel (``fill_cells``).
"""
import functools
from dataclasses import dataclass

import warp as wp

from .fill_cells import cell_funcs, insertion_kernels
from .fill_scan import commit_kernels, hard_scan_kernels, serial_scan_kernels
from .fill_stream import NEAR_SLOTS, REGION_PERIODIC, fill_module, inside_func, stream_kernel, trial_point_func
from .fill_trials import candidate_kernels, trial_kernels

__all__ = ["FillKernels", "NEAR_SLOTS", "fill_kernels", "stream_kernel"]


@dataclass(frozen=True)
class FillKernels:
    evaluate_trials: wp.Kernel
    trial_cells: wp.Kernel
    compact: wp.Kernel
    gather_candidates: wp.Kernel
    near_candidates: wp.Kernel
    scan_candidates: wp.Kernel
    classify: wp.Kernel
    scan_hard: wp.Kernel
    accept_flags: wp.Kernel
    commit: wp.Kernel
    finish: wp.Kernel
    new_cells: wp.Kernel
    link_next: wp.Kernel
    link_head: wp.Kernel
    vec: type


@functools.lru_cache(maxsize=None)
def fill_kernels(dim: int, kind: int, sampling_region: bool, consecutive: bool) -> FillKernels:
    """Kernels for one (dimension, region kind, sampling, rejection counting) variant; a
    periodic box (SPEC section 10) tests overlaps by the minimum image on a grid that wraps."""
    module = fill_module(f"grfsim_fill_{dim}_{kind}_{int(sampling_region)}_{int(consecutive)}")
    periodic = kind == REGION_PERIODIC

    def kernel(f):
        return wp.kernel(f, module=module)

    cell_of, cell_index, clears = cell_funcs(dim, periodic)
    trial_point = trial_point_func(dim)
    return FillKernels(**trial_kernels(dim, sampling_region, kernel, trial_point, inside_func(dim, kind), cell_of,
                                       cell_index, clears),
                       **candidate_kernels(dim, kernel, trial_point, periodic),
                       **serial_scan_kernels(dim, consecutive, kernel, periodic),
                       **hard_scan_kernels(dim, kernel, periodic), **commit_kernels(dim, consecutive, kernel),
                       **insertion_kernels(dim, kernel, cell_of, cell_index), vec=wp.types.vector(dim, wp.float64))
