"""All of grfsim's Warp kernels live in this package, split by physics: ``pair`` (the band
chain, the series rule, the pair energy), ``walls`` (wall contact), ``integrate`` (the
equations of motion, RK2, velocity Verlet, FIRE), ``pair_once`` (each pair evaluated once
a force evaluation), ``neighbors`` (lists, the cell sort, the skin rule's maxima),
``diagnostics``; ``engine`` builds them for a scene.  ``fill_*`` are the graduated random
fill's."""
from .engine import EngineKernels, engine_kernels
from .spec import BAND_TAIL, MAX_SLOTS, KernelSpec, material_struct

__all__ = ["BAND_TAIL", "MAX_SLOTS", "EngineKernels", "KernelSpec", "engine_kernels", "material_struct"]
