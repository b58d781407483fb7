"""The command line under unbounded and coerced documents: exit 2 with a message naming the
field, before any work; --no-limits for a user who means it; ``serve`` comes from the
service's entry point and the library never imports the service."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from grfsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
GRF = {"dimension": 2, "device": "cpu", "fill": {"method": "grf", "region": {"shape": "disk", "radius": 6.0},
                                                  "alpha": 0.999, "o_max": 0.2, "max_rejections": 200}}


def scene_file(tmp_path, doc, name="scene.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return str(p)


@pytest.mark.parametrize("command", ["run", "fill"])
@pytest.mark.parametrize("doc,field,words", [
    ({**GRF, "fill": {"method": "close_pack", "region": {"shape": "disk", "radius": 6.0}, "count": 10**12}},
     "fill.count", "particles"),
    ({**GRF, "fill": {"method": "grf", "region": {"shape": "disk", "radius": 1e5}, "alpha": 1.0,
                      "max_rejections": 10**12}}, "fill.region", "particles"),
    ({**GRF, "fill": {**GRF["fill"], "alpha": "0.999"}}, "fill.alpha", "must be a number, got a string"),
    ({**GRF, "fill": {**GRF["fill"], "alpha": True}}, "fill.alpha", "must be a number, got a boolean"),
    ('dimension = 2\n[fill]\nmethod = "grf"\nregion = { shape = "disk", radius = nan }\n', "fill.region.radius",
     "must be a finite number"),
])
def test_unbounded_and_coerced_documents_exit_2_naming_the_field(tmp_path, capsys, command, doc, field, words):
    path = scene_file(tmp_path, doc, "scene.toml" if isinstance(doc, str) else "scene.json")
    assert main([command, path, "--device", "cpu"]) == 2
    err = capsys.readouterr().err
    assert f"error: {field}: " in err and words in err and "Traceback" not in err, err
    if "particles" in words:
        assert "--no-limits" in err and "GRFSIM_MAX_PARTICLES" in err


def test_no_limits_runs_a_job_over_the_limit(tmp_path, capsys, monkeypatch):
    path = scene_file(tmp_path, GRF)
    monkeypatch.setenv("GRFSIM_MAX_PARTICLES", "10")
    assert main(["fill", path, "--device", "cpu"]) == 2
    err = capsys.readouterr().err
    est = re.search(r"about (\d+) particles, over the limit of 10 ", err)
    assert est and int(est.group(1)) > 10, err
    assert main(["fill", path, "--device", "cpu", "--no-limits"]) == 0
    assert "grf fill on cpu: n = " in capsys.readouterr().out


def test_a_bad_limit_setting_is_an_error_not_a_traceback(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("GRFSIM_MAX_STEPS", "lots")
    assert main(["run", scene_file(tmp_path, GRF), "--device", "cpu"]) == 2
    assert "GRFSIM_MAX_STEPS" in capsys.readouterr().err


def test_serve_comes_from_the_service_and_the_library_never_imports_it():
    r = subprocess.run([sys.executable, "-m", "grfsim.cli", "serve", "--help"], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0 and "--insecure-no-auth" in r.stdout, r.stderr
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "grfsim").rglob("*.py")
                 if re.search(r"^\s*(from|import)\s+service\b", p.read_text(), re.M)]
    assert not offenders, offenders


def test_serve_refuses_a_public_address_without_tokens(tmp_path):
    r = subprocess.run([sys.executable, "-m", "service", "--host", "0.0.0.0", "--data-dir", str(tmp_path)],
                       capture_output=True, text=True, cwd=ROOT, timeout=60,
                       env={k: v for k, v in __import__("os").environ.items() if not k.startswith("GRFSIM_API")})
    assert r.returncode == 2 and "GRFSIM_API_TOKENS_FILE" in r.stderr
