"""Isotropic deviation against body size: GRF (each seed, and over seeds) and CP, by every
measure, with the fits of bench/delta_fits.py; the plot and the table.

    python bench/delta_size.py [PATHS...] [--plot docs/delta_size.png] [--json bench/data/delta_size.json]
        [--held bench/data/soft_spot_cpu.json ...]

PATHS: files or folders (searched recursively; default bench/data/size_cpu and
bench/data/device).  Read are bench/isotropy_size.py's records (schema grfsim-size-body/1,
one per body, or its collection grfsim-size/1; finite bodies only, periodic cells are
bench/periodic_compare.py's) and the older bench/paper.py files (a
"report" and "results"), of which only the dynamic delta is taken.

Measures (one point per body, measure and protocol): "linear", the linear isotropic
deviation (glued platens, mean over the four angles, %); "tensor", the elastic tensor's
isotropy index (max E - min E) / mean E, in %; "dynamic", the compression test's delta
(20%-particle strain, 0-4%, mean over angles, %) per protocol, with its strain windows and
the wall-strain delta beside it; "fabric" and "bond_fabric", the anisotropy of the contact
and bond fabrics (no unit).

Cures: bench/isotropy_size.py's bodies have the scene's cure ("default": cure.method "auto",
the damped cure with background damping "auto" below 100,000 particles and FIRE from there;
before that rule, the damped cure at every size; each point keeps its record's
``cure_method``); bench/paper.py files whose cure rows give no background damping
were cured with the fixed ratio 0.05 ("fixed 0.05": docs/findings.md, The cure), those that
give it had the default cure.  A default cure from a commit before the cure at force balance
(``BALANCED_CURE``, affb938: cured means an elastic residual under the tolerance) is
"default, older stop".  A body is
"not cured" when its cure did not end at rest (its record says so; older files: it used
its whole step limit).  Fits use the default-cure, cured bodies (a body read from two files
counts once; one run again at a later commit, by git, counts as its later run); the rest are drawn (an older cure: triangles; not cured: hollow) and left out.
"""
from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys

import numpy as np

import delta_fits as fits

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = [os.path.join(HERE, "data", "size_cpu"), os.path.join(HERE, "data", "device")]
BALANCED_CURE = "affb938"  # the cure at force balance: earlier default cures stopped by another rule
OLD_CURE_LIMIT = 200_000  # the older files' cure step limit: a body that used it all was not cured
THESIS = {"grf": 3.1575, "cp": 11.65, "n": 4659}  # mean over angles (SPEC section 6; CP 11.6-11.7)
PROTOCOLS = ("quasi_static", "thesis")
MEASURES = [("linear", None), ("tensor", None), ("dynamic", "quasi_static"), ("dynamic", "thesis"),
            ("fabric", None), ("bond_fabric", None), ("tensor_held", None)]


def _files(paths):
    for p in paths:
        if os.path.isdir(p):
            for root, _, names in sorted(os.walk(p)):
                for name in sorted(names):
                    if name.endswith(".json") and not name.startswith("."):
                        yield os.path.join(root, name)
        else:
            yield p


def record_points(r: dict, path: str) -> list[dict]:
    """A bench/isotropy_size.py record's points."""
    c = r["cure"]
    base = {"scale": r["scale"], "n": r["n"], "body": r["body"], "seed": r["seed"] if r["body"] == "GRF" else None,
            "device": r["device"], "commit": r["commit"], "cured": bool(c["cured"]),
            "cure": _default(r["commit"]), "cure_method": c["method"], "cure_steps": c["steps"],
            "file": os.path.relpath(path, HERE)}
    base["fit"] = base["cured"] and base["cure"] == "default"
    lin, fig = r["linear"], r["figures"]
    rows = [base | {"measure": "linear", "protocol": None, "value": lin["mean"], "per_angle": lin["isotropic_deviation"]},
            base | {"measure": "tensor", "protocol": None, "value": 100.0 * lin["tensor"]["isotropy_index"]},
            base | {"measure": "fabric", "protocol": None, "value": fig["fabric_anisotropy"]},
            base | {"measure": "bond_fabric", "protocol": None, "value": fig["bond_fabric_anisotropy"]}]
    for p, d in r["protocols"].items():
        rows.append(base | {"measure": "dynamic", "protocol": p, "value": d["mean"], "per_angle": d["isotropic_deviation"],
                            "windows": {w: _mean(v) for w, v in d["windows"].items()},
                            "wall_strain": _mean(d["wall_strain"]["isotropic_deviation"]),
                            "kinetic_to_elastic_max": d["kinetic_to_elastic_max"]})
    return rows


