"""Stability map (issue 6, second half): for stiff and extreme scenes, which steps per
period run stable, and does the default (50) stay finite and bounded?

    python bench/stability.py [--spp 10 20 35 50 100 200 400] [--steps 3000] [--json PATH]

Each case is a small 2D body (GRF fill, ~200-400 particles); a run is "stable" when the
engine's guard (non-finite values, a particle moving > 0.5 D0 in a step, energy growing
without external work) never fires over the steps, checked every 100 steps.  The table
gives the smallest stable steps per period (the largest stable step) and the outcome at
the default.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402

from grfsim import InstabilityError, Simulation  # noqa: E402
from grfsim.bands import ATTRACTION, CONTACT, ZERO, Band, BandedForce, Edge  # noqa: E402
from grfsim.fill import grf, make_body  # noqa: E402
from step import commit, device_name  # noqa: E402


def base(o_max=0.285, alpha=0.9995, radius=14.0, M=5000):
    f = grf({"shape": "disk", "center": [0, 0], "radius": radius}, 1.0, alpha, o_max, M, seed=2, device="cpu")
    return f


def cases():
    f = base()
    b = make_body(f)
    n = b.n
    out = {}
    out["default (thesis material)"] = b
    k = np.full(n, 62.83)
    k[::2] *= 1e6
    out["stiffness ratio 1e6"] = replace(b, k_c=k, k_t=k / 3, c_c=2 * np.sqrt(k * b.masses()), c_t=2 * np.sqrt(k / 3 * b.masses()))
    for beta in (1.0, 10.0, 1e3, 1e4):
        out[f"beta D0 = {beta:g}"] = make_body(f, beta=beta)
    r = np.asarray(f.radius).copy()
    r[::10] *= 10.0  # radius ratio 100 between the largest and the smallest (0.1 .. 10)
    r[1::10] *= 0.1
    big = replace(f, radius=r)
    out["radius ratio 100"] = make_body(big)
    out["O_max = 0.9 at fill"] = make_body(base(o_max=0.9, M=3000, radius=6.0))
    out["zero damping"] = make_body(f, c_c=0.0, c_t=0.0)
    out["k_t = k_c / 2"] = make_body(f, k_t=62.83 / 2)
    out["k_t = k_c"] = make_body(f, k_t=62.83)
    out["k_t = 100 k_c"] = make_body(f, k_t=100 * 62.83)
    # under load: pulled apart (an expansion velocity field), undamped, pairs cross the edge
    for beta in (50.0, 1e4):
        bb = make_body(f, beta=beta, c_c=0.0, c_t=0.0)
        out[f"pulled apart, undamped, beta D0 = {beta:g}"] = bb.with_state(
            bb.position, 0.05 * (bb.position - bb.position.mean(axis=0)))
    # a force that does step up across a sharp edge away from contact: a hard core 10x k_c
    # inside 10% overlap (O_max 0.15 fill: pairs sit on the edge), undamped
    core = Edge("contact", 0.9)
    hard = BandedForce((Band(ZERO, core, 10 * 62.83), Band(core, CONTACT, "k_c"), Band(CONTACT, ATTRACTION, "k_t")))
    hc = make_body(base(o_max=0.15), beta=1e3, c_c=0.0, c_t=0.0)
    out["hard core, sharp edge (beta D0 = 1e3), undamped"] = (hc, hard)
    return out


def run(body, spp, steps):
    force = None
    if isinstance(body, tuple):
        body, force = body
    try:
        sim = Simulation(body, force=force, device="cpu", precision="float32", steps_per_period=spp)
    except InstabilityError as e:
        return False, f"at start: {e}", None
    eff = sim.effective_steps_per_period
    try:
        for _ in range(steps // 100):
            sim.step(100)
            sim.check(sim.diagnostics())
    except InstabilityError as e:
        return False, str(e).split(". Change")[0], eff
    return True, f"dt limited by {sim.dt_limited_by}", eff


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=float, nargs="+", default=[10, 20, 35, 50, 100, 200, 400])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--only", nargs="+", help="run only the cases whose names start with these")
    ap.add_argument("--json")
    a = ap.parse_args()
    rows = []
    for name, body in cases().items():
        if a.only and not any(name.startswith(o) for o in a.only):
            continue
        res = {spp: run(body, spp, a.steps) for spp in a.spp}
        stable = [s for s, (ok, _, _) in res.items() if ok]
        default = res.get(50.0) or run(body, 50.0, a.steps)
        nb = body[0].n if isinstance(body, tuple) else body.n
        row = {"case": name, "n": nb, "smallest_stable_steps_per_period": min(stable) if stable else None,
               "stable": {f"{s:g}": ok for s, (ok, _, _) in res.items()},
               "effective_steps_per_period": {f"{s:g}": e for s, (_, _, e) in res.items()},
               "default_stable": default[0], "default_note": default[1],
               "default_effective_steps_per_period": default[2]}
        rows.append(row)
        marks = " ".join(("ok" if res[s][0] else "--") + f"({res[s][2]:.0f})" if res[s][2] else "--"
                         for s in a.spp)
        print(f"{name:>28} n={nb:4d} | {marks} | smallest stable {row['smallest_stable_steps_per_period']} | "
              f"default: {'stable' if default[0] else 'UNSTABLE'} ({default[1]})", flush=True)
    out = {"device": device_name("cpu"), "commit": commit(), "steps": a.steps, "spp": a.spp, "results": rows}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
