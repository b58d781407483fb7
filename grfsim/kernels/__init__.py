"""All of grfsim's Warp kernels live in this package: ``engine`` (the banded force, RK2,
neighbour lists, diagnostics) and ``fill`` (the graduated random fill)."""
from .engine import BAND_TAIL, MAX_SLOTS, KernelSpec, engine_kernels, material_struct

__all__ = ["BAND_TAIL", "MAX_SLOTS", "KernelSpec", "engine_kernels", "material_struct"]
