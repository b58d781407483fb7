"""Steps to cure against body size, with and without the cure accelerator (issue 4).

    python bench/cure.py [--scales 0.05 0.2 1] [--max-steps 60000] [--json PATH]

GRF bodies of grfsim paper's scaled thesis fill (seed 0), cured on the CPU with the default
tolerances: accelerator "background" (drag, damping ratio 0.05) against "none".
"""
from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from grfsim import Scene, stages  # noqa: E402
from grfsim.paper import scenes  # noqa: E402
from grfsim.scene import Cure  # noqa: E402
from step import commit, device_name  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scales", type=float, nargs="+", default=[0.05, 0.2, 1.0])
    ap.add_argument("--max-steps", type=int, default=60_000)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--damping", nargs="+", default=None,
                    help="background damping ratios to try (numbers or 'auto'); default: the scene default and none")
    ap.add_argument("--json")
    a = ap.parse_args()
    rows = []
    print(f"{'scale':>6} {'n':>6} {'accelerator':>11} {'reason':>14} {'steps':>7} {'periods':>8} {'s':>7}")
    for s in a.scales:
        doc = scenes(s, seeds=[0], device=a.device)["grf"][0]
        _, body = stages.fill(Scene.from_dict({k: v for k, v in doc.items() if k not in ("cure", "cut", "test")}),
                              device=a.device)
        tries = [("background", None), ("none", None)] if a.damping is None else \
            [("background", d if d == "auto" else float(d)) for d in a.damping]
        for acc, zeta in tries:
            spec = Cure(max_steps=a.max_steps, accelerator=acc) if zeta is None else \
                Cure(max_steps=a.max_steps, accelerator=acc, background_damping=zeta)
            _, r = stages.cure(body, spec, device=a.device)
            rows.append({"scale": s, "n": body.n, "accelerator": acc, "background_damping": r.get("background_damping"),
                         "reason": r["reason"], "steps": r["steps"],
                         "periods": r["periods"], "seconds": r["seconds"], "fragmented": r["fragmented"]})
            label = acc if acc == "none" else f"bg {r.get('background_damping', 0):.4g}"
            print(f"{s:6g} {body.n:6d} {label:>11} {r['reason']:>14} {r['steps']:7d} {r['periods']:8.1f} "
                  f"{r['seconds']:7.1f}", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"device": device_name(a.device), "commit": commit(), "results": rows}, f, indent=1)


if __name__ == "__main__":
    main()
