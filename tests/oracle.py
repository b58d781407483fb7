"""The redesign oracle: outputs that a change of the code's shape must leave bit-identical.

``record(kind)`` runs one of the reference jobs on the CPU and returns its canonical form
(timings, devices, paths and rates left out: they are not results).  ``python
tests/oracle.py record`` writes them to ``tests/data/oracle/``; ``test_oracle.py`` compares.
Floats travel through JSON by ``repr``, which round-trips float64 exactly.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "oracle"
# keys whose values are not results: wall time, throughput, where files went, the device
VOLATILE = {"seconds", "device", "particle_steps_per_s", "trials_per_s", "rate_log", "result", "total",
            "batches", "parallel_batches", "provenance", "breakdown"}  # provenance: the commit, host and time
# of a run; breakdown: the stage timings (their particle-steps follow from the steps kept)
# results left out: the linear response solves with BLAS and LAPACK (conjugate gradients, an
# inverse), whose rounding follows the CPU, and part of it is rounding itself (a lattice's
# off-diagonal C of 1e-15, an isotropy index of 5e-8) that no relative tolerance holds; its
# values are checked against theory by tests/test_linear*.py
HOST_SOLVED = {"linear"}


def canonical(obj, parent=None):
    """A JSON-able copy with the volatile keys and the linear response removed (recursively;
    a strain window named ``linear`` stays)."""
    if isinstance(obj, dict):
        return {str(k): canonical(v, k) for k, v in obj.items()
                if k not in VOLATILE and not (k in HOST_SOLVED and parent != "windows")}
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return canonical(obj.tolist())
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


def tiny(precision: str) -> dict:
    import grfsim

    scene = grfsim.Scene.from_file(ROOT / "examples" / "tiny.toml")
    scene = scene.model_copy(update={"precision": precision})
    res = grfsim.run(scene, device="cpu")
    return canonical({"stress_strain": res.stress_strain(),
                      "cured_position": res.bodies["cure"].position,
                      "cured_velocity": res.bodies["cure"].velocity})


def fill_thesis() -> dict:
    import grfsim

    scene = grfsim.Scene.from_file(ROOT / "examples" / "fill_thesis.toml")
    f, _ = grfsim.fill(scene, device="cpu")
    return canonical({"position": f.position, "radius": f.radius, "n": f.n})


def paper_small() -> dict:
    import tempfile

    from grfsim.experiments.paper import paper

    with tempfile.TemporaryDirectory() as tmp:
        rep = paper(scale="small", device="cpu", out=tmp, log=lambda *a: None, files=False)
        # each body's summary holds its curves (stress and strain at every sample)
        bodies = {p.name: json.loads(p.read_text()) for p in sorted(Path(tmp).glob("*_summary.json"))}
    return canonical({"report": rep, "bodies": bodies})


KINDS = {"tiny_float32": lambda: tiny("float32"), "tiny_float64": lambda: tiny("float64"),
         "fill_thesis": fill_thesis, "paper_small": paper_small}


def path(kind: str) -> Path:
    return DATA / f"{kind}.json"


def load(kind: str) -> dict:
    return json.loads(path(kind).read_text())


def main(argv):
    if argv[:1] != ["record"]:
        print("usage: python tests/oracle.py record [KIND ...]")
        return 2
    DATA.mkdir(parents=True, exist_ok=True)
    for kind in argv[1:] or list(KINDS):
        path(kind).write_text(json.dumps(KINDS[kind]()))
        print("wrote", path(kind))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
