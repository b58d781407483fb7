"""``grfsim paper`` with its bodies side by side (grfsim.experiments.paper_together, the CUDA
default) gives the experiment of its bodies run one after another, to the rounding of the
shared summation order: the same cures (steps and stop), the same deltas."""
from __future__ import annotations

import math

import pytest

from grfsim.experiments.paper import paper


def _run(tmp_path, together: bool) -> dict:
    return paper(scale=0.05, seeds=(0,), protocols=("thesis",), device="cpu", out=tmp_path / str(together),
                 log=lambda *a: None, files=False, together=together)


def _deltas(rep: dict) -> list:
    return [v for kind in ("grf", "cp") for v in rep[kind]["thesis"]["isotropic_deviation"].values()]


def test_bodies_together_give_the_experiment_of_bodies_apart(tmp_path):
    apart, together = _run(tmp_path, False), _run(tmp_path, True)
    assert together["together"] and not apart["together"]
    for a, t in zip(apart["bodies"], together["bodies"]):
        assert (a["name"], a["n"], a["cure"]["steps"], a["cure"]["reason"]) == \
            (t["name"], t["n"], t["cure"]["steps"], t["cure"]["reason"])
    da, dt = _deltas(apart), _deltas(together)
    assert len(da) == len(dt) == 8 and all(math.isfinite(x) for x in da)
    # float32 steps summed in another order where the bodies share the lists: at this commit
    # the deltas (3-93%) agree to 3e-6 points (GRF's bit for bit); 1e-4 allows 30x that
    assert dt == pytest.approx(da, abs=1e-4)
