"""Stability map (issue 6, second half): for stiff and extreme scenes, which steps per
period run stable, and does the default (50) stay finite and bounded?

    python bench/stability.py [--spp 10 20 35 50 100 200 400] [--periods 60] [--json PATH]

Each case is a small 2D body (GRF fill, ~200-400 particles); a run is "stable" when the
engine's guard (non-finite values, a particle moving > 0.5 D0 in a step, energy growing
without external work, a collapsing body) never fires over the same physical time at every
step (``--periods`` periods of the stiffest pair, 2 pi / omega0 each), checked every 100
steps.  A fixed number of steps would cover less time at smaller steps and call a slow
physical event "stable" there.  A run the guard stops as a collapse (the model has no
equilibrium) is marked so: no step cures it.  The table gives the smallest stable steps
per period (the largest stable step) and the outcome at the default.
"""
from __future__ import annotations

import argparse
import json
import math
import os
from dataclasses import replace

import common  # noqa: E402,F401  (grfsim on the path)

import numpy as np  # noqa: E402

from grfsim import CollapseError, InstabilityError, Simulation  # noqa: E402
from grfsim.bands import ATTRACTION, CONTACT, ZERO, Band, BandedForce, Edge  # noqa: E402
from grfsim.fill import grf, make_body  # noqa: E402
from grfsim.engine import gyration_radius as _gyration_radius  # noqa: E402
from common import commit, device_name  # noqa: E402


def base(o_max=0.285, alpha=0.9995, radius=14.0, M=5000):
    f = grf({"shape": "disk", "center": [0, 0], "radius": radius}, 1.0, alpha, o_max, M, seed=2, device="cpu")
    return f


def cases():
    f = base()
    b = make_body(f)
    n = b.n
    out = {}
    out["default (thesis material)"] = b
    k = np.full(n, 62.83)
    k[::2] *= 1e6
    out["stiffness ratio 1e6"] = replace(b, k_c=k, k_t=k / 3, c_c=2 * np.sqrt(k * b.masses()), c_t=2 * np.sqrt(k / 3 * b.masses()))
    # the same without the tensile band: the stiffness contrast alone, for the step rule
    out["stiffness ratio 1e6, no tension"] = replace(out["stiffness ratio 1e6"], k_t=0.0, c_t=0.0, attraction_ratio=1.0)
    for beta in (1.0, 10.0, 1e3, 1e4):
        out[f"beta D0 = {beta:g}"] = make_body(f, beta=beta)
    for beta in (1.0, 10.0):  # smooth edges without the tensile band's long tail
        out[f"beta D0 = {beta:g}, no tension"] = make_body(f, beta=beta, k_t=0.0, c_t=0.0, attraction_ratio=1.0)
    r = np.asarray(f.radius).copy()
    r[::10] *= 10.0  # radius ratio 100 between the largest and the smallest (0.1 .. 10)
    r[1::10] *= 0.1
    big = replace(f, radius=r)
    out["radius ratio 100"] = make_body(big)
    out["O_max = 0.9 at fill"] = make_body(base(o_max=0.9, M=3000, radius=6.0))
    out["zero damping"] = make_body(f, c_c=0.0, c_t=0.0)
    out["k_t = 0.45 k_c"] = make_body(f, k_t=0.45 * 62.83)  # the stiffest tension this body holds
    out["k_t = k_c / 2"] = make_body(f, k_t=62.83 / 2)
    out["k_t = k_c"] = make_body(f, k_t=62.83)
    out["k_t = 100 k_c"] = make_body(f, k_t=100 * 62.83)
    # tension far above compression with an equilibrium: a narrow band (R = 1.05 r) keeps
    # the attraction's wells shallow
    for q in (10.0, 100.0):
        out[f"k_t = {q:g} k_c, attraction ratio 1.05"] = make_body(f, k_t=q * 62.83, attraction_ratio=1.05)
    # under load: pulled apart (an expansion velocity field), undamped, pairs cross the edge
    for beta in (50.0, 1e4):
        bb = make_body(f, beta=beta, c_c=0.0, c_t=0.0)
        out[f"pulled apart, undamped, beta D0 = {beta:g}"] = bb.with_state(
            bb.position, 0.05 * (bb.position - bb.position.mean(axis=0)))
    # a force that does step up across a sharp edge away from contact: a hard core 10x k_c
    # inside 10% overlap (O_max 0.15 fill: pairs sit on the edge), undamped
    core = Edge("contact", 0.9)
    hard = BandedForce((Band(ZERO, core, 10 * 62.83), Band(core, CONTACT, "k_c"), Band(CONTACT, ATTRACTION, "k_t")))
    hc = make_body(base(o_max=0.15), beta=1e3, c_c=0.0, c_t=0.0)
    out["hard core, sharp edge (beta D0 = 1e3), undamped"] = (hc, hard)
    return out


# cases slow per step (2,233 particles, 253 neighbours each): a shorter time, the cure's first periods
PERIODS = {"O_max = 0.9 at fill": 2.0}


