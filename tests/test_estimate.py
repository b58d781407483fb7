"""The work estimate (grfsim.estimate) against real fills, real tests and real bodies: every
figure at or above what the run does, and not so far above that it refuses ordinary jobs;
the limit check names the field, the estimate and the limit."""
import math

import numpy as np
import pytest

from grfsim.errors import LimitError
from grfsim.estimate import ENGINE_BYTES, NETWORK_FACTOR, check, estimate
from grfsim.limits import DEFAULTS, Limits
from grfsim.scene import Scene

DISK16 = {"shape": "disk", "radius": 16.0}


def grf(region, dim=2, **fill):
    return Scene.from_dict({"dimension": dim, "device": "cpu",
                            "fill": {"method": "grf", "region": region, "r1": 1.0, **fill}})


@pytest.mark.parametrize("region,dim,fill", [
    (DISK16, 2, dict(alpha=0.9995, o_max=0.285, max_rejections=10000)),
    (DISK16, 2, dict(alpha=1.0, o_max=0.285, max_rejections=10000)),
    (DISK16, 2, dict(alpha=0.99, o_max=0.285, max_rejections=3000)),
    ({"shape": "rectangle", "min": [0, 0], "max": [30, 20]}, 2, dict(alpha=0.999, o_max=0.1, max_rejections=5000)),
    (DISK16, 2, dict(alpha=0.9995, o_max=0.285, max_rejections=300, rejection_count="consecutive")),
    (DISK16, 2, dict(alpha=0.9995, o_max=0.285, max_rejections=3000, sampling="region")),
    ({"shape": "disk", "radius": 10.0}, 2, dict(alpha=0.95, o_max=0.0, max_rejections=2000)),
    ({"shape": "sphere", "radius": 6.0}, 3, dict(alpha=0.999, o_max=0.2, max_rejections=5000)),
])
def test_grf_estimate_bounds_the_real_fill(region, dim, fill):
    from grfsim.stages import fill as run_fill

    scene = grf(region, dim, **fill)
    est = estimate(scene)
    f, _ = run_fill(scene, device="cpu")
    assert f.n <= est.body <= 5 * f.n, (f.n, est.body)
    assert f.stats.draws <= est.trials <= 2.5 * f.stats.draws, (f.stats.draws, est.trials)


@pytest.mark.parametrize("fill", [{"count": 250}, {"radius": 0.9}])
def test_close_pack_estimate_bounds_the_real_pack(fill):
    from grfsim.stages import fill as run_fill

    scene = Scene.from_dict({"dimension": 2, "fill": {"method": "close_pack", "region": DISK16, **fill}})
    f, _ = run_fill(scene, device="cpu")
    est = estimate(scene)
    assert f.n <= est.body <= 1.5 * f.n, (f.n, est.body)


def small_job(**test):
    return Scene.from_dict({"dimension": 2, "seed": 1, "device": "cpu",
                            "fill": {"method": "grf", "region": {"shape": "disk", "radius": 11.0}, "r1": 1.0,
                                     "alpha": 0.9995, "o_max": 0.285, "max_rejections": 3000},
                            "cut": {"angles": [0, 90], "width": 6.0, "height": 12.0},
                            "test": {"strain": 0.01, "samples": 20, **test}})


@pytest.mark.parametrize("test", [{"settle": False}, {"protocol": "thesis"}, {"wall_speed": 0.02, "settle": False}])
def test_step_estimate_bounds_the_real_test(test):
    """The test's steps from the scene alone (the engine's dt rule on a stand-in body) are
    at or above the steps the test takes, and within a small factor of them."""
    from grfsim.pipeline import run

    scene = small_job(**test)
    est = estimate(scene)
    res = run(scene, device="cpu")
    assert res.test.steps <= est.steps["test"] <= 3 * res.test.steps, (res.test.steps, est.steps)
    assert est.particles >= sum(s.n for s in res.specimens) and est.body >= res.body.n


def test_network_factor_is_above_real_bodies():
    """NETWORK_FACTOR (the dashpot network's rate over one pair's, which the estimate cannot
    compute without the body) is above what the engine finds on real bodies."""
    from grfsim.bands import BandedForce
    from grfsim.engine import Wall, network_damping_rate
    from grfsim.stages import fill as run_fill
    from grfsim.units import units_for

    for scene in (grf(DISK16, alpha=0.9995, o_max=0.285, max_rejections=10000),
                  grf({"shape": "sphere", "radius": 6.0}, 3, alpha=0.999, o_max=0.2, max_rejections=5000)):
        _, b = run_fill(scene, device="cpu")
        u = units_for(b, [None])
        net = network_damping_rate(b, u, BandedForce.bilinear(tension=b.has_tension),
                                   [Wall(point=np.zeros(b.dim), normal=np.eye(b.dim)[1])])
        pair = max(float(np.max(b.c_c)), float(np.max(b.c_t))) / u.damping
        assert 2.0 < net / pair < NETWORK_FACTOR, net / pair


