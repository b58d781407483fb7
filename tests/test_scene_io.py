"""Scene documents, HDF5 round trips and the fill command line."""
import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from grfsim import InputError
from grfsim.results import load_body
from grfsim.scene import Scene

BASE = {"dimension": 2, "fill": {"method": "grf", "region": {"shape": "disk", "radius": 10.0},
                                 "max_rejections": 200}}


def with_(path, value):
    d = json.loads(json.dumps(BASE))
    node = d
    keys = path.split(".")
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    node[keys[-1]] = value
    return d


@pytest.mark.parametrize("path,value,field", [
    ("fill.alpha", 0.0, "fill.alpha"),
    ("fill.alpha", 1.5, "fill.alpha"),
    ("fill.o_max", 1.0, "fill.o_max"),
    ("fill.r1", -1.0, "fill.r1"),
    ("fill.max_rejections", -3, "fill.max_rejections"),
    ("fill.region.radius", "big", "fill.region.radius"),
    ("fill.bogus", 1, "fill.bogus"),
    ("material.k_c", -2.0, "material.k_c"),
    ("integrator.steps_per_period", 0, "integrator.steps_per_period"),
    ("cure.background_damping", -0.1, "cure.background_damping"),
    ("cure.background_damping", "fast", "cure.background_damping"),
    ("colour", "red", "colour"),
])
def test_bad_scene_names_the_field(path, value, field):
    with pytest.raises(InputError) as e:
        Scene.from_dict(with_(path, value))
    assert e.value.field == field, str(e.value)


def test_scene_dimension_must_match_region():
    with pytest.raises(InputError, match="2D but dimension is 3"):
        Scene.from_dict({**BASE, "dimension": 3})


def test_scene_toml_and_json_agree(tmp_path):
    (tmp_path / "s.json").write_text(json.dumps(BASE))
    (tmp_path / "s.toml").write_text('dimension = 2\n[fill]\nmethod = "grf"\nmax_rejections = 200\n'
                                     '[fill.region]\nshape = "disk"\nradius = 10.0\n')
    assert Scene.from_file(tmp_path / "s.json") == Scene.from_file(tmp_path / "s.toml")


def test_fill_cli_writes_hdf5_json_and_plot(tmp_path):
    spec = tmp_path / "scene.json"
    spec.write_text(json.dumps(BASE))
    out, js, png = tmp_path / "body.h5", tmp_path / "stats.json", tmp_path / "fill.png"
    r = subprocess.run([sys.executable, "-m", "grfsim.cli", "fill", str(spec), "--out", str(out), "--json", str(js),
                        "--plot", str(png), "--device", "cpu"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    stats = json.loads(js.read_text())["stats"]
    with h5py.File(out) as f:
        assert f["particles/position"].shape == (stats["n"], 2)
        assert f.attrs["seed"] == 0 and f.attrs["device"] == "cpu"
        assert json.loads(f.attrs["scene"])["fill"]["max_rejections"] == 200
        assert f["fill"].attrs["n"] == stats["n"]
        assert "k_c" in f["particles"].attrs  # one value for all particles: an attribute
    body = load_body(out)
    assert body.n == stats["n"]
    assert png.stat().st_size > 10_000
    # no temporary files left beside the results
    assert sorted(p.name for p in tmp_path.iterdir()) == ["body.h5", "fill.png", "scene.json", "stats.json"]


def test_fill_cli_bad_scene_is_a_clear_error(tmp_path):
    spec = tmp_path / "scene.json"
    spec.write_text(json.dumps(with_("fill.alpha", 2.0)))
    r = subprocess.run([sys.executable, "-m", "grfsim.cli", "fill", str(spec), "--device", "cpu"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "fill.alpha" in r.stderr and "Traceback" not in r.stderr


def test_body_round_trip(tmp_path):
    from grfsim.fill import grf, make_body
    from grfsim.results import write_fill_result
    f = grf({"shape": "disk", "radius": 8.0}, 1.0, 0.99, 0.2, 100, 0, device="cpu")
    b = make_body(f, stiffness_law="proportional_to_mass")
    write_fill_result(tmp_path / "b.h5", b, f.stats, f.rejections_before, None, 0, "cpu")
    b2 = load_body(tmp_path / "b.h5")
    assert np.array_equal(b.position, b2.position) and np.array_equal(b.radius, b2.radius)
    assert np.array_equal(b.k_c, b2.k_c) and b.c_c == b2.c_c and b.attraction_ratio == b2.attraction_ratio
