"""``grfsim paper``'s report: the bodies' summaries over seeds (``summarise``), the table beside
the thesis's values (``format_report``) and a warning for each body not cured."""
from __future__ import annotations

import math

import numpy as np

THESIS = {"grf": {"0": 3.17, "30": 2.64, "60": 3.60, "90": 3.22}, "cp": {"0": 11.6, "30": 11.7, "60": 11.6, "90": 11.7},
          "source": "Coppola 2017, table of isotropic deviations (CP: about 11.6-11.7% each)"}
ANGLES = [0.0, 30.0, 60.0, 90.0]


def _nanmean(values) -> float:
    a = np.asarray(values, dtype=float)
    return float(np.nanmean(a)) if np.isfinite(a).any() else float("nan")


def _nanmax(values) -> float:
    a = np.asarray(values, dtype=float)
    return float(np.nanmax(a)) if np.isfinite(a).any() else float("nan")


def _pm(x: dict, n: int, mean: str = ".2f", sd: str = "<8.2f") -> str:
    """'mean ± sd' over n seeds; the mean alone (padded to the same width) for one seed: one
    value has no spread to print."""
    if n > 1 and math.isfinite(x["std"]):
        return f"{x['mean']:{mean}} ± {x['std']:{sd}}"
    return f"{x['mean']:{mean}}   " + " " * len(f"{0.0:{sd}}")


def _stats(values):
    a = np.asarray(values, dtype=float)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else 0.0,
            "min": float(a.min()), "max": float(a.max())}


def summarise(summaries: list[dict], protocols, scale: float) -> dict:
    grf = [s for s in summaries if s["name"].startswith("grf")]
    cp = next(s for s in summaries if s["name"] == "cp")
    keys = [str(int(a)) for a in ANGLES]
    rep = {"scale": scale, "thesis": THESIS, "protocols": list(protocols), "grf": {}, "cp": {}}
    for p in protocols:
        per_seed = [{"seed": s["seed"], "n": s["n"], "isotropic_deviation": s["protocols"][p]["isotropic_deviation"],
                     "windows": {w: v["isotropic_deviation"] for w, v in s["protocols"][p]["windows"].items()},
                     "mean": s["protocols"][p]["mean"]} for s in grf]
        mean = {k: _stats([x["isotropic_deviation"][k] for x in per_seed])["mean"] for k in keys}
        spread = {k: _stats([x["isotropic_deviation"][k] for x in per_seed]) for k in keys}
        windows = {w: {k: _stats([x["windows"][w].get(k, float("nan")) for x in per_seed]) for k in keys}
                   for w in per_seed[0]["windows"]}
        c = cp["protocols"][p]
        cpd = c["isotropic_deviation"]
        block_g = {"isotropic_deviation": mean, "spread": spread, "seeds": per_seed, "windows": windows,
                   "mean_over_angles": _stats([x["mean"] for x in per_seed]),
                   "kinetic_to_work_max": _nanmax([s["protocols"][p]["kinetic_to_work_max"] for s in grf]),
                   "kinetic_to_elastic_max": _nanmax([s["protocols"][p]["kinetic_to_elastic_max"] for s in grf]),
                   "fabric_anisotropy_body": _stats([s["fabric_anisotropy_body"] for s in grf]),
                   "n": [s["n"] for s in grf]}
        block_c = {"isotropic_deviation": cpd,
                   "windows": {w: v["isotropic_deviation"] for w, v in c["windows"].items()},
                   "mean_over_angles": c["mean"],
                   "pairs": {"0-60": abs(cpd["0"] - cpd["60"]), "30-90": abs(cpd["30"] - cpd["90"])},
                   "kinetic_to_work_max": c["kinetic_to_work_max"], "kinetic_to_elastic_max": c["kinetic_to_elastic_max"],
                   "fabric_anisotropy_body": cp["fabric_anisotropy_body"], "n": cp["n"]}
        rep["grf"][p] = block_g
        rep["cp"][p] = block_c
    # SPEC section 7: the top-level deltas are those of the first (default) protocol
    if protocols:
        p0 = protocols[0]
        rep["grf"]["isotropic_deviation"] = rep["grf"][p0]["isotropic_deviation"]
        rep["grf"]["seeds"] = rep["grf"][p0]["seeds"]
        rep["cp"]["isotropic_deviation"] = rep["cp"][p0]["isotropic_deviation"]
    rep["grf"]["linear"] = _linear_block(grf, keys)
    rep["cp"]["linear"] = _linear_block([cp], keys)
    rep["bodies"] = [{k: v for k, v in s.items() if k != "protocols"} for s in summaries]
    rep["warnings"] = [f"{s['name']}: {w}" for s in summaries for w in s.get("warnings", [])]  # grfsim.quality's
    return rep


