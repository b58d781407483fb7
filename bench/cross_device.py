"""CPU and CUDA agree: fills bit-for-bit, and a small simulation to float rounding.

    python bench/cross_device.py [--json PATH]
"""
from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402
import warp as wp  # noqa: E402

from grfsim import Simulation  # noqa: E402
from grfsim.fill import grf, make_body  # noqa: E402
from step import commit  # noqa: E402

FILLS = [
    ({"shape": "disk", "center": [0, 0], "radius": 40.0}, 1.0, 0.999925, 0.285, 100_000, 0),
    ({"shape": "polygon", "vertices": [[0, 0], [60, 0], [60, 60], [30, 20], [0, 60]]}, 1.0, 0.9999, 0.2, 50_000, 1),
    ({"shape": "sphere", "center": [0, 0, 0], "radius": 12.0}, 1.0, 0.9999, 0.285, 50_000, 2),
    ({"shape": "cylinder", "center": [0, 0], "radius": 8.0, "height": 10.0}, 1.0, 0.9999, 0.1, 50_000, 3),
]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    wp.config.log_level = 30
    wp.init()
    out = {"commit": commit(), "fills": [], "simulation": []}
    for spec, r1, alpha, o, M, seed in FILLS:
        fc = grf(spec, r1, alpha, o, M, seed, device="cpu")
        fg = grf(spec, r1, alpha, o, M, seed, device="cuda:0")
        same = fc.n == fg.n and np.array_equal(fc.position, fg.position) and np.array_equal(fc.radius, fg.radius)
        out["fills"].append({"shape": spec["shape"], "n_cpu": fc.n, "n_cuda": fg.n, "identical": bool(same)})
        print(f"fill {spec['shape']:>9}: n cpu {fc.n}, cuda {fg.n}, identical {same}", flush=True)
    f = grf({"shape": "disk", "center": [0, 0], "radius": 20.0}, 1.0, 0.999925, 0.285, 20_000, 0, device="cpu")
    body = make_body(f)
    for prec in ("float64", "float32"):
        res = {}
        for dev in ("cpu", "cuda:0"):
            sim = Simulation(body, device=dev, precision=prec)
            sim.run(2000, sample_every=500)
            res[dev] = sim.positions()
        diff = float(np.max(np.abs(res["cpu"] - res["cuda:0"])))
        out["simulation"].append({"precision": prec, "n": body.n, "steps": 2000, "max_abs_position_diff": diff,
                                  "D0": float(2 * body.radius.min())})
        print(f"simulation {prec}: n {body.n}, 2000 steps, max |x_cpu - x_cuda| = {diff:.3e}", flush=True)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
