"""Steps to cure against body size, with and without the cure accelerator; FIRE against
the damped cure.

    python bench/cure.py [--scales 0.05 0.2 1] [--seeds 0] [--damping auto 0.05 ...] [--rest STEPS]
                         [--max-steps 60000] [--json PATH]
    python bench/cure.py --compare --scales 0.2 1 --seeds 0 1 2 3 4 --out DIR [--reuse DIR2] [--json PATH]

GRF bodies of grfsim paper's scaled thesis fill, cured on the CPU with the default
tolerances: the background drag (default damping) against none, or at each --damping ratio;
--rest checks that the cured body is at rest (how far it moves in STEPS more steps).

--compare: each fill cured both ways, the damped cure (the scene's: auto background damping)
and FIRE (cure.method = "fire", its default force tolerance), each cured body cut and taken
through the linear stage; one record per body and cure in DIR as it ends (bench/cure_compare.py
has the record and the paired statistics; --reuse takes damped records of the same fills from
bench/isotropy_size.py's folder, which runs that cure and stage identically).
"""
from __future__ import annotations

import argparse
import json

import common  # noqa: E402,F401  (grfsim on the path)

import numpy as np  # noqa: E402

from grfsim import Scene, stages  # noqa: E402
from grfsim.experiments.paper import scenes  # noqa: E402
from grfsim.scene import Cure  # noqa: E402
from common import commit, device_name  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scales", type=float, nargs="+", default=[0.05, 0.2, 1.0])
    ap.add_argument("--max-steps", type=int, default=60_000)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--damping", nargs="+", default=None,
                    help="background damping ratios to try (numbers or 'auto'); default: the scene default and none")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--rest", type=int, default=0, metavar="STEPS",
                    help="after each cure, run STEPS more (default cure settings, no stop) and report how far the "
                         "cured body still moves (rms, in r1) and how much elastic energy it still gives up")
    ap.add_argument("--json")
    ap.add_argument("--compare", action="store_true", help="FIRE against the damped cure (see the docstring)")
    ap.add_argument("--out", help="--compare: one record per body and cure")
    ap.add_argument("--reuse", nargs="*", default=[], help="--compare: bench/isotropy_size.py record folders")
    a = ap.parse_args()
    if a.compare:
        import cure_compare
        return cure_compare.main(a)
    rows = []
    print(f"{'scale':>6} {'seed':>4} {'n':>6} {'accelerator':>11} {'reason':>14} {'steps':>7} {'periods':>8} {'s':>7}"
          + (f" {'rms move':>9} {'dE_el':>9}" if a.rest else ""))
    for s, seed in [(s, seed) for s in a.scales for seed in a.seeds]:
        doc = scenes(s, seeds=[seed], device=a.device)["grf"][0]
        _, body = stages.fill(Scene.from_dict({k: v for k, v in doc.items() if k not in ("cure", "cut", "test")}),
                              device=a.device)
        tries = [("background", None), ("none", None)] if a.damping is None else \
            [("background", d if d == "auto" else float(d)) for d in a.damping]
        for acc, zeta in tries:
            spec = Cure(max_steps=a.max_steps, accelerator=acc) if zeta is None else \
                Cure(max_steps=a.max_steps, accelerator=acc, background_damping=zeta)
            cured, r = stages.cure(body, spec, device=a.device)
            row = {"scale": s, "seed": seed, "n": body.n, "accelerator": acc,
                   "background_damping": r.background_damping, "reason": r.reason, "steps": r.steps,
                   "periods": r.periods, "seconds": r.seconds, "fragmented": r.fragmented}
            extra = ""
            if a.rest:
                # equilibrium check: a cured body should not move on; one whose slow modes were
                # overdamped stopped on its kinetic energy while still creeping
                later, r2 = stages.cure(cured, Cure(max_steps=a.rest, ke_tolerance=1e-300, speed_tolerance=1e-300),
                                        device=a.device)
                move = float(np.sqrt(np.mean(np.sum((later.position - cured.position) ** 2, axis=1)))) / doc["fill"]["r1"]
                de = r2.history[-1]["elastic"] - r2.history[0]["elastic"]
                row |= {"rest_steps": a.rest, "rest_rms_move_r1": move, "rest_elastic_change": de}
                extra = f" {move:9.2e} {de:9.2e}"
            rows.append(row)
            label = acc if acc == "none" else f"bg {r.background_damping or 0:.4g}"
            print(f"{s:6g} {seed:4d} {body.n:6d} {label:>11} {r.reason:>14} {r.steps:7d} {r.periods:8.1f} "
                  f"{r.seconds:7.1f}" + extra, flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"device": device_name(a.device), "commit": commit(), "results": rows}, f, indent=1)


if __name__ == "__main__":
    main()