def test_engine_bytes_are_above_a_real_simulation():
    """ENGINE_BYTES bounds the bytes per particle a simulation allocates, with each pair once
    (its half list and pair buffer: the CPU's default) and without."""
    from grfsim import Simulation
    from grfsim.stages import fill as run_fill

    _, b = run_fill(grf(DISK16, alpha=0.9995, o_max=0.285, max_rejections=10000), device="cpu")
    for once in (True, False):
        per = Simulation(b, device="cpu", pair_once=once).bytes_per_particle()
        assert 100 < per <= ENGINE_BYTES[2], (once, per)


TINY = {"dimension": 2, "fill": {"method": "grf", "region": DISK16, "alpha": 0.9995, "max_rejections": 10000},
        "cut": {"angles": [0, 90], "width": 10.0, "height": 20.0}, "test": {"samples": 100}}


def changed(path, value, doc=TINY):
    import copy

    d = copy.deepcopy(doc)
    node = d
    keys = path.split(".")
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    node[keys[-1]] = value
    return Scene.from_dict(d)


@pytest.mark.parametrize("path,value,field,what", [
    ("test.wall_speed", 1e-12, "test.wall_speed", "test steps"),
    ("integrator.steps_per_period", 1e12, "integrator.steps_per_period", "test steps"),
    ("cure", {"max_steps": 10**9}, "cure.max_steps", "cure steps"),
    ("fill.max_rejections", 10**15, "fill.max_rejections", "fill trials"),
    ("fill.r1", 1e-200, "fill.region", "particles"),
    ("fill.region.radius", 1e300, "fill.region", "particles"),
    ("fill", {"method": "close_pack", "region": DISK16, "count": 10**12}, "fill.count", "particles"),
    ("fill", {"method": "close_pack", "region": DISK16, "radius": 1e-9}, "fill.radius", "particles"),
    ("fill", {"method": "grf", "region": {"shape": "disk", "radius": 1e5}, "alpha": 1.0, "max_rejections": 10**12},
     "fill.region", "particles"),
    ("cut.angles", [float(a) for a in range(64)], "cut.angles", "particles"),
    ("cure", {"max_steps": 10**6, "check_every": 1}, "cure.check_every", "bytes"),
])
def test_limit_errors_name_the_field_estimate_and_limit(path, value, field, what):
    limits = Limits(max_particles=5_000, max_steps=1_000_000, max_trials=10**8, max_bytes=200 << 20)
    scene = changed(path, value)
    with pytest.raises(LimitError) as e:
        check(scene, limits)
    err = e.value
    assert err.field == field and what in err.message, str(err)
    assert err.limit is not None and not (err.estimate <= err.limit), (err.estimate, err.limit)
    assert "GRFSIM_MAX_" in err.message


def test_ordinary_jobs_pass_the_default_limits():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    for p in sorted((root / "examples").glob("*.toml")):
        scene = Scene.from_file(p)
        est = check(scene, DEFAULTS)
        assert all(math.isfinite(v) for v in (est.particles, est.trials, est.bytes, *est.steps.values())), p
        assert est.bytes >= est.particles * ENGINE_BYTES[scene.dimension]


def test_a_body_from_an_earlier_job():
    from grfsim.stages import fill as run_fill

    first = grf(DISK16, alpha=0.9995, o_max=0.285, max_rejections=3000)
    _, body = run_fill(first, device="cpu")
    doc = {**TINY, "fill": {"method": "body", "path": "unused.h5"}}
    scene = Scene.from_dict(doc)
    by_body = estimate(scene, body=body)
    by_source = estimate(scene, source=(first, body.n))
    assert by_body.body == by_source.body == body.n
    assert by_body.steps["test"] <= by_source.steps["test"] * 1.5 and by_source.steps["test"] <= by_body.steps["test"] * 3
    assert math.isinf(estimate(scene).body)  # nothing to go by: no bound, and check() refuses it
    with pytest.raises(LimitError):
        check(scene, DEFAULTS)


def test_the_estimate_of_extreme_valid_scenes_is_a_number_or_a_limit_error():
    """Thousands of valid scenes with numbers from 1e-300 to 1e300: every figure is a number
    >= 0 (math.inf where unbounded), never NaN, and check() raises nothing but LimitError."""
    import warnings

    import fuzz
    from grfsim.errors import InputError

    valid = 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no overflow or NaN in the arithmetic either
        for doc in fuzz.numeric_documents(3000, seed=2):
            try:
                scene = Scene.from_dict(doc)
            except InputError:
                continue
            valid += 1
            est = estimate(scene)
            figures = [est.particles, est.body, est.trials, est.bytes, *est.steps.values()]
            assert all(x >= 0 for x in figures), (doc, est)  # (NaN fails this too)
            try:
                check(scene, DEFAULTS)
            except LimitError:
                pass
    assert valid > 1000
