"""A warm kernel cache from one command (``grfsim warmup``): Warp compiles each kernel
module on its first use and keeps it in its kernel cache, so a first run on a fresh machine
spends its first seconds compiling.  ``warmup`` runs, on one device, the work whose kernels
the common jobs build: the thesis experiment at a small scale (both protocols and the
linear stage: the fill, the damped cure, the settle, FIRE's balance in float64, the tests),
and a FIRE cure in float32 and float64 (what ``cure.method = 'auto'`` takes for a large
body, and ``cure.precision = 'auto'`` for a far one).  On a GPU it runs them twice: a small
simulation there takes each pair once and a large one (from
``simulation.PAIR_ONCE_CUDA_BELOW`` particles) the two-sided sums, whose kernels differ.
Results are thrown away."""
from __future__ import annotations

import contextlib
import tempfile
import time

from .device import resolve_device
from .engine import simulation
from .engine.integrators import FIRE
from .experiments.paper import paper, scenes
from .scene import Cure, Scene
from . import stages

WARMUP_SCALE = 0.05  # the experiment's bodies at this scale: ~230 particles, every kernel of a full one


def warmup(device: str = "auto", log=print) -> dict:
    """Compile (or load from the cache) the kernels of the common jobs on ``device``;
    returns the seconds each part took."""
    device = resolve_device(device)
    seconds = {}
    # (the small bodies' kernels; on a GPU then the large ones': each pair once off)
    for sums, below in [("", None)] + ([("_two_sided", 0)] if device.startswith("cuda") else []):
        with _pair_once_below(below):
            seconds.update(_common_jobs(device, sums))
    log(f"grfsim warmup on {device}: " + ", ".join(f"{k} {v:.1f} s" for k, v in seconds.items()))
    return seconds


def _common_jobs(device: str, suffix: str) -> dict:
    seconds = {}
    t0 = time.perf_counter()
    # (on a GPU the bodies share one simulation a stage, whose kernels are specialised to its
    # walls' count: the default experiment's three GRF seeds and CP, not fewer)
    seeds = (0, 1, 2) if device.startswith("cuda") else (0,)
    with tempfile.TemporaryDirectory() as tmp:
        paper(scale=WARMUP_SCALE, seeds=seeds, protocols=("quasi_static", "thesis"), device=device, out=tmp,
              log=lambda *a: None, files=False)
    seconds["experiment" + suffix] = time.perf_counter() - t0
    doc = scenes(WARMUP_SCALE, seeds=[0], device=device)["grf"][0]
    _, body = stages.fill(Scene.from_dict({k: doc[k] for k in ("dimension", "seed", "device", "precision", "material",
                                                                 "fill")}), device=device)
    for precision in ("float32", "float64"):
        t0 = time.perf_counter()
        stages.cure(body, Cure(method=FIRE.name, precision=precision, max_steps=200), device=device)
        seconds[f"fire_{precision}{suffix}"] = time.perf_counter() - t0
    return seconds


@contextlib.contextmanager
def _pair_once_below(below):
    """``simulation.PAIR_ONCE_CUDA_BELOW`` set to ``below`` (None: as it is) while inside."""
    saved = simulation.PAIR_ONCE_CUDA_BELOW
    if below is not None:
        simulation.PAIR_ONCE_CUDA_BELOW = below
    try:
        yield
    finally:
        simulation.PAIR_ONCE_CUDA_BELOW = saved
