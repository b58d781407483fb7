"""FIRE against the damped cure on the same fills (``python bench/cure.py --compare``).

Per scale and seed: grfsim paper's GRF fill, cured by the damped cure (the scene's) and by
FIRE; each cured body's figures (bench/bodystats.py: packing, contacts, fabrics), its cut
specimens settled and both brought to balance by the linear stage, the linear isotropic
deviation and the tensor's isotropy index.  Records: DIR/s<scale>_seed<k>_<method>.json
(schema "grfsim-cure-body/1"), each written as its cure and linear stage end.

Paired statistics over seeds (``paired``): for each figure the per-seed difference FIRE -
damped, its mean, sd, standard error and the two-sided 95% paired t interval and p value;
for steps, wall time and residual force, the ratio FIRE / damped (geometric mean, the t
interval on the log ratio).  Times: the cure's wall time and the CPU time of its process
(``timed_cure``; a reused damped record's cure is rerun alone for it, and must repeat its
steps and residual exactly).
"""
from __future__ import annotations

import datetime
import glob
import json
import math
import os
import sys
import time

import numpy as np

import common  # noqa: F401  (grfsim on the path)
from bodystats import body_figures, cure_summary, linear_summary
from common import commit, device_name, write_json

from grfsim import Scene, resolve_device, stages
from grfsim.experiments.paper import scenes
from grfsim.pipeline import run

SCHEMA = "grfsim-cure-body/1"
METHODS = ("damped", "fire")
# (name, where in a record, compared as a ratio)
FIGURES = [("steps", ("cure", "steps"), True), ("seconds", ("cure", "seconds"), True),
           ("cpu_seconds", ("cure", "cpu_seconds"), True),
           ("max_force", ("cure", "max_force"), True),
           ("packing_hull", ("figures", "packing_hull"), False),
           ("packing_interior", ("figures", "packing_interior"), False),
           ("contacts_per_particle", ("figures", "contacts_per_particle"), False),
           ("bonds_per_particle", ("figures", "bonds_per_particle"), False),
           ("fabric_anisotropy", ("figures", "fabric_anisotropy"), False),
           ("bond_fabric_anisotropy", ("figures", "bond_fabric_anisotropy"), False),
           ("linear_delta", ("linear", "mean"), False),
           ("isotropy_index", ("linear", "tensor", "isotropy_index"), False),
           ("E_mean", ("linear", "tensor", "E_mean"), False),
           ("nu_mean", ("linear", "tensor", "nu_mean"), False)]


def timed_cure(doc: dict, filled, method: str, device: str):
    """``filled`` cured by ``method`` with the scene's cure settings: (body, CureResult, CPU
    seconds of this process: the machine is shared, so wall time carries the others' load)."""
    scene = Scene.from_dict({**{k: v for k, v in doc.items() if k not in ("test", "cut")},
                             "cure": {**doc["cure"], "method": method}})
    t = time.process_time()
    body, r = stages.cure(filled, scene.cure, integrator=scene.integrator, device=device, precision=scene.precision)
    return body, r, time.process_time() - t


def _warm_up(device: str) -> None:
    """Both cures once on a small fill (248 particles), so no timed cure loads kernels."""
    doc = scenes(0.05, seeds=[0], device=device)["grf"][0]
    _, small = stages.fill(Scene.from_dict({k: v for k, v in doc.items() if k not in ("cure", "cut", "test")}),
                           device=device)
    for method in METHODS:
        timed_cure(doc, small, method, device)


def cured_record(doc: dict, filled, method: str, device: str) -> dict:
    """One fill cured by ``method``, then cut and through the linear stage, as grfsim paper's
    base runs a body (run() with the cured body given: the same computation, bit for bit)."""
    t0 = time.perf_counter()
    body, r, cpu = timed_cure(doc, filled, method, device)
    res = run(Scene.from_dict({**{k: v for k, v in doc.items() if k not in ("test", "cure")}, "linear": {}}),
              device=device, body=body)
    return {"schema": SCHEMA, "date": datetime.date.today().isoformat(), "device": device_name(device),
            "device_kind": device, "commit": commit(), "command": "python " + " ".join(sys.argv),
            "seed": doc["seed"], "n": filled.n, "method": method, "cure": cure_summary(r) | {"cpu_seconds": cpu},
            "figures": body_figures(body), "linear": linear_summary(res.linear),
            "seconds": dict(res.seconds) | {"total": time.perf_counter() - t0}, "load": os.getloadavg()[0]}


def _reused(folders, scale: float, doc: dict, filled, device: str):
    """A damped record of the same fill from bench/isotropy_size.py, if one exists, with the
    damped cure rerun alone for its CPU time (and its steps checked against the record's)."""
    for d in folders:
        path = os.path.join(d, f"s{scale:g}_grf_seed{doc['seed']}.json")
        if os.path.exists(path):
            with open(path) as f:
                r = json.load(f)
            _, again, cpu = timed_cure(doc, filled, "damped", device)
            if again.steps != r["cure"]["steps"] or again.max_force != r["cure"]["max_force"]:
                raise SystemExit(f"{path}: the damped cure rerun differs ({again.steps} steps, "
                                 f"{again.max_force} k_c D0) from the record's; not reusing it")
            rec = {k: r[k] for k in ("date", "device", "device_kind", "commit", "command", "seed", "n", "cure",
                                     "figures", "linear", "seconds", "load")}
            # times from the rerun, in this process beside FIRE's; the record's own wall time kept
            rec["cure"] = rec["cure"] | {"cpu_seconds": cpu, "seconds": again.seconds,
                                         "record_seconds": r["cure"]["seconds"]}
            return rec | {"schema": SCHEMA, "method": "damped", "scale": scale, "from": os.path.relpath(path)}
    return None


