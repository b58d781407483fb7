"""Time each stage of ``grfsim paper`` (fill, cure, cut, test, isotropy; per body).

    python bench/paper.py [--scale small|thesis|large|FACTOR] [--device cpu|cuda:0] [--seeds 3]
                          [--protocol quasi_static|thesis|both] [--jobs N] [--together|--no-together]
                          [--json PATH] [--profile PATH] [--pair-once-below N] [--kernel-options JSON]

Prints a table and writes JSON ({"results": [{"device", "scale", "body", "n", "stage",
"seconds", "particle_steps_per_s"}, ...]}).  Only paper.json is written (no HDF5 or plots),
so it runs where h5py and matplotlib are absent.  ``--profile PATH`` runs the experiment under
cProfile and writes the host's 60 costliest functions (by own time and by cumulative time) there.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import tempfile

import common  # noqa: E402,F401  (grfsim on the path)

from grfsim.experiments.paper import paper  # noqa: E402
from grfsim import resolve_device  # noqa: E402
from grfsim.engine import simulation  # noqa: E402
from common import commit, device_name  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scale", default="small")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--protocol", choices=("quasi_static", "thesis", "both", "none"), default="quasi_static",
                    help="the dynamic test's protocol; none: the linear response alone")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--together", action=argparse.BooleanOptionalAction, default=None,
                    help="the bodies side by side in one simulation per stage (default: on CUDA)")
    ap.add_argument("--out", help="keep each body's summary JSON here as it ends (default: a temporary folder)")
    ap.add_argument("--json")
    ap.add_argument("--profile", help="write a cProfile summary (text) here")
    ap.add_argument("--pair-once-below", type=int, default=None,
                    help="on CUDA, each pair once below this many particles a simulation (default: the "
                         "engine's, simulation.PAIR_ONCE_CUDA_BELOW; 0: never)")
    ap.add_argument("--kernel-options", type=json.loads, default=None,
                    help='Warp module options of every simulation\'s kernels as JSON, e.g. \'{"fast_math": true}\' '
                         "(simulation.KERNEL_OPTIONS)")
    a = ap.parse_args()
    if a.kernel_options is not None:
        simulation.KERNEL_OPTIONS = a.kernel_options
    if a.pair_once_below is not None:
        simulation.PAIR_ONCE_CUDA_BELOW = a.pair_once_below
    device = resolve_device(a.device)
    protocols = {"both": ["quasi_static", "thesis"], "none": []}.get(a.protocol, [a.protocol])
    prof = cProfile.Profile() if a.profile else None
    with tempfile.TemporaryDirectory() as tmp:
        if prof:
            prof.enable()
        rep = paper(scale=a.scale, seeds=list(range(a.seeds)), protocols=protocols, device=device,
                    out=a.out or tmp, jobs=a.jobs, files=False, together=a.together)
        if prof:
            prof.disable()
    if prof:
        with open(a.profile, "w") as f:
            for order in ("tottime", "cumulative"):
                pstats.Stats(prof, stream=f).sort_stats(order).print_stats(60)
    rows = []
    for b in rep["bodies"]:
        for stage, sec in b["seconds"].items():
            rows.append({"device": device_name(device), "scale": rep["scale"], "body": b["name"], "n": b["n"],
                         "stage": stage, "seconds": sec,
                         "steps": b["cure"]["steps"] if stage == "cure" else None}
                        | ({"cured": b["cure"].get("cured"), "reason": b["cure"].get("reason"),
                            "background_damping": b["cure"].get("background_damping")} if stage == "cure" else {}))
    tests = tuple(f"test_{p}_together" if rep["together"] else f"test_{p}" for p in protocols)
    stages = ("fill", "cure", "cut", "linear", "isotropy") + tests + ("total",)
    print(f"{'body':>10} {'n':>8} " + " ".join(f"{s:>14}" for s in stages))
    for b in rep["bodies"]:
        print(f"{b['name']:>10} {b['n']:8d} " + " ".join(f"{b['seconds'].get(s, float('nan')):14.2f}" for s in stages))
    print(f"whole experiment: {rep['seconds']:.1f} s on {device_name(device)} ({device})")
    out = {"results": rows, "total_seconds": rep["seconds"], "jobs": a.jobs, "together": rep["together"], "device": device_name(device), "commit": commit(),
           "report": {k: rep[k] for k in ("grf", "cp", "scale", "bodies")}}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
