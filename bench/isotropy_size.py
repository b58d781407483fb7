"""The isotropy question's bodies at one size: ``grfsim paper``'s GRF (per seed) and CP bodies,
each filled, cured (the scene's cure: the damped cure with the auto background damping),
cut at 0/30/60/90, taken through the linear stage, and tested by each protocol; one JSON
record per body, written as the body ends (a run cut short keeps its finished bodies, and
a rerun skips them).

    python bench/isotropy_size.py --scale 1 [--seeds 0 1 2 3 4] [--bodies grf cp] (in that order)
        [--protocol quasi_static|thesis|both|none] [--device cpu|cuda:0]
        --out DIR [--json PATH] [--redo]

Each record (DIR/<name>.json, schema "grfsim-size-body/1"): date, device (the CPU model or
the card), device_kind, commit, command, scale, name, body ("GRF" | "CP"), seed, n; cure
(steps, reason, cured, max_force, ...); figures of the cured body (bench/bodystats.py:
packing, contacts and bonds per particle, both fabrics); linear (each specimen's stiffness,
the linear isotropic deviation, the tensor's isotropy index); protocols[p] (the dynamic
delta by angle, its mean, the strain windows, on the 20%-particle and the wall strain; the
kinetic checks); seconds; load (the machine's load average at start and end).
--json collects every record of DIR at this scale into one file (schema "grfsim-size/1"),
which bench/delta_size.py reads.
"""
from __future__ import annotations

import argparse
import datetime
import glob
import json
import os
import sys
import time

import common  # noqa: F401  (grfsim on the path)
from bodystats import body_figures, cure_summary, linear_summary
from common import commit, device_name, write_json

from grfsim import Scene, isotropy, resolve_device, stages
from grfsim.experiments.paper import scenes
from grfsim.experiments.paper_periodic import periodic_scenes
from grfsim.pipeline import run

SCHEMA = "grfsim-size-body/1"


def protocol_summary(test, iso) -> dict:
    """The dynamic test's delta (by angle, mean, windows; particle and wall strain) and checks."""
    d = iso.to_dict()
    return {"isotropic_deviation": d["isotropic_deviation"], "mean": d["mean_isotropic_deviation"],
            "windows": {w: v["isotropic_deviation"] for w, v in d["windows"].items()},
            "wall_strain": {"isotropic_deviation": d["wall_strain"]["isotropic_deviation"],
                            "windows": {w: v["isotropic_deviation"] for w, v in d["wall_strain"]["windows"].items()}},
            "kinetic_to_work_max": test.kinetic_to_work_max, "kinetic_to_work_final": test.kinetic_to_work_final,
            "kinetic_to_elastic_max": test.kinetic_to_elastic_max, "steps": test.steps,
            "dt_limited_by": test.dt_limited_by, "particle_steps_per_s": test.particle_steps_per_s}


def body_record(doc: dict, name: str, protocols: list[str], device: str) -> dict:
    """Fill, cure, cut and the linear stage (as grfsim paper runs a body), then each protocol."""
    load0, t0 = os.getloadavg()[0], time.perf_counter()
    base = run(Scene.from_dict({**{k: v for k, v in doc.items() if k != "test"}, "linear": {}}), device=device)
    rec = {"schema": SCHEMA, "date": datetime.date.today().isoformat(), "device": device_name(device),
           "device_kind": device, "commit": commit(), "command": "python " + " ".join(sys.argv),
           "name": name, "body": "GRF" if doc["fill"]["method"] == "grf" else "CP", "seed": doc["seed"],
           "periodic": doc["fill"]["region"]["shape"] == "periodic_box",
           "n": base.body.n, "cure": cure_summary(base.cure), "figures": body_figures(base.body),
           "specimen_n": [s.n for s in base.specimens], "linear": linear_summary(base.linear),
           "protocols": {}, "seconds": dict(base.seconds)}
    for p in protocols:
        scene = Scene.from_dict({**doc, "test": {**doc["test"], "protocol": p}})
        t = time.perf_counter()
        test = stages.compression_test(base.specimens, scene.test, integrator=scene.integrator, device=base.device,
                                       precision=scene.precision, settled=base.settled)
        iso = isotropy.report(test, base.body, base.specimens, target_strain=scene.test.strain)
        rec["protocols"][p] = protocol_summary(test, iso)
        rec["seconds"][f"test_{p}"] = time.perf_counter() - t
    rec["seconds"]["total"] = time.perf_counter() - t0
    rec["load"] = [load0, os.getloadavg()[0]]
    return rec


