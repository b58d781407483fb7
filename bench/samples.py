"""What one sample of a simulation costs beside a step: the diagnostics (one launch over every
particle and pair, one read), the positions read back with the strain layers' means taken
from them on the host (how a test sampled before ``engine.LayerMeans``), the same means
summed on the device (``LayerMeans``: how it samples now), and a plain step, each timed
alone (the device synchronised before each clock read), medians of ``--repeats``.

    python bench/samples.py [--device cpu|cuda:0] [--n N ...] [--slots S ...] [--repeats R]
                            [--json PATH]

--profile: the device's kernels, copies and memsets of a diagnostics call and of a layers
call (CUDA; ms a call, over 20 calls), beside their wall time.
--lanes: threads a particle of the diagnostics kernel (``DIAGNOSTIC_LANES``; 0: the default,
by the particle count), timed by turns like the columns.
--slots: the diagnostics buffer's columns (``grfsim.engine.diagnostics.DIAGNOSTIC_SLOTS``;
the CPU always takes one): each count is timed on the same simulation by turns, so their
ratio comes from one run.  One column puts every particle's atomic sums on one address.
The body is bench/step.py's GRF-like 2D body (radii 1 to 0.5, the banded scene), its fill
relaxed for 200 steps.
"""
from __future__ import annotations

import argparse
import sys

import common  # noqa: E402,F401  (grfsim on the path)

import numpy as np  # noqa: E402
import warp as wp  # noqa: E402

from common import provenance, write_json  # noqa: E402
from grfsim import Simulation  # noqa: E402
from grfsim.engine import diagnostics as diag  # noqa: E402
from grfsim.engine.layers import LayerMeans  # noqa: E402
from grfsim.stages.compression import STRAIN_LAYER  # noqa: E402
from step import _median_time as timed, grf_like_body  # noqa: E402


def device_work(fn, calls: int = 20) -> dict:
    """ms a call of each kernel, copy and memset ``fn`` launches (Warp's CUDA timing)."""
    flags = wp.TIMING_KERNEL | wp.TIMING_KERNEL_BUILTIN | wp.TIMING_MEMCPY | wp.TIMING_MEMSET
    wp.timing_begin(cuda_filter=flags)
    for _ in range(calls):
        fn()
    out = {}
    for r in wp.timing_end():
        name = r.name.replace("forward kernel ", "").split("__locals__")[-1]
        out[name] = out.get(name, 0.0) + r.elapsed / calls
    return {k: round(v, 4) for k, v in sorted(out.items(), key=lambda kv: -kv[1])}


def measure(device: str, n: int, slots: list[int], repeats: int, profile: bool = False, lanes=(1,)) -> dict:
    default_lanes, default_slots = diag.DIAGNOSTIC_LANES, diag.DIAGNOSTIC_SLOTS
    body = grf_like_body(n, 2, "banded", device)
    sim = Simulation(body, device=device)
    sim.step(200)
    sim.lists.steps_to_check = 10**9  # steps alone: no look at the motion in the timing
    sim.step(1)  # (capture outside the timing)
    # one specimen's strain layers: the bottom, top, left and right STRAIN_LAYER of the body
    p, q = body.position, max(1, int(round(STRAIN_LAYER * body.n)))
    oy, ox = np.argsort(p[:, 1], kind="stable"), np.argsort(p[:, 0], kind="stable")
    sets = [(oy[:q], 1), (oy[-q:], 1), (ox[:q], 0), (ox[-q:], 0)]
    layers = LayerMeans(sim, sets, [sim.units.D0] * 4)

    def host_means():
        x = sim.positions()
        return [x[ix, a].mean() for ix, a in sets]

    row = {"n": body.n, "step_seconds": timed(lambda: sim.step(1), device, repeats),
           "positions_seconds": timed(host_means, device, repeats),
           "layer_means_seconds": timed(layers.means, device, repeats), "diagnostics_seconds": {}}
    for s in slots:
        diag.DIAGNOSTIC_SLOTS = s
        sim.state._diagnostics_buffer = None
        sim.diagnostics()  # (the buffer made outside the timing)
        row["diagnostics_seconds"][str(diag.slots_for(device))] = timed(sim.diagnostics, device, repeats)
    diag.DIAGNOSTIC_SLOTS = slots[-1]
    sim.state._diagnostics_buffer = None
    row["diagnostics_lanes_seconds"] = {}
    for ln in lanes:
        diag.DIAGNOSTIC_LANES = ln or None  # 0: by the particle count (the default)
        sim.diagnostics()
        key = str(diag.lanes_for(device, sim.n)) + ("" if ln else " (default)")
        row["diagnostics_lanes_seconds"][key] = timed(sim.diagnostics, device, repeats)
    diag.DIAGNOSTIC_LANES, diag.DIAGNOSTIC_SLOTS = default_lanes, default_slots
    if profile and device.startswith("cuda"):
        row["device_ms"] = {"diagnostics": device_work(sim.diagnostics), "layer_means": device_work(layers.means)}
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--n", type=float, nargs="+", default=[1e4])
    ap.add_argument("--slots", type=int, nargs="+", default=[1, diag.DIAGNOSTIC_SLOTS])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--lanes", type=int, nargs="+", default=[1],
                    help="threads a particle of the diagnostics kernel (DIAGNOSTIC_LANES; 0: the default, by the "
                         "particle count; the CPU takes one), "
                         "timed by turns at the last --slots")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    rows = [measure(a.device, int(n), a.slots, a.repeats, a.profile, a.lanes) for n in a.n]
    print(f"{'n':>9} {'step ms':>9} {'host layers ms':>15} {'device layers ms':>17} "
          + " ".join(f"{'diag ' + k + ' ms':>13}" for k in rows[0]["diagnostics_seconds"]))
    for r in rows:
        print(f"{r['n']:9d} {1e3 * r['step_seconds']:9.3f} {1e3 * r['positions_seconds']:15.3f} "
              f"{1e3 * r['layer_means_seconds']:17.3f} "
              + " ".join(f"{1e3 * v:13.3f}" for v in r["diagnostics_seconds"].values()))
        if len(r["diagnostics_lanes_seconds"]) > 1:
            print(f"{'':9} diagnostics ms by lanes a particle: "
                  + ", ".join(f"{k}: {1e3 * v:.3f}" for k, v in r["diagnostics_lanes_seconds"].items()))
        if "device_ms" in r:
            print(f"{'':9} device ms a call: {r['device_ms']}")
    if a.json:
        write_json(a.json, provenance(a.device) | {"rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