def _linear_block(bodies: list[dict], keys) -> dict:
    """The linear response over bodies: stiffness and linear delta by angle (mean, sd),
    their mean over angles, the tensor's isotropy index and E."""
    lin = [b["linear"] for b in bodies]
    out = {"isotropic_deviation": {k: _stats([x["isotropic_deviation"][k] for x in lin]) for k in keys},
           "stiffness": {k: _stats([x["stiffness"][k] for x in lin]) for k in keys},
           "mean_over_angles": _stats([x["mean"] for x in lin]),
           "isotropy_index": _stats([x["tensor"]["isotropy_index"] for x in lin]),
           "distance_to_isotropic": _stats([x["tensor"]["distance_to_isotropic"] for x in lin]),
           "E_mean": _stats([x["tensor"]["E_mean"] for x in lin]),
           "nu_mean": _stats([x["tensor"]["nu_mean"] for x in lin])}
    if len(lin) == 1:
        d = lin[0]["isotropic_deviation"]
        out["pairs"] = {"0-60": abs(d["0"] - d["60"]), "30-90": abs(d["30"] - d["90"])}
    return out


def format_report(rep: dict) -> list[str]:
    keys = [str(int(a)) for a in ANGLES]
    lines = []
    for p in rep["protocols"]:
        g, c = rep["grf"][p], rep["cp"][p]
        nseeds = len(g["seeds"])
        lines.append("")
        lines.append(f"isotropic deviation delta (%), {p} protocol, strain 0-4% (20%-particle measure); "
                     f"GRF n = {g['n'][0]}, CP n = {c['n']}")
        head = f"GRF mean ± sd ({nseeds} seeds)" if nseeds > 1 else "GRF (1 seed)"
        lines.append(f"{'angle':>6} | {'thesis GRF':>10} | {head:>26} | "
                     f"{'per seed':>24} | {'CP':>7} | {'thesis CP':>9}")
        for k in keys:
            ps = " ".join(f"{x['isotropic_deviation'][k]:7.2f}" for x in g["seeds"])
            lines.append(f"{k:>6} | {THESIS['grf'][k]:10.2f} | {_pm(g['spread'][k], nseeds, '15.2f')} | "
                         f"{ps:>24} | {c['isotropic_deviation'][k]:7.2f} | {THESIS['cp'][k]:9.1f}")
        mg, mc = g["mean_over_angles"], c["mean_over_angles"]
        lines.append(f"{'mean':>6} | {np.mean(list(THESIS['grf'].values())):10.2f} | {_pm(mg, nseeds, '15.2f')} | "
                     f"{'':>24} | {mc:7.2f} | {np.mean(list(THESIS['cp'].values())):9.1f}")
        lines.append("windows (mean over angles" + ("; GRF: mean ± sd over seeds):" if nseeds > 1 else "):"))
        for w, rng in (("toe", "0-0.5%"), ("linear", "0.5-2%"), ("large", "2-4%")):
            gm = [_nanmean([x["windows"][w].get(k, np.nan) for k in keys]) for x in g["seeds"]]
            cm = _nanmean([c["windows"][w].get(k, np.nan) for k in keys])
            sd = float(np.std(gm, ddof=1)) if len(gm) > 1 else math.nan
            lines.append(f"  {w:>6} ({rng:>7}): GRF {_pm({'mean': _nanmean(gm), 'std': sd}, len(gm), '7.2f', '<6.2f')} "
                         f"CP {cm:7.2f}"
                         + ("  (not reached by every specimen)" if not np.isfinite([*gm, cm]).all() else ""))
        lines.append(f"CP pairs the hexagonal symmetry predicts: |d0 - d60| = {c['pairs']['0-60']:.3g}, "
                     f"|d30 - d90| = {c['pairs']['30-90']:.3g} (percentage points)")
        lines.append(f"quasi-static check: kinetic / wall work <= {_nanmax([g['kinetic_to_work_max'], c['kinetic_to_work_max']]):.3g}"
                     f", kinetic / stored elastic <= {_nanmax([g['kinetic_to_elastic_max'], c['kinetic_to_elastic_max']]):.3g} "
                     f"(second half of the test)")
        lines.append(f"fabric anisotropy of the cured body: GRF {g['fabric_anisotropy_body']['mean']:.4f}, "
                     f"CP {c['fabric_anisotropy_body']:.4f}")
        ratio = mc / mg["mean"] if mg["mean"] else float("nan")
        lines.append(f"finding: CP/GRF mean delta = {ratio:.2f} (thesis: "
                     f"{np.mean(list(THESIS['cp'].values())) / np.mean(list(THESIS['grf'].values())):.2f})")
    lines += [""] + _linear_lines(rep, keys)
    lines += cure_warnings(rep)
    lines += breakdown_lines(rep)
    lines.append(f"total {rep.get('seconds', float('nan')):.1f} s on {rep.get('device', '?')}")
    return lines


