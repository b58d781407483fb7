"""Velocity Verlet: one force evaluation a step, the dashpots seeing the half-step velocity
(``kernels.integrate.vv_kernels``).  Its kick, its priming and its force evaluation are one
part (``Kick``) that FIRE's stepper holds too."""
from __future__ import annotations

import warp as wp

from ...kernels.integrate import clock_kernel, drift_kernel, vv_kernels
from .registry import Method
from .stepper import Stepper, gathered_accelerations, pair_pass


def kernels(spec, parts, kernel) -> dict:
    """Full lists: the drift, the kick, a force evaluation and the clock; each pair once:
    the clock and the drift (the kick is the shared ``gather_kick``)."""
    if spec.pair_once:
        return {"advance_clock": clock_kernel(spec, kernel), "vv_drift": drift_kernel(spec, kernel)}
    drift, kick, force_eval = vv_kernels(spec, parts.accel, kernel)
    return {"vv_drift": drift, "vv_kick": kick, "force_eval": force_eval, "advance_clock": clock_kernel(spec, kernel)}


class Kick:
    """Velocity Verlet's second half and its force evaluations, launched through
    ``stepper`` (recorded while it records a step).  ``a1`` carries the accelerations from
    step to step: ``prime`` fills it at the start."""

    def __init__(self, stepper: Stepper):
        self.stepper = stepper

    def prime(self, state, lists, walls, clock) -> None:
        st = self.stepper
        if lists.pair_once:
            gathered_accelerations(st, state, lists, walls, clock, state.a1, state.v)
            return
        wp.launch(st.k.steps.force_eval, state.n, inputs=[state.x, state.v, lists.struct, state.mat, walls, clock,
                                                          state.a1], device=st.device)

    def __call__(self, state, lists, walls, clock, h) -> None:
        """a <- a(x, v'), v <- v' + dt/2 a (the half-step velocities in v1)."""
        st = self.stepper
        k = st.k
        if lists.pair_once:
            pair_pass(st, state, state.x, state.v1, lists)
            st.launch(k.gather_kick, state.n, [state.x, state.v1, lists.struct, lists.slots, lists.pair_buffer,
                                               state.mat, walls, clock, h, state.v, state.a1])
        else:
            st.launch(k.steps.vv_kick, state.n, [state.x, state.v1, lists.struct, state.mat, walls, clock, h,
                                                 state.v, state.a1])

    def accelerations(self, state, lists, walls, clock, V=None) -> wp.array:
        """Each particle's acceleration now (into v1, free outside a step: a1 is carried), at
        velocities ``V`` (default the state's)."""
        st = self.stepper
        V = state.v if V is None else V
        if lists.pair_once:
            return gathered_accelerations(st, state, lists, walls, clock, state.v1, V)
        wp.launch(st.k.steps.force_eval, state.n, inputs=[state.x, V, lists.struct, state.mat, walls, clock,
                                                          state.v1], device=st.device)
        return state.v1


class VelocityVerlet(Stepper):
    """v' = v + dt/2 a, x <- x + dt v' (the drift); then the kick."""

    stages = 1
    keeps_acceleration = True

    def __init__(self, k, device: str, graphs: bool, start=None):
        super().__init__(k, device, graphs, start)
        self.kick = Kick(self)

    def prime(self, state, lists, walls, clock) -> None:
        self.kick.prime(state, lists, walls, clock)

    def accelerations(self, state, lists, walls, clock, V=None) -> wp.array:
        return self.kick.accelerations(state, lists, walls, clock, V)

    def advance(self, m: int, state, lists, walls, clock, dt: float) -> list:
        s = self.k.steps
        h = self.k.scalar(dt)

        def launch_one():
            self.launch(s.vv_drift, state.n, [state.x, state.v, state.a1, state.mat, h, state.v1])
            self.kick(state, lists, walls, clock, h)
            self.launch(s.advance_clock, clock.shape[0], [clock, wp.float64(dt), state.mat.body_dt])

        self.run(m, launch_one, key=dt)
        return [dt] * m


METHOD = Method("velocity_verlet", kernels, VelocityVerlet)
