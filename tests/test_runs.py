"""Long runs (issue 34): a stage's trajectory (HDF5 frames with an XDMF temporal collection)
and its checkpoints, from which a run killed at a random step resumes to the result of a
run never stopped, bit for bit on the CPU in float64 (grfsim.runfiles)."""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

import grfsim
from grfsim import InputError, Scene
from grfsim.results import read_job_result
from grfsim.runfiles import RunFiles, read_checkpoint

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "examples" / "tiny.toml"


def tiny(**over) -> dict:
    d = Scene.from_file(TINY).to_dict()
    d["precision"] = "float64"
    d.update(over)
    return d


def cure_only(**over) -> Scene:
    d = tiny(**over)
    for k in ("cut", "test"):
        d.pop(k)
    d["cure"] = {"max_steps": 1600, "check_every": 200}
    return Scene.from_dict(d)


def xdmf_frames(path: Path):
    """(time, [(hdf5 path, start row, count)]) per grid of an XDMF temporal collection."""
    root = ET.parse(path).getroot()
    coll = root.find("Domain/Grid")
    assert coll.get("CollectionType") == "Temporal"
    out = []
    for g in coll.findall("Grid"):
        n = int(g.find("Topology").get("NumberOfElements"))
        refs = []
        for slab in g.iter("DataItem"):
            if slab.get("ItemType") == "HyperSlab":
                sel, src = slab.findall("DataItem")
                start, stride, count = np.array(sel.text.split(), int).reshape(3, 3)
                dims = tuple(map(int, src.get("Dimensions").split()))
                refs.append((src.text.strip(), int(start[0]), tuple(count), dims))
        out.append((float(g.find("Time").get("Value")), n, refs))
    return out


def test_a_cures_trajectory_opens_and_its_xdmf_points_at_every_frame(tmp_path):
    scene = cure_only(output={"every": 400})
    res = grfsim.run(scene, device="cpu", files=RunFiles(tmp_path, scene.output))
    plain = grfsim.run(cure_only(), device="cpu")
    # the frames read the state and change nothing: the cure is the run without [output], bit for bit
    assert np.array_equal(res.body.position, plain.body.position)
    assert np.array_equal(res.body.velocity, plain.body.velocity)
    with h5py.File(tmp_path / "trajectory.h5", "r") as f:
        g = f["cure"]
        steps, times = g["step"][()], g["time"][()]
        F, n, dim = g["position"].shape
        assert (n, dim) == res.body.position.shape
        assert steps[0] == 0 and steps[-1] == res.cure.steps and np.all(np.diff(steps) >= 400)
        assert np.all(np.diff(times) > 0)
        for name in ("velocity", "force"):
            assert g[name].shape == (F, n, dim) and g[name].compression == "gzip" and g[name].maxshape[0] is None
        # the last frame is the cured body (the body's order, user units)
        assert np.array_equal(g["position"][-1], res.body.position)
        frames = xdmf_frames(tmp_path / "trajectory.cure.xdmf")
        assert len(frames) == F
        for i, (t, nn, refs) in enumerate(frames):
            assert t == times[i] and nn == n
            assert {r[0] for r in refs} == {f"trajectory.h5:/cure/{d}" for d in ("position", "velocity", "force")}
            for ref, start, count, dims in refs:
                ds = f[ref.split(":", 1)[1]]
                assert dims == ds.shape and start == i < ds.shape[0] and count == (1, n, dim)


def test_output_fields_are_validated():
    with pytest.raises(InputError, match="output.every"):
        Scene.from_dict(tiny(output={"every": 0}))
    with pytest.raises(InputError, match="output.every_seconds"):
        Scene.from_dict(tiny(output={"every_seconds": -1.0}))
    with pytest.raises(InputError, match="output.checkpoint_every_seconds"):
        Scene.from_dict(tiny(output={"checkpoint_every_seconds": 0}))
    with pytest.raises(InputError, match="output.checkpoint_every"):
        Scene.from_dict(tiny(output={"checkpoint_every": 1 << 31}))