def collect(out: str, scale: float) -> dict:
    """Every record of ``out`` at ``scale`` (one file, schema grfsim-size/1)."""
    bodies = []
    for path in sorted(glob.glob(os.path.join(out, "*.json"))):
        with open(path) as f:
            r = json.load(f)
        if r.get("schema") == SCHEMA and abs(r["scale"] - scale) < 1e-12:
            bodies.append(r)
    return {"schema": "grfsim-size/1", "scale": scale, "device": sorted({b["device"] for b in bodies}),
            "commit": sorted({b["commit"] for b in bodies}), "bodies": bodies}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scale", type=float, required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--bodies", nargs="+", choices=("grf", "cp"), default=["grf", "cp"])
    ap.add_argument("--protocol", choices=("quasi_static", "thesis", "both", "none"), default="both")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", required=True, help="one record per body, written as it ends")
    ap.add_argument("--json", help="collect the folder's records at this scale into one file")
    ap.add_argument("--redo", action="store_true", help="run bodies whose record exists")
    ap.add_argument("--periodic", action="store_true",
                    help="the bodies as periodic cells (grfsim paper --periodic's): GRF in a square cell of the "
                         "disk's area, CP in its lattice's cell; records periodic_<name>")
    a = ap.parse_args(argv)
    device = resolve_device(a.device)
    protocols = {"both": ["quasi_static", "thesis"], "none": []}.get(a.protocol, [a.protocol])
    os.makedirs(a.out, exist_ok=True)
    docs = scenes(a.scale, a.seeds, "quasi_static", device)
    todo = []
    if a.periodic:  # grfsim paper --periodic's cells (CP of the first GRF cell's count)
        pdocs = periodic_scenes({**docs, "grf": scenes(a.scale, [0] + [s for s in a.seeds if s != 0], "quasi_static",
                                                         device)["grf"]},
                                device)
        pdocs["grf"] = [d for d in pdocs["grf"] if d["seed"] in a.seeds]
        for kind in a.bodies:
            todo += ([(f"periodic_grf_seed{d['seed']}", d) for d in pdocs["grf"]] if kind == "grf"
                     else [("periodic_cp", pdocs["cp"])])
    for kind in [] if a.periodic else a.bodies:  # in the order asked
        if kind == "grf":
            todo += [(f"grf_seed{d['seed']}", d) for d in docs["grf"]]
        else:  # CP takes GRF seed 0's count, as grfsim paper does
            g0 = scenes(a.scale, [0], "quasi_static", device)["grf"][0]
            f0, _ = stages.fill(Scene.from_dict({k: v for k, v in g0.items() if k not in ("cure", "cut", "test")}),
                                device=device)
            todo.append(("cp", {**docs["cp"], "fill": {**docs["cp"]["fill"], "count": f0.n}}))
    for name, doc in todo:
        path = os.path.join(a.out, f"s{a.scale:g}_{name}.json")
        if os.path.exists(path) and not a.redo:
            print(f"{name}: kept {path}")
            continue
        rec = body_record(doc, name, protocols, device) | {"scale": a.scale, "protocols_asked": protocols}
        write_json(path, rec)
        lin, dyn = rec["linear"], {p: round(v["mean"], 3) for p, v in rec["protocols"].items()}
        print(f"{name}: n {rec['n']}, cure {rec['cure']['steps']} steps ({rec['cure']['reason']}), linear delta "
              f"{lin['mean']:.3f}%, tensor index {lin['tensor'].get('isotropy_index', float('nan')):.4f}, dynamic "
              f"{dyn}, {rec['seconds']['total']:.0f} s", flush=True)
    if a.json:
        write_json(a.json, collect(a.out, a.scale))
    return 0


if __name__ == "__main__":
    sys.exit(main())