def _get(rec, where):
    for k in where:
        rec = rec[k]
    return float(rec)


def paired(records: list[dict]) -> list[dict]:
    """Per scale and figure: the paired statistics of FIRE - damped over the seeds cured both ways."""
    from scipy import stats

    out = []
    by = {(r["scale"], r["seed"], r["method"]): r for r in records}
    for scale in sorted({r["scale"] for r in records}):
        seeds = sorted(s for (sc, s, m) in by if sc == scale and m == "damped" and (sc, s, "fire") in by)
        if len(seeds) < 2:
            continue
        for name, where, ratio in FIGURES:
            a = np.array([_get(by[(scale, s, "damped")], where) for s in seeds])
            b = np.array([_get(by[(scale, s, "fire")], where) for s in seeds])
            d = np.log(b / a) if ratio else b - a
            k = len(d)
            sd = float(np.std(d, ddof=1))
            se = sd / math.sqrt(k)
            tq = float(stats.t.ppf(0.975, k - 1))
            mean = float(d.mean())
            p = float(2 * stats.t.sf(abs(mean) / se, k - 1)) if se > 0 else (0.0 if mean else 1.0)
            row = {"scale": scale, "figure": name, "seeds": seeds, "damped": a.tolist(), "fire": b.tolist(),
                   "damped_mean": float(a.mean()), "fire_mean": float(b.mean()), "p": p, "differs": p < 0.05}
            if ratio:
                row |= {"ratio_geomean": math.exp(mean), "ratio_ci95": [math.exp(mean - tq * se), math.exp(mean + tq * se)]}
            else:
                row |= {"diff_mean": mean, "diff_sd": sd, "diff_se": se, "diff_ci95": [mean - tq * se, mean + tq * se]}
            out.append(row)
    return out


def collect(out: str) -> list[dict]:
    recs = []
    for path in sorted(glob.glob(os.path.join(out, "*.json"))):
        with open(path) as f:
            r = json.load(f)
        if r.get("schema") == SCHEMA:
            recs.append(r)
    return recs


def main(a) -> int:
    if not a.out:
        raise SystemExit("--compare needs --out DIR")
    device = resolve_device(a.device)
    os.makedirs(a.out, exist_ok=True)
    _warm_up(device)
    for s in a.scales:
        for seed in a.seeds:
            doc = scenes(s, seeds=[seed], device=device)["grf"][0]
            _, filled = stages.fill(Scene.from_dict({k: v for k, v in doc.items() if k not in ("cure", "cut", "test")}),
                                    device=device)
            for method in METHODS:
                path = os.path.join(a.out, f"s{s:g}_seed{seed}_{method}.json")
                if os.path.exists(path):
                    continue
                rec = (_reused(a.reuse, s, doc, filled, device) if method == "damped" else None) or \
                    (cured_record(doc, filled, method, device) | {"scale": s})
                write_json(path, rec)
                c, f, lin = rec["cure"], rec["figures"], rec["linear"]
                print(f"{s:5g} {seed:3d} {method:>6}: {c['steps']:6d} steps {c['seconds']:7.1f} s {c['cpu_seconds']:7.1f} cpu s {c['reason']:>14} "
                      f"F {c['max_force']:.2e}  phi {f['packing_hull']:.4f}/{f['packing_interior']:.4f}  "
                      f"z {f['contacts_per_particle']:.3f}  lin {lin['mean']:.3f}%  "
                      f"idx {lin['tensor']['isotropy_index']:.4f}" + ("  (reused)" if "from" in rec else ""), flush=True)
    recs = collect(a.out)
    rows = paired(recs)
    for r in rows:
        v = (f"ratio {r['ratio_geomean']:.3g} [{r['ratio_ci95'][0]:.3g}, {r['ratio_ci95'][1]:.3g}]" if "ratio_geomean" in r
             else f"diff {r['diff_mean']:+.3g} ± {r['diff_se']:.2g} [{r['diff_ci95'][0]:+.3g}, {r['diff_ci95'][1]:+.3g}]")
        print(f"{r['scale']:5g} {r['figure']:>22}: damped {r['damped_mean']:.5g} fire {r['fire_mean']:.5g}  {v}  "
              f"p {r['p']:.3f}{'  DIFFERS' if r['differs'] else ''}")
    if a.json:
        write_json(a.json, {"schema": "grfsim-cure-compare/1", "device": sorted({r["device"] for r in recs}),
                            "commit": sorted({r["commit"] for r in recs}), "records": recs, "paired": rows})
    return 0
