"""The command line refuses, before any work, what would have crashed it after the work
(issue 33): an output path that is a folder or under a file, a plot format matplotlib does
not write, --seeds/--jobs below 1, a fill.path that is a folder, a cut too wide for the fill's
region.  Each exits 2 with one line naming the flag or field."""
import json
from pathlib import Path

import pytest

import grfsim.experiments.paper
import grfsim.pipeline
import grfsim.stages
from grfsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
TINY = str(ROOT / "examples" / "tiny.toml")
GRF = {"dimension": 2, "device": "cpu", "fill": {"method": "grf", "region": {"shape": "disk", "radius": 6.0},
                                                  "alpha": 0.999, "o_max": 0.2, "max_rejections": 200}}


@pytest.fixture
def no_work(monkeypatch):
    """Any stage starting fails the test: the checks must come first."""
    def work(*a, **k):
        raise AssertionError("work started before the checks")
    monkeypatch.setattr(grfsim.pipeline, "run", work)
    monkeypatch.setattr(grfsim.stages, "fill", work)
    monkeypatch.setattr(grfsim.experiments.paper, "paper", work)


@pytest.fixture
def places(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    return tmp_path


@pytest.mark.parametrize("argv,flag,words", [
    (["run", TINY, "--plot", "p.bmpx"], "--plot", "'.bmpx'"),
    (["run", TINY, "--plot", "f.xyz"], "--plot", "svg"),
    (["fill", TINY, "--plot", "noext"], "--plot", "no extension"),
    (["run", TINY, "--out", "adir"], "--out", "is a folder"),
    (["run", TINY, "--json", "adir"], "--json", "is a folder"),
    (["fill", TINY, "--out", "adir"], "--out", "is a folder"),
    (["fill", TINY, "--json", "afile/x.json"], "--json", "afile is a file"),
    (["run", TINY, "--out", "afile/sub/r.h5"], "--out", "afile is a file"),
    (["run", TINY, "--log", "adir"], "--log", "is a folder"),
    (["paper", "--out", "afile"], "--out", "is a file, not a folder"),
    (["paper", "--out", "afile/sub"], "--out", "afile is a file"),
    (["paper", "--json", "adir"], "--json", "is a folder"),
])
def test_output_paths_and_formats_exit_2_before_work(places, no_work, capsys, argv, flag, words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {flag}: ") and words in err and err.count("\n") == 1, err


@pytest.mark.parametrize("argv,flag", [
    (["paper", "--seeds", "0"], "--seeds"), (["paper", "--seeds", "-2"], "--seeds"),
    (["paper", "--jobs", "-3"], "--jobs"), (["paper", "--jobs", "0"], "--jobs"),
])
def test_counts_below_one_exit_2_naming_the_flag(no_work, capsys, argv, flag):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert f"argument {flag}: must be at least 1" in capsys.readouterr().err


def test_a_fill_path_that_is_a_folder_is_one_line(places, no_work, capsys):
    doc = {"dimension": 2, "fill": {"method": "body", "path": "adir"}, "cure": {}}
    (places / "s.json").write_text(json.dumps(doc))
    assert main(["run", "s.json"]) == 2
    err = capsys.readouterr().err
    assert err == "error: fill.path: adir is a folder: give the HDF5 file of an earlier result\n"


@pytest.mark.parametrize("cut,field", [({"angles": [0, 45], "width": 10.0, "height": 20.0}, None),
                                       ({"angles": [0, 45], "width": 10.0, "height": 40.0}, "cut.width"),
                                       ({"angles": [45], "width": 30.0, "height": 30.0}, "cut.width")])
def test_a_cut_too_wide_for_the_region_is_refused_before_the_fill(cut, field):
    """tiny.toml's disk has radius 16 (+ 4 r1 for the corner rule): a 10 x 20 cut fits, a
    10 x 40 cut cannot at any angle (its corners lie 20.6 from its centre), nor a 30 x 30
    square (21.2)."""
    from grfsim.cli_checks import cut_fits_region
    from grfsim.errors import InputError
    from grfsim.scene import Scene

    doc = Scene.from_file(TINY).to_dict()
    scene = Scene.from_dict({**doc, "cut": cut})
    if field is None:
        cut_fits_region(scene)
        return
    with pytest.raises(InputError, match=field) as e:
        cut_fits_region(scene)
    assert "refused before the fill" in str(e.value)


def test_cli_refuses_a_cut_too_wide_before_the_fill(places, no_work, capsys):
    doc = {**GRF, "cut": {"angles": [0], "width": 4.0, "height": 30.0}}
    (places / "s.json").write_text(json.dumps(doc))
    assert main(["run", "s.json", "--device", "cpu"]) == 2
    assert "error: cut.width: the 0 degree specimen cannot fit" in capsys.readouterr().err


def test_the_plot_check_takes_matplotlibs_formats():
    from grfsim.cli_checks import check_plot, plot_formats

    assert {"png", "svg", "pdf"} <= set(plot_formats())
    check_plot("--plot", "x.PNG")  # the extension's case does not matter


@pytest.mark.skipif(__import__("shutil").which("xelatex") is not None, reason="xelatex installed: pgf works")
def test_a_format_matplotlib_lists_but_cannot_write_here_is_refused(places, no_work, capsys):
    assert main(["run", TINY, "--plot", "p.pgf"]) == 2
    assert "error: --plot: matplotlib cannot write .pgf files here ('xelatex' not found" in capsys.readouterr().err
