"""RK2 (Heun, SPEC section 3) behind one ``advance``: two fused kernels and the device clock
a step; on a GPU, runs of steps replay captured CUDA graphs (a launch costs more host time
than a small body's kernel takes)."""
from __future__ import annotations

import warp as wp

from ..kernels import EngineKernels

GRAPH_SIZES = 6  # captured runs of 2^6 = 64, 32, ..., 1 steps


class RK2:
    """``advance(m, ...)`` launches m steps with no checks in between.  With ``graphs`` the
    steps replay captured graphs of 64, 32, ..., 1 steps that add up to m; a graph holds the
    arrays and dt it was captured with, so ``invalidate`` must follow any change of them."""

    def __init__(self, k: EngineKernels, device: str, graphs: bool):
        self.k, self.device, self.graphs = k, device, bool(graphs)
        self._cache = {}

    def invalidate(self) -> None:
        self._cache = {}

    @property
    def captured(self) -> int:
        return len(self._cache)

    def _launch_one(self, state, lists, walls, clock, dt: float) -> None:
        k, dev = self.k, self.device
        ins = [state.x, state.v, lists, state.mat, walls, clock, k.scalar(dt), state.x1, state.v1, state.a1]
        wp.launch(k.rk2_stage1, state.n, inputs=ins, device=dev)
        wp.launch(k.rk2_stage2, state.n, inputs=ins, device=dev)
        wp.launch(k.advance_clock, 1, inputs=[clock, wp.float64(dt)], device=dev)

    def advance(self, m: int, state, lists, walls, clock, dt: float) -> None:
        """``lists`` and ``walls``: the kernels' Lists and Walls structs."""
        if not self.graphs:
            for _ in range(m):
                self._launch_one(state, lists, walls, clock, dt)
            return
        while m > 0:
            c = 1 << min(GRAPH_SIZES, m.bit_length() - 1)
            g = self._cache.get(c)
            if g is None:
                wp.capture_begin(device=self.device, force_module_load=False)
                try:
                    for _ in range(c):
                        self._launch_one(state, lists, walls, clock, dt)
                finally:
                    g = wp.capture_end(device=self.device)
                self._cache[c] = g
            wp.capture_launch(g)
            m -= c
