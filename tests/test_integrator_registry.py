"""The integrator registry (grfsim.engine.integrators): the methods by name, the errors that
name the field and the registered names, and a toy method (explicit Euler, defined here
only) that runs through the registry without a change to any other file."""

import numpy as np
import pytest
import warp as wp

from grfsim import Body, InputError, Scene, Simulation
from grfsim.engine import integrators
from grfsim.engine.ensemble import Ensemble
from grfsim.kernels.integrate import clock_kernel
from grfsim.kernels.spec import lists_struct, material_struct, walls_struct
from grfsim.scene import Integrator
from grfsim.scene_errors import SceneError


def two_apart(v) -> Body:
    """Two particles 20 D0 apart: no pair, so only the drag acts."""
    return Body(position=np.array([[0.0, 0.0], [10.0, 0.0]]), velocity=np.asarray(v, float), radius=0.25, mass=1.0,
                k_c=2.0, k_t=0.0, c_c=0.0, c_t=0.0, beta=50.0, attraction_ratio=1.5)


def test_the_registry_holds_the_three_methods_and_their_traits():
    assert integrators.names() == ("rk2", "velocity_verlet", "fire")
    assert integrators.names(minimiser=False) == ("rk2", "velocity_verlet")
    assert integrators.names(minimiser=True) == ("fire",)
    fire = integrators.get("fire")
    assert fire is integrators.FIRE and fire.device_step and fire.needs_omega_max
    assert not any(integrators.get(n).device_step for n in ("rk2", "velocity_verlet"))
    assert integrators.get("velocity_verlet").stepper is integrators.VelocityVerlet
    with pytest.raises(ValueError, match="registered already"):
        integrators.register(integrators.Method("rk2", fire.kernels, fire.stepper))


def test_an_unknown_method_names_the_field_and_the_registered_names():
    with pytest.raises(InputError, match=r"integrator\.method: must be 'rk2', 'velocity_verlet' or 'fire', "
                                         r"got 'euler'"):
        Simulation(two_apart([[0, 0], [0, 0]]), device="cpu", method="euler")
    fill = {"method": "grf", "region": {"shape": "disk", "radius": 5.0}}
    with pytest.raises(SceneError, match=r"integrator\.method: must be 'rk2' or 'velocity_verlet'$"):
        Scene.from_dict({"integrator": {"method": "fire"}, "fill": fill})  # a minimiser is no scene's dynamics
    with pytest.raises(SceneError, match=r"cure\.method: must be 'auto', 'damped' or 'fire'$"):
        Scene.from_dict({"cure": {"method": "rk2"}, "fill": fill})
    with pytest.raises(InputError, match=r"integrator\.method: an ensemble runs 'rk2' or 'velocity_verlet'"):
        Ensemble([two_apart([[0, 0], [0, 0]])], device="cpu", method="fire")


# ---- a toy method: explicit Euler, x <- x + dt v, v <- v + dt a(x, v) ----------------------------
def euler_kernels(spec, parts, kernel) -> dict:
    """Full lists only: the accelerations into A, then the update (which reads its own
    particle's A only, so it may write X and V in place)."""
    s, vec = spec.scalar, spec.vec
    Material, Walls, Lists = material_struct(spec.dtype), walls_struct(spec.dim, spec.dtype), lists_struct()
    accel = parts.accel

    @kernel
    def euler_forces(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
                     clock: wp.array(dtype=wp.float64), A: wp.array(dtype=vec)):
        i = wp.tid()
        A[i] = accel(i, X, V, lists, m, walls, 0, s(clock[0]))

    @kernel
    def euler_update(X: wp.array(dtype=vec), V: wp.array(dtype=vec), A: wp.array(dtype=vec), dt: s):
        i = wp.tid()
        X[i] = X[i] + dt * V[i]
        V[i] = V[i] + dt * A[i]

    return {"euler_forces": euler_forces, "euler_update": euler_update, "advance_clock": clock_kernel(spec, kernel)}


class Euler(integrators.Stepper):
    def advance(self, m, state, lists, walls, clock, dt):
        s = self.k.steps

        def launch_one():
            self.launch(s.euler_forces, state.n, [state.x, state.v, lists.struct, state.mat, walls, clock, state.a1])
            self.launch(s.euler_update, state.n, [state.x, state.v, state.a1, self.k.scalar(dt)])
            self.launch(s.advance_clock, clock.shape[0], [clock, wp.float64(dt), state.mat.body_dt])

        self.run(m, launch_one, key=dt)
        return [dt] * m

    def accelerations(self, state, lists, walls, clock, V=None):
        V = state.v if V is None else V
        wp.launch(self.k.steps.euler_forces, state.n, inputs=[state.x, V, lists.struct, state.mat, walls, clock,
                                                              state.a1], device=self.device)
        return state.a1


@pytest.fixture
def euler():
    method = integrators.register(integrators.Method("euler", euler_kernels, Euler))
    yield method
    integrators.METHODS.pop("euler")


def test_a_toy_method_registered_alone_runs_as_theory_says(euler):
    """Under a drag gamma alone, explicit Euler gives v_n = v0 q^n with q = 1 - gamma dt and
    x_n = x0 + dt v0 (1 - q^n) / (1 - q) exactly (RK2 would give q = 1 - gamma dt +
    (gamma dt)^2 / 2); the scene takes the name while it is registered."""
    assert Integrator(method="euler").method == "euler"
    v0 = np.array([[0.1, 0.05], [-0.2, 0.0]])
    body, n = two_apart(v0), 40
    sim = Simulation(body, device="cpu", precision="float64", drag=0.3, method="euler", pair_once=False)
    assert sim.spec.integrator is euler and type(sim.integrator) is Euler
    sim.step(n)
    dt = sim.dt / sim.units.omega0
    q = 1.0 - 0.3 * dt
    assert 1e-3 < 1.0 - q < 0.1  # a step whose Euler and RK2 factors differ by ~1e-4 or more
    np.testing.assert_allclose(sim.velocities(), v0 * q**n, rtol=1e-12)
    np.testing.assert_allclose(sim.positions(), body.position + dt * v0 * (1 - q**n) / (1 - q), rtol=1e-12)
    assert sim.time == pytest.approx(n * dt, rel=1e-14)
    np.testing.assert_allclose(sim.forces(), -0.3 * v0 * q**n, rtol=1e-12)  # the drag on unit masses
    with pytest.raises(InputError, match="an ensemble runs 'rk2', 'velocity_verlet' or 'euler'"):
        Ensemble([body], device="cpu", method="fire")
