"""The isotropy question's bodies at one size: ``grfsim paper``'s GRF (per seed) and CP bodies,
each filled, cured (the scene's cure: the damped cure with the auto background damping),
cut at 0/30/60/90, taken through the linear stage, and tested by each protocol; one JSON
record per body, written as the body ends (a run cut short keeps its finished bodies, and
a rerun skips them).

    python bench/isotropy_size.py --scale 1 [--seeds 0 1 2 3 4] [--bodies grf cp] (in that order)
        [--protocol quasi_static|thesis|both|none] [--device cpu|cuda:0]
        --out DIR [--json PATH] [--redo] [--stash STASH]

Each record (DIR/<name>.json, schema "grfsim-size-body/1"): date, device (the CPU model or
the card), device_kind, commit, command, scale, name, body ("GRF" | "CP"), seed, n; cure
(steps, reason, cured, max_force, ...); figures of the cured body (bench/bodystats.py:
packing, contacts and bonds per particle, both fabrics); linear (each specimen's stiffness,
the linear isotropic deviation, the tensor's isotropy index); protocols[p] (the dynamic
delta by angle, its mean, the strain windows, on the 20%-particle and the wall strain; the
kinetic checks); seconds; load (the machine's load average at start and end).
--json collects every record of DIR at this scale into one file (schema "grfsim-size/1"),
which bench/delta_size.py reads.
--stash STASH keeps each cured body there (an .npz and the cure's figures) as soon as its cure
ends, and a rerun starts from it: a body whose stages outlast one device call (1000x: ~450 s
and more) goes on after its cure in the next call on the same machine.  The cut and the
linear stage start from the cured body either way, so a resumed record equals an unbroken one.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime
import glob
import json
import os
import sys
import time

import numpy as np

import common  # noqa: F401  (grfsim on the path)
from bodystats import body_figures, cure_summary, linear_summary
from common import commit, device_name, write_json

from grfsim import Body, Scene, isotropy, resolve_device, stages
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


def save_body(path: str, body: Body) -> None:
    """``body`` as an .npz (its arrays and scalars; meta as JSON), written to a temporary file
    and renamed (no h5py on the GPU machines); a body in a periodic cell is refused."""
    if body.cell is not None:
        raise ValueError("save_body: a periodic body is not stashed")
    out = {"meta_json": np.array(json.dumps(body.meta, default=lambda o: o.tolist() if hasattr(o, "tolist")
                                            else str(o)))}
    for f in dataclasses.fields(Body):
        v = getattr(body, f.name)
        if f.name not in ("meta", "cell") and v is not None:
            out[f.name] = np.asarray(v)
    tmp = path + ".tmp.npz"
    np.savez(tmp, **out)
    os.replace(tmp, path)


def load_body(path: str) -> Body:
    with np.load(path, allow_pickle=False) as z:
        kw = {k: (z[k] if z[k].ndim else z[k].item()) for k in z.files if k != "meta_json"}
        kw["meta"] = json.loads(str(z["meta_json"]))
    return Body(**kw)


def cured_body(doc: dict, device: str, stash: str | None):
    """(the cured body, the cure's summary, the fill's and the cure's seconds): the scene's
    fill and cure, or, with ``stash`` (a path prefix) where an earlier run left them, the
    body and figures it stashed there (so a body whose stages outlast one device call
    resumes after its cure)."""
    paths = (stash + "_cured.npz", stash + "_cure.json") if stash else None
    if paths and all(os.path.exists(p) for p in paths):
        with open(paths[1]) as f:
            kept = json.load(f)
        print(f"  cured body from {paths[0]}", flush=True)
        return load_body(paths[0]), kept["cure"], kept["seconds"]
    first = run(Scene.from_dict({k: v for k, v in doc.items() if k not in ("test", "cut")}), device=device)
    seconds = {k: v for k, v in first.seconds.items() if k in ("fill", "cure")}
    summary = cure_summary(first.cure)
    if paths:
        save_body(paths[0], first.body)
        write_json(paths[1], {"cure": summary, "seconds": seconds})
    return first.body, summary, seconds


def body_record(doc: dict, name: str, protocols: list[str], device: str, stash: str | None = None) -> dict:
    """Fill, cure, cut and the linear stage (as grfsim paper runs a body), then each protocol.
    The fill and cure run first (``cured_body``); the cut and the linear stage then start
    from the cured body."""
    load0, t0 = os.getloadavg()[0], time.perf_counter()
    body, cure, seconds = cured_body(doc, device, stash)
    base = run(Scene.from_dict({**{k: v for k, v in doc.items() if k not in ("test", "cure")}, "linear": {}}),
               device=device, body=body)
    rec = {"schema": SCHEMA, "date": datetime.date.today().isoformat(), "device": device_name(device),
           "device_kind": device, "commit": commit(), "command": "python " + " ".join(sys.argv),
           "name": name, "body": "GRF" if doc["fill"]["method"] == "grf" else "CP", "seed": doc["seed"],
           "periodic": doc["fill"]["region"]["shape"] == "periodic_box",
           "n": base.body.n, "cure": cure, "figures": body_figures(base.body),
           "specimen_n": [s.n for s in base.specimens], "linear": linear_summary(base.linear),
           "protocols": {}, "seconds": {**{k: v for k, v in base.seconds.items() if k != "fill"}, **seconds}}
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
    ap.add_argument("--stash", metavar="STASH",
                    help="keep each cured body in this folder (<record>_cured.npz, _cure.json) and resume from "
                         "it: a body whose stages outlast one device call goes on after its cure in the next")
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
        stash = os.path.join(a.stash, f"s{a.scale:g}_{name}") if a.stash and not a.periodic else None
        if stash:
            os.makedirs(a.stash, exist_ok=True)
        rec = body_record(doc, name, protocols, device, stash) | {"scale": a.scale, "protocols_asked": protocols}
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