def run(body, spp, periods):
    """(verdict, note, effective steps per period, periods run, radius of gyration at the end
    over the start's, energy rise): verdict is 'stable', 'unstable' (the step) or 'collapse'
    (the model).  The energy rise is the largest climb of the total energy above its lowest
    value so far, over |E| at the start: a damped body's energy may only fall, so a rise
    above rounding is the step's doing, collapse or not."""
    force = None
    if isinstance(body, tuple):
        body, force = body
    try:
        sim = Simulation(body, force=force, device="cpu", precision="float32", steps_per_period=spp)
    except InstabilityError as e:
        return "unstable", f"at start: {e}", None, 0.0, None, None
    eff = sim.effective_steps_per_period
    kind, msg = "stable", ""
    d = sim.diagnostics()
    E0 = low = d.total
    rise = 0.0
    try:
        while sim.t < periods * 2 * math.pi:  # the step may shorten on the way (damping refreshes)
            sim.step(100)
            d = sim.diagnostics()
            if math.isfinite(d.total):
                rise, low = max(rise, d.total - low), min(low, d.total)
            sim.check(d)
    except (InstabilityError, CollapseError) as e:
        kind, msg = ("collapse" if isinstance(e, CollapseError) else "unstable"), str(e)
    done = sim.t / (2 * math.pi)
    if kind == "stable":
        note = f"dt limited by {sim.dt_limited_by}"
        if sim.damping_refreshes:
            note += (f", the damping bound refreshed {sim.damping_refreshes}x as the body densified "
                     f"(ends at {sim.effective_steps_per_period:.0f} steps per period)")
    else:
        note = msg.split(". Change")[0] + f" (period {done:.1f})"
    x = sim.positions()
    rg = _gyration_radius(x) / _gyration_radius(body.position) if np.all(np.isfinite(x)) else None
    return kind, note, eff, done, rg, rise / max(abs(E0), 1e-30)


def markdown(doc: dict) -> str:
    """The map as a markdown table (docs/accuracy.md), from a --json file."""
    mark = {"stable": "ok", "unstable": "--", "collapse": "CC"}
    head = " / ".join(f"{s:g}" for s in doc["spp"])
    lines = [f"| case (2D GRF body, 219 particles unless noted) | requested {head} steps per period (effective at the "
             "start in brackets) | smallest stable | at the default (50) | Rg / Rg0 at the end (default) | energy rise "
             "(default), of abs(E0) |",
             "|---|---|---|---|---|---|"]
    for r in doc["results"]:
        marks = " ".join(mark[v] + (f"({e:.0f})" if e else "")
                         for v, e in zip(r["verdict"].values(), r["effective_steps_per_period"].values()))
        name = r["case"]
        if r["n"] != 219:
            name += f" ({r['n']} particles)"
        if r["periods"] != doc["periods"]:
            name += f", {r['periods']:g} periods"
        small = "none" if r["smallest_stable_steps_per_period"] is None else f"{r['smallest_stable_steps_per_period']:g}"
        verdict = r["default_verdict"]
        if verdict == "stable":
            note = "stable: " + r["default_note"]
        else:
            note = f"**{verdict}** at period {r['periods_run'].get('50', float('nan')):.1f}"
        rg, rise = r["default_gyration_ratio"], r.get("default_energy_rise")
        rise = "-" if rise is None else f"{rise:.1e}"
        lines.append(f"| {name} | {marks} | {small} | {note} | {'-' if rg is None else f'{rg:.2f}'} | {rise} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=float, nargs="+", default=[10, 20, 35, 50, 100, 200, 400])
    ap.add_argument("--periods", type=float, default=60.0, help="physical time of every run (default 60 periods)")
    ap.add_argument("--only", nargs="+", help="run only the cases whose names start with these")
    ap.add_argument("--json")
    ap.add_argument("--table", metavar="JSON", help="print the map of a --json file as a markdown table and stop")
    a = ap.parse_args()
    if a.table:
        with open(a.table) as f:
            print(markdown(json.load(f)))
        return
    rows = []
    mark = {"stable": "ok", "unstable": "--", "collapse": "CC"}
    for name, body in cases().items():
        if a.only and not any(name.startswith(o) for o in a.only):
            continue
        periods = PERIODS.get(name, a.periods)
        res = {spp: run(body, spp, periods) for spp in a.spp}
        stable = [s for s, r in res.items() if r[0] == "stable"]
        default = res.get(50.0) or run(body, 50.0, periods)
        nb = body[0].n if isinstance(body, tuple) else body.n
        row = {"case": name, "n": nb, "periods": periods,
               "smallest_stable_steps_per_period": min(stable) if stable else None,
               "verdict": {f"{s:g}": r[0] for s, r in res.items()},
               "stable": {f"{s:g}": r[0] == "stable" for s, r in res.items()},
               "note": {f"{s:g}": r[1] for s, r in res.items()},
               "effective_steps_per_period": {f"{s:g}": r[2] for s, r in res.items()},
               "periods_run": {f"{s:g}": r[3] for s, r in res.items()},
               "gyration_ratio": {f"{s:g}": r[4] for s, r in res.items()},
               "energy_rise": {f"{s:g}": r[5] for s, r in res.items()},
               "default_verdict": default[0], "default_stable": default[0] == "stable",
               "default_note": default[1], "default_effective_steps_per_period": default[2],
               "default_gyration_ratio": default[4], "default_energy_rise": default[5]}
        rows.append(row)
        marks = " ".join(mark[r[0]] + (f"({r[2]:.0f})" if r[2] else "") for r in res.values())
        rg = f"{default[4]:.3f}" if default[4] is not None else "-"
        print(f"{name:>28} n={nb:4d} | {marks} | smallest stable {row['smallest_stable_steps_per_period']} | "
              f"default: {default[0].upper()}, Rg/Rg0 {rg}, energy rise {default[5]} ({default[1]})", flush=True)
        if a.json:  # every case as it ends (the whole map takes a while)
            out = {"device": device_name("cpu"), "commit": commit(), "periods": a.periods, "spp": a.spp,
                   "results": rows}
            with open(a.json + ".tmp", "w") as f:
                json.dump(out, f, indent=1)
            os.replace(a.json + ".tmp", a.json)


if __name__ == "__main__":
    main()