def _cli(*args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "grfsim.cli", "run", "--quiet", *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _resumed(stderr: str) -> dict:
    """{stage key: step} of the stages a run said it continued."""
    out = {}
    for line in stderr.splitlines():
        key, sep, rest = line.partition(": resumed at step ")
        if sep:
            out[key] = int(rest.split()[0])
    return out


def _kill_mid(proc, ckpt: Path, rng) -> int:
    """SIGKILL ``proc`` a random moment after ``ckpt`` first holds a checkpoint short of its
    stage's end; the checkpoint's step then."""
    while True:
        assert proc.poll() is None, proc.communicate()
        if ckpt.exists():
            _, _, host = read_checkpoint(ckpt)
            if host["done"] < host["total"]:
                break
        time.sleep(0.02)
    time.sleep(rng.uniform(0.0, 0.4))
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return host["done"]


def test_a_trajectory_damaged_in_a_stage_keeps_the_stages_before(tmp_path):
    """A kill in the middle of an append can leave the HDF5 file unreadable: the stage's
    truncate puts it aside and puts back the copy kept as the stage began, so the earlier
    stages' frames survive (before, the whole file went aside)."""
    from grfsim.runfiles import Trajectory

    path = tmp_path / "trajectory.h5"
    frame = {"position": np.zeros((3, 2)), "velocity": np.ones((3, 2)), "force": np.zeros((3, 2))}
    cure = Trajectory(path, "cure")
    for step in (0, 500, 1000):
        cure.append(step, 0.1 * step, frame, radius=np.ones(3))
    test = Trajectory(path, "test")
    test.truncate(None)
    test.keep()
    for step in (0, 500):
        test.append(step, 0.1 * step, frame, radius=np.ones(3))
    with open(path, "r+b") as f:  # the superblock's signature gone: h5py cannot open it
        f.write(b"\0" * 8)
    test.truncate(500)
    assert list(tmp_path.glob("trajectory.h5.damaged-*"))
    with h5py.File(path, "r") as f:
        assert f["cure"]["step"][()].tolist() == [0, 500, 1000] and "test" not in f
    assert not test.xdmf_path.exists() and cure.xdmf_path.exists()
    test.append(600, 60.0, frame, radius=np.ones(3))  # the stage goes on from its checkpoint
    with h5py.File(path, "r") as f:
        assert f["test"]["step"][()].tolist() == [600]


def test_a_cure_and_a_test_killed_at_random_steps_resume_bit_for_bit(tmp_path):
    d = tiny(output={"every": 500, "checkpoint_every": 600})
    # (tolerances it never meets: the cure runs to its step limit)
    d["cure"] = {"max_steps": 6000, "ke_tolerance": 1e-30, "force_tolerance": 1e-30}
    scene = Scene.from_dict(d)
    (tmp_path / "scene.json").write_text(json.dumps(scene.to_dict()))
    run = tmp_path / "run"
    rng = random.Random()
    first = _cli(str(tmp_path / "scene.json"), "--run-dir", str(run))
    at_cure = _kill_mid(first, run / "checkpoints" / "cure.h5", rng)
    second = _cli("--resume", str(run))
    at_test = _kill_mid(second, run / "checkpoints" / "test.h5", rng)
    resumed = _resumed(second.stderr.read())
    assert at_cure <= resumed["cure"] < 6000  # the cure went on from its last checkpoint, not from the fill
    last = _cli("--resume", str(run), "--accept-warnings", "--out", str(tmp_path / "b.h5"), "--json", str(tmp_path / "b.json"))
    out, err = last.communicate()
    assert last.returncode == 0, err
    resumed = _resumed(err)
    assert resumed["cure"] == 6000 and resumed["settle"] > 0 and at_test <= resumed["test"]
    ref = grfsim.run(scene, device="cpu")  # never stopped, no run folder
    got = read_job_result(tmp_path / "b.h5")
    for stage in ("fill", "cure"):
        assert np.array_equal(got["bodies"][stage].position, ref.bodies[stage].position), (stage, at_cure)
        assert np.array_equal(got["bodies"][stage].velocity, ref.bodies[stage].velocity), (stage, at_cure)
    doc = json.loads((tmp_path / "b.json").read_text())
    for spec, c in zip(doc["specimens"], ref.test.specimens):
        for k in ("strain", "stress", "strain_wall", "lateral_strain", "time"):
            assert np.array_equal(np.asarray(spec[k], float), getattr(c, k)), (k, at_test)
    assert ref.cure.steps == 6000 and 0 < at_cure < 6000 and 0 < at_test < ref.test.steps
    with h5py.File(run / "trajectory.h5", "r") as f:  # the frames re-run after a resume replace the lost ones
        for key in ("cure", "settle", "test"):
            assert np.all(np.diff(f[key]["step"][()]) > 0), key


def test_the_estimate_bounds_the_trajectory_and_the_limit_refuses_it(tmp_path):
    from grfsim.estimate import check, estimate
    from grfsim.errors import LimitError
    from grfsim.limits import Limits

    scene = cure_only(output={"every": 400})
    est = estimate(scene)
    assert estimate(cure_only()).output_bytes == 0.0
    res = grfsim.run(scene, device="cpu", files=RunFiles(tmp_path, scene.output))
    with h5py.File(tmp_path / "trajectory.h5", "r") as f:
        written = sum(f["cure"][k].size * 8 for k in ("position", "velocity", "force"))
    assert res.body.n <= est.body and written <= est.output_bytes
    with pytest.raises(LimitError, match="output.every.*GRFSIM_MAX_OUTPUT_BYTES"):
        check(scene, Limits(max_output_bytes=int(est.output_bytes) - 1))


def test_the_reader_gives_the_frames_back(tmp_path):
    from grfsim.results import read_checkpoint_summary, read_trajectory

    scene = cure_only(output={"every": 800, "checkpoint_every": 800})
    res = grfsim.run(scene, device="cpu", files=RunFiles(tmp_path, scene.output))
    tr = read_trajectory(tmp_path, "cure")
    assert tr["step"].tolist() == [0, 800, 1600] and tr["position"].shape == (3,) + res.body.position.shape
    assert np.array_equal(tr["radius"], res.body.radius)
    ck = read_checkpoint_summary(tmp_path / "checkpoints" / "cure.h5")
    assert ck["done"] == ck["total"] == ck["step_count"] == 1600
    assert [h["step"] for h in ck["stage"]["history"]] == [h["step"] for h in res.cure.history]
    # a checkpoint resumes only the stage it was taken from: another fill is refused
    other = cure_only(seed=2, output={"every": 800})
    with pytest.raises(grfsim.GrfsimError, match="cannot be resumed"):
        grfsim.run(other, device="cpu", files=RunFiles(tmp_path, other.output, resume=True))


PERIODIC = {"method": "grf", "region": {"shape": "periodic_box", "min": [0, 0], "max": [16, 16]}, "r1": 1.0,
            "alpha": 0.999, "o_max": 0.285, "max_rejections": 2000}


@pytest.mark.parametrize("periodic", [False, True])
def test_a_fire_cure_stopped_mid_way_resumes_bit_for_bit(tmp_path, periodic):
    """FIRE's device state (dt, alpha, its counters), velocity Verlet's carried accelerations,
    the device clock and (in a periodic cell) the images crossed come back with the
    checkpoint: a cure stopped as SIGTERM stops it (a checkpoint at the next sample, then
    ``Stopped``) resumes to the uninterrupted result."""
    from grfsim.runfiles import Stopped

    d = cure_only(output={"checkpoint_every": 400}).to_dict()
    d["cure"].update(method="fire", ke_tolerance=1e-300, force_tolerance=1e-300)
    if periodic:
        d["fill"] = PERIODIC
    scene = Scene.from_dict(d)
    files = RunFiles(tmp_path, scene.output)

    def progress(stage, done, total):
        if stage == "cure" and done >= 700:
            files.terminate = True  # what the CLI's SIGTERM handler sets

    with pytest.raises(Stopped):
        grfsim.run(scene, device="cpu", files=files, progress=progress)
    stopped_at = read_checkpoint(tmp_path / "checkpoints" / "cure.h5")[2]["done"]
    again = RunFiles(tmp_path, scene.output, resume=True)
    res = grfsim.run(scene, device="cpu", files=again)
    ref = grfsim.run(scene, device="cpu")
    assert again.resumed == [("cure", stopped_at)] and 700 <= stopped_at < 1600 and ref.cure.method == "fire"
    assert np.array_equal(res.body.position, ref.body.position)
    assert np.array_equal(res.body.velocity, ref.body.velocity)
    assert res.cure.fire == ref.cure.fire and res.cure.history == ref.cure.history
    assert (res.body.cell is not None) == periodic


def test_sigterm_writes_a_checkpoint_and_exits_143(tmp_path):
    d = cure_only(output={"checkpoint_every": 200}).to_dict()
    d["cure"].update(max_steps=200_000, ke_tolerance=1e-300, force_tolerance=1e-300, speed_tolerance=1e-300)
    (tmp_path / "scene.json").write_text(json.dumps(d))
    run = tmp_path / "run"
    proc = _cli(str(tmp_path / "scene.json"), "--run-dir", str(run))
    ckpt = run / "checkpoints" / "cure.h5"
    while not ckpt.exists():
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and f"grfsim run --resume {run}" in err, err
    host = read_checkpoint(ckpt)[2]
    assert 200 <= host["done"] < host["total"] == 200_000