@functools.lru_cache(maxsize=None)
def _ancestor(a: str, b: str) -> bool:
    """Whether commit ``a`` is ``b`` or before it (git; False where git cannot tell)."""
    import subprocess
    a, b = (str(c).removesuffix("+dirty") for c in (a, b))
    try:
        return subprocess.run(["git", "merge-base", "--is-ancestor", a, b], cwd=HERE,
                              capture_output=True).returncode == 0
    except OSError:
        return False


def _default(commit: str) -> str:
    """"default" for a commit with the cure at force balance (BALANCED_CURE or after it, by
    git), "default, older stop" before it or where git cannot tell."""
    return "default" if _ancestor(BALANCED_CURE, commit) else "default, older stop"


def _mean(d: dict) -> float:
    v = [x for x in d.values() if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if len(v) == len(d) and v else float("nan")


def legacy_points(doc: dict, path: str) -> list[dict]:
    """An older bench/paper.py file's dynamic deltas."""
    rep = doc["report"]
    cures = {r["body"]: r for r in doc["results"] if r["stage"] == "cure"}

    def cure_of(name):
        r = cures.get(name, {})
        cured = r["cured"] if r.get("cured") is not None else r.get("steps", 0) < OLD_CURE_LIMIT
        bg = r.get("background_damping")  # given: the default cure (its background damping "auto")
        return bool(cured), "fixed 0.05" if bg is None else _default(doc["commit"]), r.get("steps")

    rows = []
    for p in (p for p in PROTOCOLS if p in rep["grf"]):
        bodies = [(f"grf_seed{s['seed']}", "GRF", s["seed"], s["n"], s["mean"], s["isotropic_deviation"])
                  for s in rep["grf"][p]["seeds"]]
        c = rep["cp"][p]
        bodies.append(("cp", "CP", None, c["n"], c["mean_over_angles"], c["isotropic_deviation"]))
        for name, body, seed, n, value, per_angle in bodies:
            cured, label, steps = cure_of(name)
            rows.append({"scale": rep["scale"], "n": n, "body": body, "seed": seed, "device": doc["device"],
                         "commit": doc["commit"], "cured": cured, "cure": label, "cure_steps": steps,
                         "file": os.path.relpath(path, HERE), "fit": cured and label == "default",
                         "measure": "dynamic", "protocol": p,
                         "value": value, "per_angle": per_angle})
    return rows


def read(paths) -> list[dict]:
    rows, seen = [], set()
    for path in _files(paths):
        try:
            with open(path) as f:
                doc = json.load(f)
        except (OSError, ValueError):
            continue
        if not isinstance(doc, dict):
            continue
        if doc.get("schema") == "grfsim-size-body/1":
            new = [] if doc.get("periodic") else record_points(doc, path)
        elif doc.get("schema") == "grfsim-size/1":  # finite bodies only (periodic cells: bench/periodic_compare.py)
            new = [x for r in doc["bodies"] if not r.get("periodic") for x in record_points(r, path)]
        elif "report" in doc and "results" in doc and "grf" in doc["report"]:
            new = legacy_points(doc, path)
        else:
            continue
        for x in new:  # a body read twice (its record and a collection) counts once
            key = (x["scale"], x["body"], x["seed"], x["measure"], x["protocol"], x["device"], x["commit"])
            if key not in seen:
                seen.add(key)
                rows.append(x)
    return _newest(rows)


def held_points(rows, paths) -> list[dict]:
    """The "tensor_held" points: every tensor point, a GRF body flagged by bench/soft_spot.py's
    check (files ``paths``; the same scale, seed and count, cured by the scene's cure) at its
    held index."""
    checked = {}
    for path in paths:
        with open(path) as f:
            for r in json.load(f)["records"]:
                checked[(r["scale"], r["seed"], r["n"])] = r
    out = []
    for x in rows:
        if x["measure"] != "tensor":
            continue
        h = checked.get((x["scale"], x["seed"], x["n"])) if x["body"] == "GRF" else None
        spot = h["soft_spot"] if h else None
        value = 100.0 * spot["isotropy_index_held"] if spot and spot["flagged"] else x["value"]
        out.append(x | {"measure": "tensor_held", "value": value, "spot_checked": h is not None,
                        "spot_flagged": bool(spot and spot["flagged"])})
    return out


def _newest(rows) -> list[dict]:
    """One point per body, measure, protocol and device: where a body was run again at a later
    commit (by git), the later run's (the same seed's body, measured again)."""
    keep = {}
    for x in rows:
        key = (x["scale"], x["body"], x["seed"], x["measure"], x["protocol"], x["device"])
        if key not in keep or (_ancestor(keep[key]["commit"], x["commit"]) and keep[key]["commit"] != x["commit"]):
            keep[key] = x
    return [x for x in rows if keep[(x["scale"], x["body"], x["seed"], x["measure"], x["protocol"], x["device"])] is x]


def _sel(rows, measure, protocol, body, **kw):
    return [r for r in rows if r["measure"] == measure and r["protocol"] == protocol and r["body"] == body
            and all(r[k] == v for k, v in kw.items())]


def summary(rows) -> list[dict]:
    """Per measure, protocol, scale and cure: GRF over its cured seeds (mean, sd), CP."""
    out = []
    for m, p in MEASURES:
        groups = sorted({(r["scale"], r["cure"], r["device"]) for r in rows if r["measure"] == m and r["protocol"] == p})
        for scale, cure, device in groups:
            g = _sel(rows, m, p, "GRF", scale=scale, cure=cure, device=device)
            c = _sel(rows, m, p, "CP", scale=scale, cure=cure, device=device)
            v = [r["value"] for r in g if r["cured"]]
            out.append({"measure": m, "protocol": p, "scale": scale, "cure": cure, "device": device,
                        "n": g[0]["n"] if g else (c[0]["n"] if c else None), "seeds": len(g), "cured_seeds": len(v),
                        "grf_mean": float(np.mean(v)) if v else None,
                        "grf_sd": float(np.std(v, ddof=1)) if len(v) > 1 else None,
                        "grf_not_cured": [r["value"] for r in g if not r["cured"]],
                        "cp": c[0]["value"] if c else None, "cp_cured": c[0]["cured"] if c else None,
                        "fit": bool(g and g[0]["fit"]), "commits": sorted({r["commit"] for r in g + c})})
    return out


def _once(rows) -> list[dict]:
    """Fit-eligible points, one per body, measure and protocol (a size study record before a
    paper file: the records are read first when their folder is named first)."""
    out, seen = [], set()
    for r in sorted(rows, key=lambda r: not r["file"].startswith("data/size")):
        key = (r["scale"], r["body"], r["seed"], r["measure"], r["protocol"])
        if r["fit"] and key not in seen:
            seen.add(key)
            out.append(r)
    return out


def fit_all(rows) -> dict:
    """Per measure: the GRF power law, its floor test, CP's power law, the crossing, GRF
    against CP at each size (fit-eligible points only)."""
    out = {}
    rows = _once(rows)
    for m, p in MEASURES:
        g = [r for r in _sel(rows, m, p, "GRF") if r["fit"]]
        c = sorted((r for r in _sel(rows, m, p, "CP") if r["fit"]), key=lambda r: r["n"])
        if not g:
            continue
        key = m if p is None else f"{m}_{p}"
        pl = fits.power_law([r["n"] for r in g], [r["value"] for r in g])
        cp_pl = fits.power_law([r["n"] for r in c], [r["value"] for r in c]) if len(c) >= 2 else None
        if cp_pl:
            cp_pl.pop("exponent_ci95_boot", None)  # one body per size: no bootstrap over seeds
        vs = []
        for cr in c:
            gs = [r["value"] for r in g if r["scale"] == cr["scale"]]
            if gs:
                vs.append({"scale": cr["scale"], "n": cr["n"]} | fits.versus_cp(gs, cr["value"]))
        out[key] = {"grf_power_law": fits.public(pl), "grf_floor": fits.public(fits.floor([r["n"] for r in g],
                                                                                        [r["value"] for r in g], pl)),
                    "cp_power_law": fits.public(cp_pl),
                    "crossing": fits.crossing(pl, [r["n"] for r in c], [r["value"] for r in c]) if pl else None,
                    "grf_versus_cp": vs}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="*", default=DEFAULT)
    ap.add_argument("--plot")
    ap.add_argument("--json")
    ap.add_argument("--held", nargs="+", help="bench/soft_spot.py's JSONs: add the tensor index with flagged "
                                              "soft spots held")
    a = ap.parse_args(argv)
    rows = read(tuple(a.paths))
    if a.held:
        rows = rows + held_points(rows, a.held)
    sm, ft = summary(rows), fit_all(rows)
    from delta_report import print_fits, print_table
    print_table(sm)
    print_fits(ft)
    if a.plot:
        from delta_plot import plot
        import datetime
        import sys
        plot(rows, ft, a.plot, THESIS, {"date": datetime.date.today().isoformat(), "commit": _commit(),
                                       "command": "python bench/delta_size.py " + " ".join(sys.argv[1:])})
    if a.json:
        _write_json(a.json, {"commit": _commit(), "thesis": THESIS, "points": rows, "summary": sm, "fits": ft})
    return 0


def _commit() -> str:
    import subprocess
    try:
        return subprocess.check_output(["git", "rev-parse", "--short", "HEAD"], text=True, cwd=HERE,
                                       stderr=subprocess.DEVNULL).strip()
    except Exception:
        return "unknown"


def _write_json(path: str, doc) -> None:
    """Atomically (temporary file, then rename); no warp import for a plot."""
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=1, default=float)
        f.write("\n")
    os.replace(tmp, path)


if __name__ == "__main__":
    sys.exit(main())
