"""A cured body is at force balance (SPEC section 5): the cure's ``max_force`` is the elastic
residual at the positions it returns, held here against a force sum written from SPEC
section 1 alone; the rounding-floor stop never looks back to the start; and FIRE on the
device steps as a plain host loop of the same rules does."""

import sys

import numpy as np
import pytest
from scipy.special import erf
from scipy.spatial import cKDTree

import grfsim
from grfsim import stages
from grfsim.body import Body
from grfsim.engine import FireParameters, Simulation
from grfsim.engine.setup import default_force
from grfsim.scene import Cure
from grfsim.stages.cure import FLAT_WINDOW, NESTED_PHASES, at_rest, stalled

from fire_reference import host_fire, small_body


def spec_residual(body: Body) -> float:
    """max_i |F_i| (k_c D0) of SPEC section 1's banded bilinear force at zero velocity:
    f_ij = k_c g band(D; 0, r_i + r_j) + k_t g band(D; r_i + r_j, R_i + R_j), constants in
    series, D by the minimum image in a periodic cell."""
    x = np.asarray(body.position, np.float64)
    r = np.asarray(body.radius, np.float64)
    R = np.broadcast_to(np.asarray(body.attraction_radii(), np.float64), r.shape)
    n = body.n

    def per(name):
        return np.broadcast_to(np.asarray(body.material(name), np.float64), (n,))

    cell = getattr(body, "cell", None)
    box = None if cell is None else np.asarray(cell.lengths, np.float64)
    tree = cKDTree(np.mod(x - np.asarray(cell.lo), box) if box is not None else x, boxsize=box)
    i, j = tree.query_pairs(2.0 * R.max() + 0.5, output_type="ndarray").T
    d = x[j] - x[i]
    if box is not None:
        d -= box * np.round(d / box)
    D = np.linalg.norm(d, axis=1)

    def series(a):
        return a[i] * a[j] / (a[i] + a[j])

    kc, kt, beta = series(per("k_c")), series(per("k_t")), series(per("beta"))
    beta = beta / (2.0 * r.min())  # beta is per D0
    rs, Rs = r[i] + r[j], R[i] + R[j]
    g = D - rs
    band_c = 0.5 * (erf(beta * D) - erf(beta * (D - rs)))
    band_t = 0.5 * (erf(beta * (D - rs)) - erf(beta * (D - Rs)))
    f = (kc * g * band_c + kt * g * band_t)[:, None] * d / D[:, None]  # on i, toward j when positive
    F = np.zeros_like(x)
    np.add.at(F, i, f)
    np.add.at(F, j, -f)
    return float(np.max(np.linalg.norm(F, axis=1))) / (float(np.max(body.k_c)) * 2.0 * r.min())


def grf_body(region: dict, alpha: float, max_rejections: int, seed: int) -> Body:
    scene = grfsim.Scene.model_validate({"dimension": 2, "seed": seed, "device": "cpu", "fill": {
        "method": "grf", "region": region, "r1": 1.0, "alpha": alpha, "o_max": 0.285,
        "max_rejections": max_rejections}})
    return stages.fill(scene, device="cpu")[1]


@pytest.fixture(scope="module")
def disk():
    """A body whose speed still falls 4x a check at 1,000 steps, near the floor's allowance: a
    rounding-floor stop must not end its cure there (GRF disk of radius 10, seed 3)."""
    return grf_body({"shape": "disk", "center": [0.0, 0.0], "radius": 10.0}, 0.9995, 10_000, 3)


def test_damped_cure_reaches_force_balance(disk):
    """The default damped cure in float64 stops by its tolerances, the residual among them:
    SPEC's force sum on the returned body is under force_tolerance and equals max_force."""
    spec = Cure()
    out, res = stages.cure(disk, spec, device="cpu", precision="float64")
    assert res.cured and res.reason == "tolerance", (res.reason, res.max_force, res.max_speed)
    independent = spec_residual(out)
    assert independent < spec.force_tolerance
    assert res.max_force == pytest.approx(independent, rel=1e-6)
    assert res.max_speed < spec.speed_tolerance and res.kinetic_per_particle < spec.ke_tolerance
    assert res.history[-1]["max_force"] == res.max_force and res.history[0]["step"] == 0
    assert set(res.phases) >= {"setup", "step_choice", "stepping", "checks", "read_back", "integrity", "rebuilds"}
    assert sum(v for k, v in res.phases.items() if k not in NESTED_PHASES) == pytest.approx(res.seconds, rel=1e-9)
    # the loop's own work, inside its stepping: its rebuilds, each after a look at the motion;
    # no graphs on the CPU
    assert 0 < res.phases["rebuilds"] < res.phases["stepping"]
    assert res.loop["rebuilds"] >= 1 and res.loop["skin_checks"] >= res.loop["rebuilds"]
    assert res.loop["graph_captures"] == 0
    assert res.loop["skin"] == 0.3  # the damped cure's: the scene's integrator.skin


