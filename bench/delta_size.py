"""Isotropic deviation against body size (issue 7): GRF (each seed and the mean) and CP,
for each protocol, from `bench/paper.py` / `grfsim paper` JSON files of several scales.

    python bench/delta_size.py [FILES...] [--plot docs/delta_size.png] [--json PATH]

delta is the mean over the four cut angles of each specimen's isotropic deviation (%).  A
body whose cure stopped at its step limit (not at rest) is marked "not cured": its point is
drawn hollow and left out of the GRF means, since its deltas are of a body still moving.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(__file__)
# 0.2x and 1x: cured with the auto background damping (session 5, CPU); 10x and 100x: with
# the old fixed 0.05 (GPU runs of sessions 3-4; the 100x GRF body was not cured)
DEFAULT = [os.path.join(HERE, "data", f) for f in ("paper_small_cpu.json", "paper_thesis_cpu.json",
                                                     "device/paper_scale10_cuda.json",
                                                     "device/s4_h200/paper_scale100_cuda.json")]
CURE_LIMIT = 200_000  # the cure's default step limit when these files were made


def points(path: str) -> list[dict]:
    """One row per body and protocol: scale, body, seed, n, delta, cured, device, commit."""
    with open(path) as f:
        doc = json.load(f)
    rep = doc["report"]
    # newer files say whether each body was cured; older ones are judged by the step limit
    cured = {r["body"]: (r["cured"] if r.get("cured") is not None else r["steps"] < CURE_LIMIT)
             for r in doc["results"] if r["stage"] == "cure"}
    rows = []
    protocols = [p for p in ("quasi_static", "thesis") if p in rep["grf"]]
    for p in protocols:
        for s in rep["grf"][p]["seeds"]:
            name = f"grf_seed{s['seed']}"
            rows.append({"scale": rep["scale"], "body": "GRF", "seed": s["seed"], "n": s["n"], "protocol": p,
                         "delta": s["mean"], "cured": cured.get(name, True),
                         "device": doc["device"], "commit": doc["commit"], "file": os.path.relpath(path, HERE)})
        c = rep["cp"][p]
        rows.append({"scale": rep["scale"], "body": "CP", "seed": None, "n": c["n"], "protocol": p,
                     "delta": c["mean_over_angles"], "cured": cured.get("cp", True),
                     "device": doc["device"], "commit": doc["commit"], "file": os.path.relpath(path, HERE)})
    return rows


def summary(rows: list[dict]) -> list[dict]:
    """Per scale and protocol: GRF mean and sd over its cured seeds, CP, and their ratio."""
    out = []
    for p in sorted({r["protocol"] for r in rows}):
        for s in sorted({r["scale"] for r in rows if r["protocol"] == p}):
            g = [r for r in rows if r["protocol"] == p and r["scale"] == s and r["body"] == "GRF"]
            c = [r for r in rows if r["protocol"] == p and r["scale"] == s and r["body"] == "CP"]
            cured = [r["delta"] for r in g if r["cured"]]
            out.append({"protocol": p, "scale": s, "n": g[0]["n"] if g else None, "seeds": len(g),
                        "cured_seeds": len(cured),
                        "grf_mean": float(np.mean(cured)) if cured else None,
                        "grf_sd": float(np.std(cured, ddof=1)) if len(cured) > 1 else None,
                        "grf_uncured": [r["delta"] for r in g if not r["cured"]],
                        "cp": c[0]["delta"] if c else None,
                        "cp_over_grf": (c[0]["delta"] / np.mean(cured)) if c and cured else None,
                        "device": g[0]["device"] if g else None, "commit": g[0]["commit"] if g else None})
    return out


def plot(rows: list[dict], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    protocols = sorted({r["protocol"] for r in rows})
    fig, axes = plt.subplots(1, len(protocols), figsize=(6 * len(protocols), 4.8), squeeze=False)
    for ax, p in zip(axes[0], protocols):
        for body, colour in (("GRF", "tab:blue"), ("CP", "tab:red")):
            rs = [r for r in rows if r["protocol"] == p and r["body"] == body]
            for cured in (True, False):
                sel = [r for r in rs if r["cured"] == cured]
                if sel:
                    ax.scatter([r["n"] for r in sel], [r["delta"] for r in sel], s=28,
                               facecolors=colour if cured else "none", edgecolors=colour,
                               label=f"{body}{'' if cured else ' (not cured)'}" + (" seeds" if body == "GRF" else ""))
        sm = [x for x in summary(rows) if x["protocol"] == p]
        g = [(x["n"], x["grf_mean"]) for x in sm if x["grf_mean"] is not None]
        c = [(x["n"], x["cp"]) for x in sm if x["cp"] is not None]
        if g:
            ax.plot(*zip(*g), color="tab:blue", lw=1.5, label="GRF mean (cured seeds)")
        if c:
            ax.plot(*zip(*c), color="tab:red", lw=1.5, ls="--", label="CP")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("particles in the body")
        ax.set_ylabel("isotropic deviation delta, mean over angles (%)")
        ax.set_title(f"{p.replace('_', '-')} protocol")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=120)
    os.replace(tmp, path)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*", default=DEFAULT)
    ap.add_argument("--plot")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    rows = [r for f in a.files for r in points(f)]
    sm = summary(rows)
    print(f"{'protocol':>12} {'scale':>6} {'n':>8} {'GRF mean ± sd (cured seeds)':>28} {'not cured':>10} {'CP':>6} "
          f"{'CP/GRF':>7}  device")
    for x in sm:
        g = "-" if x["grf_mean"] is None else f"{x['grf_mean']:.2f} ± {x['grf_sd'] or 0:.2f} ({x['cured_seeds']})"
        nc = ", ".join(f"{v:.2f}" for v in x["grf_uncured"]) or "-"
        ratio = "-" if x["cp_over_grf"] is None else f"{x['cp_over_grf']:.2f}"
        print(f"{x['protocol']:>12} {x['scale']:>6g} {x['n']:>8} {g:>28} {nc:>10} {x['cp']:>6.2f} {ratio:>7}  "
              f"{x['device']} {x['commit']}")
    if a.plot:
        plot(rows, a.plot)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"points": rows, "summary": sm}, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
