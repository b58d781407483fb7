"""RK2 (Heun, SPEC section 3), the default: g1 = F(z), g2 = F(z + dt g1),
z_new = z + dt/2 (g1 + g2)."""
from __future__ import annotations

import warp as wp

from ...kernels.integrate import clock_kernel, rk2_kernels
from .registry import Method
from .stepper import Stepper, gathered_accelerations, pair_pass


def kernels(spec, parts, kernel) -> dict:
    """Full lists: the two fused stages and the clock; each pair once: the clock (the
    stages are the shared gathers, ``gather_stage1`` and ``gather_stage2``)."""
    if spec.pair_once:
        return {"advance_clock": clock_kernel(spec, kernel)}
    stage1, stage2, clock = rk2_kernels(spec, parts.accel, kernel)
    return {"rk2_stage1": stage1, "rk2_stage2": stage2, "advance_clock": clock}


class RK2(Stepper):
    """Two fused kernels a step (four with each pair once: a pair pass before each); the
    walls' force is the mean of its two evaluations.  ``lists`` is the simulation's
    NeighborList."""

    stages = 2
    keeps_acceleration = False  # a1 is a stage buffer, rewritten before it is read

    def advance(self, m: int, state, lists, walls, clock, dt: float) -> list:
        """``walls``: the kernels' Walls struct.  Returns the steps' dts."""
        k, s = self.k, self.k.steps
        if lists.pair_once:
            ins = [state.x, state.v, lists.struct, lists.slots, lists.pair_buffer, state.mat, walls, clock,
                   k.scalar(dt), state.x1, state.v1, state.a1]

            def launch_one():
                pair_pass(self, state, state.x, state.v, lists)
                self.launch(k.gather_stage1, state.n, ins)
                pair_pass(self, state, state.x1, state.v1, lists)
                self.launch(k.gather_stage2, state.n, ins)
                self.launch(s.advance_clock, clock.shape[0], [clock, wp.float64(dt), state.mat.body_dt])
        else:
            ins = [state.x, state.v, lists.struct, state.mat, walls, clock, k.scalar(dt), state.x1, state.v1,
                   state.a1]

            def launch_one():
                self.launch(s.rk2_stage1, state.n, ins)
                self.launch(s.rk2_stage2, state.n, ins)
                self.launch(s.advance_clock, clock.shape[0], [clock, wp.float64(dt), state.mat.body_dt])

        self.run(m, launch_one, key=dt)
        return [dt] * m

    def accelerations(self, state, lists, walls, clock, V=None) -> wp.array:
        """Each particle's acceleration now (into a1: via the first stage with dt = 0), at
        velocities ``V`` (default the state's)."""
        V = state.v if V is None else V
        if lists.pair_once:
            return gathered_accelerations(self, state, lists, walls, clock, state.a1, V)
        ins = [state.x, V, lists.struct, state.mat, walls, clock, self.k.scalar(0.0), state.x1, state.v1, state.a1]
        wp.launch(self.k.steps.rk2_stage1, state.n, inputs=ins, device=self.device)
        return state.a1


METHOD = Method("rk2", kernels, RK2)
