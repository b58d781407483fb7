"""The host side every integrator shares: a step's launches replayed, and the pair pass.

On a GPU, runs of steps replay captured CUDA graphs (a launch costs more host time than a
small body's kernel takes); elsewhere one step's launches are recorded with their arguments
packed (``wp.launch(..., record_cmd=True)``) and replayed."""
from __future__ import annotations

import time

import warp as wp

GRAPH_SIZES = 6  # captured runs of 2^6 = 64, 32, ..., 1 steps


class Stepper:
    """A method's host stepper: ``advance(m, state, lists, walls, clock, dt) -> dts`` (the
    steps' dts for the host's clock; empty where the clock advances on the device),
    ``prime``, ``accelerations``, ``look_ahead`` (the steps it may take: the skin rule's
    look-ahead), ``minimiser_state`` and the checkpoint's ``capture`` / ``restore`` of what
    it keeps on the device.  ``stages``: force evaluations a step that sum into the walls'
    force rows; ``keeps_acceleration``: a1 carries the accelerations from step to step (it
    travels with the state's sort).

    Steps replay from one recorded step's launches, or from captured graphs of 64, 32, ...,
    1 steps that add up to m; both hold the arrays and dt they were made with, so
    ``invalidate`` must follow any change of them."""

    stages = 1
    keeps_acceleration = False
    device_clock = False  # the clock advances by a step kept on the device (FIRE's)

    def __init__(self, k, device: str, graphs: bool, start=None):
        self.k, self.device, self.graphs = k, device, bool(graphs)
        self._cache = {}
        self.captures, self.capture_seconds = 0, 0.0  # graphs captured so far (invalidate drops them)
        self._recorded = None  # (key, launches) of one step, replayed where there are no graphs
        self._recording = None

    # ---- what a method may override --------------------------------------------------------------
    def prime(self, state, lists, walls, clock) -> None:
        pass

    def look_ahead(self, dt: float, device_dt: float) -> tuple:
        """(step, growth a step, cap) for the skin rule's look-ahead (``NeighborList.schedule``):
        a fixed ``dt`` here; ``device_dt``: the step on the device now (FIRE's)."""
        return dt, 1.0, None

    def minimiser_state(self) -> dict | None:
        """A minimiser's state now (FIRE's: ``Fire.fire_state``); None for the dynamics."""
        return None

    def capture(self) -> tuple[dict, dict]:
        """(arrays, scalars) of what the steps change beyond the simulation's state."""
        return {}, {}

    def restore(self, arrays: dict, scalars: dict) -> None:
        pass

    # ---- the replay ------------------------------------------------------------------------------
    def invalidate(self) -> None:
        self._cache = {}
        self._recorded = None

    @property
    def captured(self) -> int:
        return len(self._cache)

    def launch(self, kernel, dim, inputs: list, block_dim: int = 0) -> None:
        """A step's launch: recorded (its arguments packed once) while a step is recorded.
        ``block_dim``: a block reduction's (kernels/fire.py; 0: Warp's default)."""
        opts = {"block_dim": block_dim} if block_dim else {}
        if self._recording is not None:
            self._recording.append(wp.launch(kernel, dim, inputs=inputs, device=self.device, record_cmd=True, **opts))
        else:
            wp.launch(kernel, dim, inputs=inputs, device=self.device, **opts)

    def run(self, m: int, launch_one, key=None) -> None:
        """``key``: what the step's arguments hold beyond the arrays (its dt): a recorded step
        of another key is recorded again."""
        if not self.graphs:
            # one step's launches recorded and replayed: the arguments are packed once, not
            # every step (a small body's CPU step otherwise spends ~13% packing them)
            if self._recorded is None or self._recorded[0] != key:
                self._recording = []
                try:
                    launch_one()
                finally:
                    launches, self._recording = self._recording, None
                self._recorded = (key, launches)
            launches = self._recorded[1]
            for _ in range(m):
                for cmd in launches:
                    cmd.launch()
            return
        while m > 0:
            c = 1 << min(GRAPH_SIZES, m.bit_length() - 1)
            g = self._cache.get(c)
            if g is None:
                t0 = time.perf_counter()
                wp.capture_begin(device=self.device, force_module_load=False)
                try:
                    for _ in range(c):
                        launch_one()
                finally:
                    g = wp.capture_end(device=self.device)
                self._cache[c] = g
                self.captures += 1
                self.capture_seconds += time.perf_counter() - t0
            wp.capture_launch(g)
            m -= c


def pair_pass(stepper: Stepper, state, X, V, lists) -> None:
    """The pair pass of ``pair_once``: each pair's force into the pair buffer, a particle's
    pairs over ``lists.pair_lanes`` threads."""
    stepper.launch(stepper.k.pair_forces, (state.n, lists.pair_lanes),
                   [X, V, lists.half, state.mat, lists.pair_lanes, lists.pair_buffer])


def gathered_accelerations(stepper: Stepper, state, lists, walls, clock, out, V) -> wp.array:
    """With each pair once: the pair pass and each particle's acceleration into ``out``
    (launched now, not recorded)."""
    k = stepper.k
    pair_pass(stepper, state, state.x, V, lists)
    wp.launch(k.gather_accel, state.n, inputs=[state.x, V, lists.struct, lists.slots, lists.pair_buffer, state.mat,
                                               walls, clock, out], device=stepper.device)
    return out
