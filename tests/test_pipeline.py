"""The pipeline's stages against their contracts (issue 4): cure reaches its tolerance, the
cut keeps exactly the particles in the rotated rectangle, a chain's stress is what its
springs predict, delta against hand values, the job's HDF5 round trip, the CLI and the
README example."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import grfsim
from grfsim import Body, InputError, Scene, isotropy, stages
from grfsim.results import read_job_result
from grfsim.scene import Cure, Cut
from grfsim.scene import Test as TestSpec

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "examples" / "tiny.toml"


@pytest.fixture(scope="module")
def tiny_result():
    return grfsim.run(Scene.from_file(TINY), device="cpu")


# ---- cure ---------------------------------------------------------------------------------------
def test_cure_reaches_its_tolerance_float64(tiny_result):
    """A small GRF body cured in float64 meets both tolerances (checked on the body it returns)."""
    body = tiny_result.bodies["fill"]
    spec = Cure(max_steps=40_000, ke_tolerance=1e-10, speed_tolerance=1e-6)
    cured, info = stages.cure(body, spec, device="cpu", precision="float64")
    assert info.reason == "tolerance", info.reason
    u = info.units
    v = np.linalg.norm(cured.velocity, axis=1)
    ke = 0.5 * np.sum(cured.masses() * v**2) / cured.n / (u["m0"] * (u["D0"] * u["omega0"]) ** 2)
    assert ke < spec.ke_tolerance
    assert v.max() / (u["D0"] * u["omega0"]) < spec.speed_tolerance
    assert info.steps < spec.max_steps


def test_cure_reports_step_limit():
    body = tiny_body()
    _, info = stages.cure(body, Cure(max_steps=10, check_every=10), device="cpu")
    assert info.reason == "step_limit" and not info.cured and info.steps == 10


def tiny_body() -> Body:
    s = Scene.from_file(TINY)
    _, body = stages.fill(s, device="cpu")
    return body


# ---- cut ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("angle", [0.0, 30.0, 60.0, 90.0, 137.0])
def test_cut_keeps_exactly_the_rotated_rectangle(angle):
    body = tiny_body()
    w, h = 7.0, 11.0
    (spec,) = stages.cut(body, Cut(angles=[angle], width=w, height=h))
    m = body.masses()
    c = (body.position * m[:, None]).sum(0) / m.sum()
    # brute force, written independently: the rectangle's axes in the body's frame
    th = math.radians(angle)
    ex = np.array([math.cos(th), -math.sin(th)])  # body direction that becomes the specimen's x
    ey = np.array([math.sin(th), math.cos(th)])
    want = [i for i in range(body.n) if abs((body.position[i] - c) @ ex) <= w / 2 and
            abs((body.position[i] - c) @ ey) <= h / 2]
    assert list(spec.meta["source_index"]) == want
    # the specimen is the same particles moved rigidly: all pair distances kept
    src = body.position[want]
    d0 = np.linalg.norm(src[:, None] - src[None], axis=-1)
    d1 = np.linalg.norm(spec.position[:, None] - spec.position[None], axis=-1)
    np.testing.assert_allclose(d1, d0, atol=1e-9)
    np.testing.assert_array_equal(spec.radius, body.radius[want])


def test_cut_too_big_names_the_field():
    with pytest.raises(InputError, match="cut.width"):
        stages.cut(tiny_body(), Cut(angles=[0], width=500.0, height=1000.0))


# ---- test stage: a chain ------------------------------------------------------------------------
def chain(n, r, k, beta):
    y = (np.arange(n) - (n - 1) / 2) * 2 * r
    return Body(position=np.c_[np.zeros(n), y], radius=r, mass=1.0, k_c=k, k_t=0.0, c_c=2 * math.sqrt(k), c_t=0.0,
                beta=beta, attraction_ratio=1.0, meta={"angle": 0.0})


def chain_force(closure, n, k, beta):
    """Static force of a chain of n equal touching particles (diameter 1 = D0) between rigid
    walls closed by ``closure``: n-1 pair springs k/2 times the compression band
    0.5 (1 + erf(beta/2 |g|)) (beta combines in series like the stiffnesses) and two wall
    contacts k (no band), all carrying the same F."""
    beta = beta / 2
    def closure_at(F):
        g_wall = F / k
        lo, hi = 0.0, 2 * F / (k / 2) + 1e-12  # band >= 1/2, so |g| <= 2F / k_pair
        for _ in range(200):
            g = 0.5 * (lo + hi)
            lo, hi = (g, hi) if (k / 2) * g * 0.5 * (1 + math.erf(beta * g)) < F else (lo, g)
        return (n - 1) * 0.5 * (lo + hi) + 2 * g_wall
    lo, hi = 0.0, k * closure
    for _ in range(200):
        F = 0.5 * (lo + hi)
        lo, hi = (F, hi) if closure_at(F) < closure else (lo, F)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("beta", [1e4, 50.0])
def test_chain_stress_matches_its_springs(beta):
    """A single row of N equal particles (compression band only) between rigid walls, slowly
    compressed: the stress is the static force of its springs in series over the width 2r.
    beta = 1e4 is a sharp band: sigma = k eps_wall / 2 whatever N; at beta D0 = 50 the band's
    smooth edge softens small gaps (force k g (1 + erf(beta|g|/2)) / 2), which the reference
    solves for exactly."""
    n, r, k = 12, 0.5, 40.0
    res = stages.compression_test([chain(n, r, k, beta)], TestSpec(strain=0.01, samples=40, settle=False),
                                  device="cpu")
    c = res.specimens[0]
    e, s = np.asarray(c.strain_wall), np.asarray(c.stress)
    late = e > 0.004
    want = np.array([chain_force(x * 2 * r * n, n, k, beta) / (2 * r) for x in e[late]])
    if beta > 1e3:
        np.testing.assert_allclose(want, k * e[late] / 2, rtol=1e-3)  # the reference's own limit
    np.testing.assert_allclose(s[late], want, rtol=0.02)
    assert np.all(np.abs(c.lateral_strain) < 1e-9)
    assert res.kinetic_to_work_final < 0.01


# ---- isotropic deviation -----------------------------------------------------------------------
def test_delta_zero_for_identical_curves():
    s = np.linspace(0.1, 2.0, 50)
    assert np.allclose(isotropy.isotropic_deviation(np.vstack([s, s, s])), 0.0)


def test_delta_hand_computed():
    """Two constant curves, 1 and 3: average 2, delta_1 = 100 * 2 * 1 / 3, delta_2 = 100 * 2 * 1 / 5."""
    S = np.vstack([np.full(10, 1.0), np.full(10, 3.0)])
    np.testing.assert_allclose(isotropy.isotropic_deviation(S), [200 / 3, 40.0])
    # a linear pair: s1 = e, s2 = 3e on e in (0, 1]: every term is the same as above
    e = np.linspace(0.01, 1, 7)
    np.testing.assert_allclose(isotropy.isotropic_deviation(np.vstack([e, 3 * e])), [200 / 3, 40.0])


def test_fabric_isotropic_and_lattice():
    """A hexagonal lattice's contact normals at 0, 60, 120 degrees: F = I/2 exactly (2D
    fabric is isotropic for a 6-fold lattice); a square lattice too; a single row: F = diag(1, 0), deviatoric norm sqrt(2) of the mean."""
    from grfsim.fill import close_pack
    from grfsim.regions import make_region

    f = close_pack(make_region({"shape": "rectangle", "min": [0, 0], "max": [40, 40]}), radius=0.5)
    from grfsim.fill import make_body
    from grfsim.pairs import contact_pairs

    F, nc = isotropy.fabric_tensor(make_body(f))  # the contact rule of grfsim.contacts
    assert nc > 2 * f.n
    np.testing.assert_allclose(F, np.eye(2) / 2, atol=0.02)
    row = np.c_[np.arange(10.0), np.zeros(10)]
    F, nc = isotropy.fabric_tensor(row, contact_pairs(row, np.full(10, 0.50001)))
    assert nc == 9 and np.allclose(F, [[1, 0], [0, 0]]) and isotropy.fabric_anisotropy(F) == pytest.approx(math.sqrt(2))


# ---- a whole job, its files and the CLI ------------------------------------------------------------
def test_run_produces_every_stage(tiny_result):
    r = tiny_result
    assert set(r.bodies) == {"fill", "cure"} and r.cure.cured
    assert [s.meta["angle"] for s in r.specimens] == [0.0, 45.0, 90.0]
    assert set(r.isotropic_deviation) == {"0", "45", "90"}
    assert all(np.isfinite(v) and v >= 0 for v in r.isotropic_deviation.values())
    for c in r.test.specimens:
        assert len(c.stress) >= 100 and c.strain_wall[-1] == pytest.approx(0.02, rel=0.02)
        assert np.all(np.isfinite(c.stress))
        assert c.stress[-1] > 0  # compressed
    # quasi-static: by the end of loading the kinetic energy is a few % of the walls' work.  Its
    # peak is set by slips, which in a 75-particle specimen release bursts: 0.16-1.16 of the
    # work so far over the tiny scene's seeds 1-4 (the final ratio: 0.007-0.041)
    assert r.test.kinetic_to_work_final < 0.05


def test_job_hdf5_round_trip(tiny_result, tmp_path):
    path = tmp_path / "job.h5"
    tiny_result.write(path)
    back = read_job_result(path)
    assert back["scene"] == tiny_result.scene.to_dict()
    np.testing.assert_array_equal(back["bodies"]["cure"].position, tiny_result.bodies["cure"].position)
    np.testing.assert_array_equal(back["bodies"]["latest"].radius, tiny_result.body.radius)
    for s in tiny_result.specimens:
        key = f"{s.meta['angle']:g}"
        np.testing.assert_array_equal(back["bodies"][f"specimen/{key}"].position, s.position)
    for c in tiny_result.test.specimens:
        t = back["test"][f"{c.angle:g}"]
        for k in ("strain", "stress", "lateral_strain", "poisson_ratio", "strain_wall"):
            np.testing.assert_array_equal(t[k], getattr(c, k))
    assert back["isotropy"]["isotropic_deviation"] == tiny_result.isotropic_deviation
    for k in ("D0", "m0", "omega0", "seed", "grfsim_version", "device"):
        assert k in back["attrs"]
    # the XDMF sidecar parses and points at datasets that exist
    import h5py

    root = ET.parse(str(path) + ".xdmf").getroot()
    items = [d.text.split(":", 1) for d in root.iter("DataItem")]
    assert items
    with h5py.File(path) as f:
        for fname, ds in items:
            assert fname == "job.h5" and ds in f


def test_stress_strain_json(tiny_result):
    doc = json.loads(json.dumps(tiny_result.stress_strain()))
    assert [s["angle"] for s in doc["specimens"]] == [0, 45, 90]
    assert len(doc["specimens"][0]["strain"]) == len(doc["specimens"][0]["stress"])
    assert doc["isotropic_deviation"] == tiny_result.isotropic_deviation


def test_stage_breakdown_adds_up_to_the_total(tiny_result, tmp_path):
    """Every stage's seconds, with the set-up before them (reading the scene, the device's
    start) and the quality gates after, sum to the job's total within 5%; each dynamic
    stage's particle-steps are the steps it reports times its particles (the plain-rate block
    after it is not counted); its fraction of the plain step rate is rate / plain_rate; the
    same rows reach the JSON, the HDF5 and the service."""
    r = tiny_result
    rows, total = r.breakdown["stages"], r.breakdown["total"]
    assert list(rows) == list(r.seconds) == ["fill", "cure", "cut", "test", "isotropy"]
    staged = sum(row["seconds"] for row in rows.values())
    assert staged + total["setup_seconds"] + total["gates_seconds"] == pytest.approx(total["seconds"], rel=0.05)
    assert total["seconds"] > staged and total["setup_seconds"] >= 0 and total["gates_seconds"] >= 0
    assert rows["cure"]["particle_steps"] == r.cure.steps * r.body.n
    n_spec = sum(s.n for s in r.specimens)
    assert rows["test"]["particle_steps"] == (r.test.steps + r.test.relax.steps) * n_spec
    assert total["particle_steps"] == rows["cure"]["particle_steps"] + rows["test"]["particle_steps"]
    for name in ("cure", "test"):
        row = rows[name]
        assert 0 < row["stepping_seconds"] < row["seconds"]
        # a ratio of two timings: no bound but > 0 is certain (a short plain block timed on a
        # busy machine can be slower than the stage's own stepping, the fraction then above 1)
        assert 0 < row["fraction"] < math.inf and row["rate"] == pytest.approx(row["fraction"] * row["plain_rate"])
    assert rows["fill"]["particle_steps"] == 0 and rows["fill"]["fraction"] is None
    assert json.loads(json.dumps(r.stress_strain()))["breakdown"] == json.loads(json.dumps(r.breakdown))
    r.write(tmp_path / "b.h5", xdmf=False)
    assert json.loads(read_job_result(tmp_path / "b.h5")["attrs"]["breakdown"]) == json.loads(json.dumps(r.breakdown))
    from service.runner import job_summary

    assert job_summary(r)["breakdown"] is r.breakdown


def test_a_job_through_captured_graphs_is_the_plain_jobs(tiny_result, monkeypatch):
    """The GPU's loops (every stage's steps replayed from captured graphs, checks read between
    blocks) give the plain launches' job bit for bit: the cure's steps and body, the settle's
    and the test's steps, every specimen's curves."""
    from grfsim.engine import simulation

    monkeypatch.setattr(simulation, "GRAPHS", True)
    step, captured = simulation.Simulation.step, []

    def counted(sim, n=1):
        out = step(sim, n)
        captured.append(sim.integrator.captured)
        return out
    monkeypatch.setattr(simulation.Simulation, "step", counted)
    graphed = grfsim.run(Scene.from_file(TINY), device="cpu")
    assert max(captured) >= 1  # the steps did replay graphs
    a, b = tiny_result, graphed
    assert (a.cure.steps, a.test.steps, a.test.relax.steps) == (b.cure.steps, b.test.steps, b.test.relax.steps)
    np.testing.assert_array_equal(a.body.position, b.body.position)
    for sa, sb in zip(a.test.specimens, b.test.specimens):
        for key in ("strain", "stress"):
            np.testing.assert_array_equal(np.asarray(getattr(sa, key)), np.asarray(getattr(sb, key)))


def test_start_from_a_body(tiny_result, tmp_path):
    """Cure once, cut and test again from the stored body: the same specimens."""
    path = tmp_path / "cured.h5"
    tiny_result.write(path, xdmf=False)
    doc = Scene.from_file(TINY).to_dict()
    doc["fill"] = {"method": "body", "path": str(path)}
    doc.pop("cure")
    doc.pop("test")
    again = grfsim.run(doc, device="cpu")
    assert again.cure is None and again.test is None
    for a, b in zip(again.specimens, tiny_result.specimens):
        np.testing.assert_array_equal(a.position, b.position)


def test_cli_run_and_plot(tmp_path):
    out = tmp_path / "r.h5"
    p = subprocess.run([sys.executable, "-m", "grfsim.cli", "run", str(TINY), "--out", str(out), "--json",
                        str(tmp_path / "ss.json"), "--plot", str(tmp_path / "ss.svg")],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert "isotropic deviation" in p.stdout
    # the stage breakdown: each dynamic stage's particle-steps and share of the plain step rate, and the total
    assert re.search(r"cure: .*particle-steps at .*% of the plain step rate", p.stdout)
    assert re.search(r"total: +[0-9.]+ s  \[", p.stdout)
    assert out.exists() and (tmp_path / "r.h5.xdmf").exists() and (tmp_path / "ss.svg").stat().st_size > 1000
    assert json.loads((tmp_path / "ss.json").read_text())["specimens"]


def test_cli_bad_scene_names_the_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.read_text().replace("strain = 0.02", "strain = -0.02"))
    p = subprocess.run([sys.executable, "-m", "grfsim.cli", "run", str(bad)], capture_output=True, text=True,
                       cwd=ROOT)
    assert p.returncode == 2 and "test.strain" in p.stderr


def test_readme_example_runs_as_written(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- api-example -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README lost its Python API example"
    code = m.group(1)
    assert len(code.strip().splitlines()) <= 12
    monkeypatch.chdir(ROOT)
    exec(compile(code, "README.md", "exec"), {})


def test_heavy_damping_is_stable_and_dissipative():
    """The thesis code's damping (150 x critical): a dashpot network decays its fastest
    mode about z times faster than one pair, so the step must follow the network's rate
    (bounded by power iteration) or RK2 blows up; with it the energy only falls."""
    from grfsim import Simulation
    from grfsim.stages import THESIS_DAMPING_RATIO, thesis_damping

    body = thesis_damping(tiny_body(), THESIS_DAMPING_RATIO)
    rng = np.random.default_rng(3)
    body.velocity[:] = rng.normal(0, 0.05, body.velocity.shape)
    sim = Simulation(body, device="cpu")
    assert sim.dt_limited_by == "damping"
    single_pair_dt = 1.0 / (float(np.max(body.c_c)) / sim.units.damping)
    assert sim.dt < single_pair_dt  # the network, not one pair, sets the step
    diags = sim.run(600, sample_every=100)
    E = [d.total for d in diags]
    assert all(b <= a + 1e-9 * abs(a) for a, b in zip(E, E[1:])), E


def test_cure_reports_a_body_that_comes_apart():
    """Residual overlap energy with nothing to hold the particles (no attraction, no
    damping) blows a dense body apart: the cure says so instead of returning it as cured."""
    from grfsim.synthetic import dense_random_body

    body = dense_random_body(300, 2, packing=1.6, tension=False, damping_ratio=0.0, seed=4)  # percolating
    _, info = stages.cure(body, Cure(max_steps=3000, accelerator="none", check_every=500), device="cpu")
    assert info.integrity_before.largest_fraction > 0.8  # random centres: a few strays at start
    assert info.fragmented and not info.cured
    assert info.integrity.largest_fraction < 0.5 and "o_max" in info.warning


def test_cured_tiny_body_is_whole(tiny_result):
    assert not tiny_result.cure.fragmented and tiny_result.cure.warning is None
    assert tiny_result.cure.integrity.largest_fraction > 0.99


def test_paper_names_a_body_the_cure_did_not_bring_to_rest():
    """A body whose cure ended at its step limit (as a fixed limit ends the GRF cure of a body
    100x the thesis's) is named in the report beside the deltas, and the experiment's step
    limit grows with the body."""
    from grfsim.experiments.paper import scenes
    from grfsim.experiments.paper_report import cure_warnings
    rep = {"bodies": [{"name": "grf_seed0", "cure": {"cured": False, "reason": "step_limit", "steps": 200000,
                                                      "kinetic_per_particle": 3e-6}},
                      {"name": "cp", "cure": {"cured": True, "reason": "tolerance", "steps": 200}}]}
    w = cure_warnings(rep)
    assert len(w) == 1 and "grf_seed0 was not cured" in w[0] and "cure.max_steps" in w[0]
    assert scenes(1.0)["grf"][0]["cure"]["max_steps"] == 200_000  # the thesis scale keeps the base limit
    assert scenes(100.0)["grf"][0]["cure"]["max_steps"] > 1_000_000


def test_a_test_whose_step_shortens_still_reaches_its_strain(monkeypatch):
    """The engine may shorten dt mid-run (the damping bound refreshed as a body densifies):
    the compression test then runs to the same end time, so the walls reach the strain asked
    for, not the strain of the steps first planned."""
    from grfsim import Simulation
    orig, calls = Simulation.step, {"n": 0}

    def step(self, n_steps=1):
        calls["n"] += 1
        if calls["n"] == 6:  # halve the step once, early in the test
            self.dt /= 2  # (drops the captured graphs)
        return orig(self, n_steps)

    monkeypatch.setattr(Simulation, "step", step)
    res = stages.compression_test([chain(12, 0.5, 40.0, 50.0)], TestSpec(strain=0.01, samples=40, settle=False),
                                  device="cpu")
    e = np.asarray(res.specimens[0].strain_wall)
    assert calls["n"] > 6 and abs(e[-1] - 0.01) < 1e-3 * 0.01


def test_a_cured_body_is_at_rest():
    """Cured means at equilibrium: 5,000 more steps barely move it.  A drag that overdamps the
    body's slowest mode (a fixed ratio of 0.05) stops on the kinetic energy while the body
    still creeps (this 952-particle body: 1.1e-4 r1 rms in the 5,000 steps after; 0.5-1.3%
    of r1 at the thesis's size); the default, critical for that mode, leaves 1.2e-5."""
    from grfsim.experiments.paper import scenes
    from grfsim.scene import Scene

    doc = scenes(0.2, seeds=[0], device="cpu")["grf"][0]
    _, body = stages.fill(Scene.from_dict({k: v for k, v in doc.items() if k not in ("cure", "cut", "test")}),
                          device="cpu")
    cured, info = stages.cure(body, Cure(), device="cpu")
    assert info.cured
    later, _ = stages.cure(cured, Cure(max_steps=5000, ke_tolerance=1e-300, speed_tolerance=1e-300), device="cpu")
    moved = np.sqrt(np.mean(np.sum((later.position - cured.position) ** 2, axis=1)))
    assert moved < 5e-5 * doc["fill"]["r1"]