def test_fire_cure_reaches_force_balance_by_both_rules(disk):
    for rules in ("fire", "fire2"):
        spec = Cure(method="fire", fire_rules=rules)
        out, res = stages.cure(disk, spec, device="cpu", precision="float64")
        assert res.cured and res.reason == "tolerance" and res.fire["rules"] == rules
        assert res.loop["skin"] == 0.6  # cure.skin 'auto': FIRE's at least FIRE_SKIN
        assert spec_residual(out) < spec.force_tolerance
        assert res.max_force == pytest.approx(spec_residual(out), rel=1e-6)


def test_periodic_cell_cures_to_force_balance():
    cell = grf_body({"shape": "periodic_box", "min": [0.0, 0.0], "max": [20.0, 20.0]}, 0.999, 5000, 2)
    out, res = stages.cure(cell, Cure(), device="cpu", precision="float64")
    assert res.cured and res.reason == "tolerance"
    assert spec_residual(out) < Cure().force_tolerance
    assert res.max_force == pytest.approx(spec_residual(out), rel=1e-6)


def test_step_limit_says_so_with_its_residual(disk):
    out, res = stages.cure(disk, Cure(max_steps=400), device="cpu", precision="float64")
    assert not res.cured and res.reason == "step_limit"
    assert "not at rest after 400 steps" in res.warning and f"{res.max_force:.3g}" in res.warning


def _history(speeds, forces, ke=1e-12):
    return [{"step": 200 * k, "kinetic_per_particle": ke if k else 0.0, "max_speed": s, "max_force": f,
             "elastic": 0.0} for k, (s, f) in enumerate(zip(speeds, forces))]


def test_rounding_floor_needs_a_flat_window_after_the_start():
    spec = Cure()
    # a cure still falling: speed 0 at the start, then falling fast, 7x the tolerance at the end
    falling = _history([0, 1.6e-2, 6.1e-3, 9.5e-4, 2.3e-4, 7.0e-5], [0, 1e-4, 5e-5, 3e-5, 2e-5, 2e-5])
    assert at_rest(falling, spec) is None
    w = FLAT_WINDOW
    still_falling = _history([0] + [5e-5 * 0.97**k for k in range(2 * w)], [0] + [2e-5 * 0.97**k for k in range(2 * w)])
    assert at_rest(still_falling, spec) is None
    noise = 1 + 0.3 * np.sin(np.arange(2 * w))  # a floor: up and down, no trend
    floor = _history([0] + list(5e-5 * noise), [0] + list(2e-5 * noise))
    assert at_rest(floor, spec) == "rounding_floor"
    too_high = _history([0] + list(5e-5 * noise), [0] + list(2e-4 * noise))  # past 10x the force tolerance
    assert at_rest(too_high, spec) is None
    # ... a floor above the allowance is no rest but a stall (float32's fixed point): the cure
    # stops there instead of stepping to its limit; a residual still falling is no stall
    assert stalled(too_high, spec) and not stalled(floor, spec)
    assert not stalled(_history([0] + [5e-5] * 2 * w, [0] + [2e-3 * 0.97**k for k in range(2 * w)]), spec)
    assert not stalled(_history([0] + [5e-5] * 2 * w, [0] + [2e-4] * 2 * w, ke=1e-6), spec)  # not at rest


def test_a_float32_cure_that_stalls_goes_on_in_float64(monkeypatch, disk):
    """Under precision 'auto' a float32 cure whose residual stalls above the floor's
    allowance goes on in float64 from where it stopped, to the tolerance: one result, its
    steps and history both parts' (the stall is forced here by a tolerance float32 cannot
    reach on this disk); with float32 asked for, it stops there, not cured, and says why."""
    C = sys.modules["grfsim.stages.cure"]

    spec = Cure(force_tolerance=1e-7)
    monkeypatch.setattr(C, "FLOOR_FACTOR", 1.0)  # (the allowance: the tolerance itself)
    monkeypatch.setattr(C, "FLOAT32_FLOOR_ULPS", 0.0)  # (float32 chosen for the disk)
    out, res = stages.cure(disk, spec, device="cpu", precision="float32")
    assert res.precision == "float32, then float64" and res.cured and res.reason in ("tolerance", "rounding_floor")
    assert spec_residual(out) < 1e-7 and res.steps == res.history[-1]["step"]
    steps = [h["step"] for h in res.history]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)
    _, only32 = stages.cure(disk, spec.model_copy(update={"precision": "float32"}), device="cpu", precision="float32")
    assert not only32.cured and only32.reason == "stalled" and "precision = 'float64'" in only32.warning
    assert only32.steps < spec.max_steps


