"""FIRE (SPEC section 9): velocity Verlet with FIRE's mixing, a minimiser.  Its rules, state
and step live on the device (kernels/fire.py)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ...kernels import fire
from . import verlet
from .. import readback
from .registry import Method, Start
from .stepper import Stepper


@dataclass
class FireParameters:
    """FIRE's constants: Bitzek et al. 2006's defaults (SPEC section 9), or FIRE 2.0's rules
    (``fire2()``, Guenole et al. 2020 and LAMMPS's ``min_style fire``: a longer delay, alpha
    from 0.25, a least step, half a step back on a step uphill, no shrink in the first
    n_min steps).  dt_max (and dt_min) are set from the dynamic step and the network's
    stability bound."""

    n_min: int = 5  # steps with P > 0 before dt grows (FIRE 2.0's N_delay)
    f_inc: float = 1.1
    f_dec: float = 0.5
    alpha_start: float = 0.1
    f_alpha: float = 0.99
    dt_max_factor: float = 10.0  # dt_max = this x the dynamic step, within the stability bound
    stability_margin: float = 0.9  # dt_max <= this x 2 / omega_max (the explicit step's bound)
    dt_min_factor: float = 0.0  # the step never shrinks below this x the dynamic step
    half_step_back: bool = False  # on P <= 0: x <- x - dt/2 v before v <- 0
    initial_delay: bool = False  # on P <= 0 within the first n_min steps: keep dt and alpha

    @classmethod
    def fire2(cls) -> "FireParameters":
        return cls(n_min=20, alpha_start=0.25, dt_min_factor=0.02, half_step_back=True, initial_delay=True)

    @classmethod
    def named(cls, rules: str) -> "FireParameters":
        return cls.fire2() if rules == "fire2" else cls()


def kernels(spec, parts, kernel) -> dict:
    """Velocity Verlet's (the kick, the clock) and FIRE's sums, decision and mixing drift."""
    return {**verlet.kernels(spec, parts, kernel), **fire.fire_kernels(spec, parts.law, kernel)}


class Fire(Stepper):
    """Velocity Verlet on the (undamped) forces; before each step but the first, with
    P = F . v over the body: P > 0: v <- (1 - alpha) v + alpha |v| F / |F|, and after n_min
    such steps in a row dt <- min(dt f_inc, dt_max), alpha <- alpha f_alpha; P <= 0:
    (FIRE 2.0: x <- x - dt/2 v), v <- 0, dt <- max(dt f_dec, dt_min), alpha <- alpha_start.
    The sums, the decision and the step live on the device: no host read a step, so steps
    replay from graphs like the other integrators'.  ``fire_state()`` reads the state back
    (at checks)."""

    stages = 1
    keeps_acceleration = True
    device_clock = True  # the clock advances by FIRE's own step, on the device

    def __init__(self, k, device: str, graphs: bool, start: Start):
        super().__init__(k, device, graphs, start)
        self.kick = verlet.Kick(self)
        dt, omega_max = start.dt, start.omega_max
        p = self.p = start.params or FireParameters()
        bound = p.stability_margin * 2.0 / omega_max if omega_max > 0 else math.inf
        self.dt_max = min(p.dt_max_factor * dt, bound)
        self.dt_min = min(p.dt_min_factor * dt, self.dt_max)
        self.tb = fire.block_size(device)
        st = [0.0] * fire.N_STATE
        st[fire.ST_DT], st[fire.ST_ALPHA], st[fire.ST_FMAX2] = min(dt, self.dt_max), p.alpha_start, math.inf
        self.state = wp.array(st, dtype=wp.float64, device=device)
        prm = [0.0] * fire.N_PARAMS
        for slot, value in ((fire.P_DT_MAX, self.dt_max), (fire.P_DT_MIN, self.dt_min), (fire.P_F_INC, p.f_inc),
                            (fire.P_F_DEC, p.f_dec), (fire.P_ALPHA_START, p.alpha_start),
                            (fire.P_F_ALPHA, p.f_alpha), (fire.P_N_DELAY, p.n_min),
                            (fire.P_HALF_STEP_BACK, float(p.half_step_back)),
                            (fire.P_INITIAL_DELAY, float(p.initial_delay))):
            prm[slot] = value
        self.params = wp.array(prm, dtype=wp.float64, device=device)
        self.coef = wp.zeros(fire.N_COEF, dtype=wp.float64, device=device)
        self.partial = None

    def prime(self, state, lists, walls, clock) -> None:
        self.kick.prime(state, lists, walls, clock)

    def accelerations(self, state, lists, walls, clock, V=None) -> wp.array:
        return self.kick.accelerations(state, lists, walls, clock, V)

    def advance(self, m: int, state, lists, walls, clock, dt: float) -> list:
        k, s, tb = self.k, self.k.steps, self.tb
        nb = fire.blocks(state.n, self.device)
        if self.partial is None:
            self.partial = wp.zeros(nb, dtype=wp.types.vector(4, wp.float64), device=self.device)
        h = k.scalar(0.0)  # (the kick reads FIRE's step on the device)

        def launch_one():
            self.launch(s.fire_sums, (nb, tb), [state.v, state.a1, state.mat, state.n, tb, self.partial], tb)
            self.launch(s.fire_decide, (1, tb), [self.partial, nb, tb, self.state, self.params, state.mat,
                                                 self.coef], tb)
            self.launch(s.fire_drift, state.n, [state.x, state.v, state.a1, state.mat, self.coef, state.v1])
            self.kick(state, lists, walls, clock, h)
            self.launch(s.advance_clock, clock.shape[0], [clock, wp.float64(0.0), state.mat.body_dt])

        self.run(m, launch_one, key="fire")
        return []

    def fire_state(self) -> dict:
        """FIRE's state now: dt (non-dimensional), alpha, steps, restarts (steps uphill), and
        the largest |F_i| at the start of the last step (non-dimensional)."""
        st = readback.read(self, "_host", self.state)
        return {"dt": float(st[fire.ST_DT]), "alpha": float(st[fire.ST_ALPHA]), "steps": int(st[fire.ST_STEPS]),
                "restarts": int(st[fire.ST_RESTARTS]), "max_force": math.sqrt(float(st[fire.ST_FMAX2]))}

    def minimiser_state(self) -> dict:
        return self.fire_state()

    def look_ahead(self, dt: float, device_dt: float) -> tuple:
        """FIRE's step now, growing by at most f_inc a step up to dt_max (it was dt_max at every
        look: FIRE starts at the dynamic step, a tenth of it, and halves it on each restart)."""
        return device_dt, self.p.f_inc, self.dt_max

    def capture(self) -> tuple[dict, dict]:
        return {"fire_state": self.state.numpy()}, {"dt_max": self.dt_max, "dt_min": self.dt_min}

    def restore(self, arrays: dict, scalars: dict) -> None:
        wp.copy(self.state, wp.array(np.ascontiguousarray(arrays["fire_state"]), dtype=wp.float64, device=self.device))
        self.dt_max, self.dt_min = scalars["dt_max"], scalars["dt_min"]


METHOD = Method("fire", kernels, Fire, device_step=True, minimiser=True, needs_omega_max=True)