def _linear_lines(rep: dict, keys) -> list[str]:
    g, c = rep["grf"]["linear"], rep["cp"]["linear"]
    n = len(rep["grf"][rep["protocols"][0]]["seeds"]) if rep.get("protocols") else 1
    out = ["linear response (stiffness matrix, settled specimens, glued platens):",
           "  linear delta (%)  " + "  ".join(f"{k:>13}" for k in keys) + "     mean",
           ("  GRF (mean ± sd)   " if n > 1 else "  GRF               ")
           + "  ".join(_pm(g['isotropic_deviation'][k], n, '6.2f', '<4.2f') for k in keys)
           + f"  {g['mean_over_angles']['mean']:7.2f}",
           "  CP                " + "  ".join(f"{c['isotropic_deviation'][k]['mean']:13.2f}" for k in keys)
           + f"  {c['mean_over_angles']['mean']:7.2f}",
           f"  body tensor: isotropy index (max E - min E) / mean E: GRF {_pm(g['isotropy_index'], n, '.4f', '.4f').rstrip()}"
           f", CP {c['isotropy_index']['mean']:.2e}; E: GRF {g['E_mean']['mean']:.4g}, "
           f"CP {c['E_mean']['mean']:.4g}; nu: GRF {g['nu_mean']['mean']:.3f}, CP {c['nu_mean']['mean']:.3f}",
           f"  CP pairs: |d0 - d60| = {c['pairs']['0-60']:.2g}, |d30 - d90| = {c['pairs']['30-90']:.2g} (percentage points)"]
    return out


def cure_warnings(rep: dict) -> list[str]:
    """A line for each body the cure did not bring to rest: its deltas are not of a cured body."""
    out = []
    for b in rep.get("bodies", []):
        cure = b.get("cure") or {}
        if cure and not cure.get("cured", True):
            out.append(f"WARNING: {b['name']} was not cured ({cure.get('reason')} after {cure.get('steps')} steps, "
                       f"kinetic energy per particle {cure.get('kinetic_per_particle', float('nan')):.3g} "
                       f"m0 (D0 omega0)^2): its deltas are of a body still moving; raise cure.max_steps")
    return out


def breakdown(summaries: list[dict], seconds: float) -> dict:
    """The experiment's stage breakdown (docs/results.md): each stage's rows summed over the
    bodies (a row of bodies run together counted once), and the total against the
    experiment's ``seconds`` (with worker processes the bodies overlap: their seconds add
    up to more than the wall time)."""
    from ..pipeline import breakdown_row, total_breakdown

    sums = {}
    for s in summaries:
        for name, row in s.get("breakdown", {}).get("stages", {}).items():
            if row.get("together") and name in sums:
                continue
            acc = sums.setdefault(name, [0.0, 0, 0.0, 0.0])
            acc[0] += row["seconds"]
            acc[1] += row["particle_steps"]
            acc[2] += row["stepping_seconds"]
            acc[3] += row["particle_steps"] / row["plain_rate"] if row["plain_rate"] else 0.0
    rows = {name: breakdown_row(*acc) for name, acc in sums.items()}
    return {"stages": rows, "total": total_breakdown(rows, seconds)}


def breakdown_lines(rep: dict) -> list[str]:
    """One line per stage that steps: its seconds, particle-steps and share of the plain rate,
    summed over the bodies (bodies run in several processes add up to more than the wall time)."""
    rows = rep.get("breakdown", {}).get("stages", {})
    parts = [f"{name} {r['seconds']:.1f} s ({r['particle_steps']:.3g} particle-steps, {r['fraction']:.0%})"
             for name, r in rows.items() if r["particle_steps"] and r["fraction"] is not None]
    return ["stages, summed over the bodies (share of the plain step rate): " + ", ".join(parts)] if parts else []