@pytest.mark.parametrize("rules", ["fire", "fire2"])
def test_device_fire_steps_as_a_host_loop_of_its_rules(rules):
    """The device FIRE (sums, rules and step on the device; its steps replayed from one
    recorded step) against tests/fire_reference.py's host loop, and against itself launched
    plainly: to rounding, and bit for bit."""
    body, params, steps = small_body(), FireParameters.named(rules), 300
    runs = []
    for graphs in (True, False):
        sim = Simulation(body, force=default_force(body).without_damping(), device="cpu", precision="float64",
                         method="fire", fire=params, graphs=graphs)
        sim.step(steps)
        runs.append(sim.positions())
    assert sim.integrator.fire_state()["restarts"] > 0  # the rules' both branches ran
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_allclose(runs[0], host_fire(body, steps, params), rtol=0, atol=1e-9)


def test_bonds_from_the_lists_are_the_hosts(disk):
    """The device's bond pairs (the integrity check's graph) are the host cell list's."""
    from grfsim.pairs import contact_pairs

    sim = Simulation(disk, device="cpu", precision="float64")
    i, j = sim.bonded_pairs()
    hi, hj = contact_pairs(disk.position, np.asarray(disk.attraction_radii()) * (1 + 1e-9))
    assert i.size > disk.n
    assert sorted(zip(i.tolist(), j.tolist())) == sorted(zip(np.minimum(hi, hj).tolist(), np.maximum(hi, hj).tolist()))


def test_pieces_counted_on_the_device_are_the_hosts(disk):
    """The integrity check's pieces, labelled on the device (hooking and pointer jumping),
    are scipy's over the host's pairs: one body, a body cut in three with particles on their
    own, and a periodic cell whose bonds cross its seam."""
    from grfsim.integrity import integrity

    x = np.asarray(disk.position, np.float64).copy()
    x[x[:, 0] > 3.0] += [40.0, 0.0]  # a slab apart
    x[x[:, 1] < -4.0] += [0.0, -40.0]  # and a cap: four pieces, the corner of both one
    x[:5] = [[-100.0 - 3.0 * k, 100.0] for k in range(5)]  # five on their own
    split = disk.with_state(x, np.zeros_like(x))
    cell = grf_body({"shape": "periodic_box", "min": [0.0, 0.0], "max": [12.0, 12.0]}, 0.999, 2000, 1)
    for body, pieces in ((disk, 1), (split, 4 + 5), (cell, 1)):
        mine = Simulation(body, device="cpu", precision="float64").integrity()
        assert mine == integrity(body) and mine.components == pieces
    assert integrity(split).isolated_particles == 5


def test_cure_precision_rises_to_float64_where_float32_cannot_hold_balance():
    """float32 places a coordinate x on a grid of ulp(x): at 400 D0 from the origin (the 100x
    thesis body's edge) its forces' rounding passes the rounding floor's allowance."""
    from grfsim.stages.cure import cure_precision

    def body_at(far):
        x = np.array([[0.0, 0.0], [far, 0.0], [far + 1.0, 0.0]])
        return Body(position=x, radius=np.full(3, 0.5), mass=1.0, k_c=1.0, k_t=0.0, beta=50.0)

    assert cure_precision(body_at(40.0), Cure(), "float32") == "float32"
    assert cure_precision(body_at(400.0), Cure(), "float32") == "float64"
    assert cure_precision(body_at(400.0), Cure(precision="float32"), "float32") == "float32"
    assert cure_precision(body_at(40.0), Cure(), "float64") == "float64"


def test_fire_looks_ahead_with_its_own_step(disk, monkeypatch):
    """The skin rule's look-ahead takes FIRE's step as it stands, growing by f_inc a step up
    to dt_max, not dt_max throughout: fewer looks at the motion, and the lists rebuilt at the
    same steps (the first step that moves a particle half the skin), so the same cure bit
    for bit."""
    from grfsim.engine.integrators import fire as fire_module

    spec = Cure(method="fire")
    new_body, new = stages.cure(disk, spec, device="cpu", precision="float64")
    monkeypatch.setattr(fire_module.Fire, "look_ahead", lambda self, dt, device_dt: (self.dt_max, 1.0, None))
    old_body, old = stages.cure(disk, spec, device="cpu", precision="float64")
    assert new.loop["rebuilds"] == old.loop["rebuilds"] and new.steps == old.steps
    np.testing.assert_array_equal(new_body.position, old_body.position)
    assert new.loop["skin_checks"] < old.loop["skin_checks"], (new.loop, old.loop)  # (87 against 99 as written)


def test_steps_within_a_growing_step():
    """steps_within: the geometric steps dt g^k up to the cap, then the cap a step."""
    from grfsim.engine.neighbors import steps_within

    dt, g, cap = 0.1, 1.1, 1.0
    for K in (1, 5, 20, 24, 30, 60):
        T = sum(min(cap, dt * g**k) for k in range(K))
        assert steps_within(T, dt, g, cap) == pytest.approx(K, abs=0.35)
    assert steps_within(0.0, dt, g, cap) == 0.0
