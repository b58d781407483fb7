"""grfsim paper's table: one seed prints its value alone (no '± nan', no '± 0.00': one value
has no spread); several print mean ± sd.  On the recorded small report (tests/data/oracle)."""
from __future__ import annotations

import copy
import math

import oracle
from grfsim.experiments.paper_report import _pm, format_report


def _stat(x):
    return {"mean": x, "std": math.nan, "min": x, "max": x}


def report(seeds: int) -> dict:
    rep = copy.deepcopy(oracle.load("paper_small")["report"])
    rep.update(seconds=12.5, device="cpu")  # not recorded (not results)
    keys = list(rep["thesis"]["grf"])
    for p in rep["protocols"]:
        g = rep["grf"][p]
        g["seeds"] = g["seeds"][:seeds]
        if seeds == 1:
            d = g["seeds"][0]["isotropic_deviation"]
            g["spread"] = {k: _stat(d[k]) for k in keys}
            g["mean_over_angles"] = _stat(sum(d.values()) / len(d))
    lin = {"isotropic_deviation": {k: _stat(1.5) for k in keys}, "mean_over_angles": _stat(1.5),
           "isotropy_index": _stat(0.02), "E_mean": _stat(3.0), "nu_mean": _stat(0.3)}
    if seeds > 1:
        lin = {k: ({kk: {**vv, "std": 0.1} for kk, vv in v.items()} if k == "isotropic_deviation"
                   else {**v, "std": 0.1}) for k, v in lin.items()}
    rep["grf"]["linear"] = lin
    rep["cp"]["linear"] = {**copy.deepcopy(lin), "pairs": {"0-60": 0.0, "30-90": 0.0}}
    return rep


def test_one_seed_prints_the_value_alone():
    lines = format_report(report(1))
    text = "\n".join(lines)
    assert "nan" not in text and "±" not in text, text
    g0 = report(1)["grf"]["quasi_static"]["seeds"][0]["isotropic_deviation"]["0"]
    row = next(ln for ln in lines if ln.lstrip().startswith("0 |"))
    assert f"{g0:.2f}" in row.split("|")[2]
    assert "GRF (1 seed)" in text


def test_several_seeds_print_mean_and_spread():
    text = "\n".join(format_report(report(3)))
    assert "GRF mean ± sd (3 seeds)" in text and text.count("±") > 8 and "nan" not in text


def test_pm_keeps_the_column_width():
    assert len(_pm({"mean": 8.85, "std": math.nan}, 1, "15.2f")) == len(_pm({"mean": 8.85, "std": 0.5}, 3, "15.2f"))
    assert _pm({"mean": 8.85, "std": math.nan}, 1, ".2f").strip() == "8.85"
