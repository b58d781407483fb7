"""bench/delta_size.py's figure: four log-log panels against the particle count, (a) the
linear response (linear delta, tensor isotropy index), (b, c) the dynamic delta by protocol,
(d) the fabric anisotropies.  GRF seeds as small points, the mean over cured seeds with
error bars of one sd over seeds, CP joined by a dashed line, the fitted GRF power law thin;
not cured: hollow; an older cure (fixed 0.05, or the default before the force-balance stop):
triangles; the thesis's values: stars."""
from __future__ import annotations

import os

import numpy as np

PANELS = [("(a) linear response", [("linear", None, "o", "linear delta (%)"),
                                  ("tensor", None, "s", "tensor isotropy index (%)")]),
          ("(b) dynamic test, quasi-static protocol", [("dynamic", "quasi_static", "o", "delta (%)")]),
          ("(c) dynamic test, thesis protocol", [("dynamic", "thesis", "o", "delta (%)")]),
          ("(d) fabric", [("fabric", None, "o", "contacts"), ("bond_fabric", None, "s", "bonds")])]
COLOUR = {"GRF": "tab:blue", "CP": "tab:red"}


def _scatter(ax, rs, colour, marker, size, alpha, label=None):
    for cured in (True, False):
        sel = [r for r in rs if r["cured"] == cured]
        if sel:
            ax.scatter([r["n"] for r in sel], [r["value"] for r in sel], s=size, marker=marker, alpha=alpha,
                       facecolors=colour if cured else "none", edgecolors=colour,
                       label=None if label is None else label + ("" if cured else " (not cured)"))


def _means(ax, rs, colour, marker, label):
    by = {}
    for r in rs:
        if r["cured"]:
            by.setdefault(r["scale"], []).append(r)
    pts = sorted((np.mean([r["n"] for r in v]), np.mean([r["value"] for r in v]),
                  np.std([r["value"] for r in v], ddof=1) if len(v) > 1 else 0.0) for v in by.values())
    if pts:
        n, m, sd = map(np.array, zip(*pts))
        lo = np.minimum(sd, 0.95 * m)  # a log axis cannot show a bar below zero
        ax.errorbar(n, m, yerr=[lo, sd], color=colour, marker=marker, ms=6, lw=1.2, capsize=3, label=label)


def _panel(ax, rows, fits, items):
    for measure, protocol, marker, what in items:
        sel = [r for r in rows if r["measure"] == measure and r["protocol"] == protocol]
        for body, colour in COLOUR.items():
            mine = [r for r in sel if r["body"] == body and r["cure"] == "default"]
            old = [r for r in sel if r["body"] == body and r["cure"] != "default"]
            if body == "GRF":
                _scatter(ax, mine, colour, marker, 14, 0.35)
                _means(ax, mine, colour, marker, f"GRF {what}, mean ± sd over seeds")
            else:
                cp = sorted(mine, key=lambda r: r["n"])
                _scatter(ax, cp, colour, marker, 36, 0.9, f"CP {what}")
                if len(cp) > 1:
                    ax.plot([r["n"] for r in cp], [r["value"] for r in cp], color=colour, ls="--", lw=1)
            if old:
                _scatter(ax, old, colour, "^", 30, 0.8, f"{body} {what}, older cure (fixed 0.05 or an older stop)")
        key = measure if protocol is None else f"{measure}_{protocol}"
        pl = (fits.get(key) or {}).get("grf_power_law")
        if pl:
            ns = [r["n"] for r in sel if r["fit"] and r["body"] == "GRF"]
            x = np.geomspace(min(ns), max(ns), 50)
            ci = pl.get("exponent_ci95_boot") or [np.nan, np.nan]
            ax.plot(x, pl["prefactor"] * x ** pl["exponent"], color="tab:blue", lw=0.8, alpha=0.8,
                    label=f"GRF fit: n^{pl['exponent']:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]")


def footer(rows: list[dict], meta: dict) -> str:
    """The figure's provenance: when and by which command and commit it was drawn, and the
    devices and commits of the records it draws."""
    devices = ", ".join(sorted({r["device"] for r in rows}))
    commits = ", ".join(sorted({str(r["commit"]) for r in rows}))
    return (f"{meta.get('date', '')} · drawn at commit {meta.get('commit', 'unknown')} by "
            f"`{meta.get('command', 'python bench/delta_size.py')}`\nrecords: {devices}; commits {commits}")


def plot(rows: list[dict], fits: dict, path: str, thesis: dict, meta: dict | None = None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12.5, 9.5))
    for ax, (title, items) in zip(axes.ravel(), PANELS):
        _panel(ax, rows, fits, items)
        if items[0][0] == "dynamic":
            ax.scatter([thesis["n"]], [thesis["grf"]], marker="*", s=120, color="tab:blue", edgecolors="k",
                       label="thesis GRF", zorder=5)
            ax.scatter([thesis["n"]], [thesis["cp"]], marker="*", s=120, color="tab:red", edgecolors="k",
                       label="thesis CP", zorder=5)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("particles in the body")
        ax.set_ylabel("anisotropy (no unit)" if items[0][0] == "fabric" else "%")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.text(0.01, 0.005, footer(rows, meta or {}), fontsize=6.5, va="bottom", ha="left", color="0.3")
    fig.tight_layout(rect=(0, 0.035, 1, 1))
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
    plt.close(fig)
