"""Graduated random fill throughput: trials per second early and late in the fill, and total time.

    python bench/fill.py [--device cpu|cuda:0] [--case thesis|large2d|large3d|scaling ...] [--json PATH]

thesis:  r1 = 1, O_max = 0.285, alpha = 0.999925, M = 1e5, in a disk of radius 58 (~5,000 particles).
large2d: ~1e6 disks (alpha = (1 - 1e-5)^(1/100), O_max = 0.285) in a disk sized for them, M = 1e8 (CPU and CUDA).
large3d: ~1e6 spheres in a sphere, the same way.
scaling: the 2D case at three sizes (n x M scaled together) to show cost linear in n + M.
seam2d, seam3d: the periodic box's cost: the thesis fill (2D) or a 3D one in a periodic box
  and in a rectangle (box) of the same size, by turns, --repeats times each in one process;
  the ratio of their trials/s (periodic / rectangle), with the machine's load.
"Early" is the first 10% of trials, "late" the last 50% (the time at each fraction is
interpolated inside the batch that holds it).
"""
from __future__ import annotations

import argparse
import json
import math
import time

import common  # noqa: E402,F401  (grfsim on the path)

import warp as wp  # noqa: E402

from grfsim.fill import grf  # noqa: E402
from common import commit, device_name  # noqa: E402


def rates(log):
    """log rows (draws, trials, n, seconds) -> trials/s over the first 10% and the last 50% of
    trials.  The time at 10% and at 50% of the trials is interpolated inside the batch that
    holds it (a batch's trials are taken as evenly spread over its time), so the rates do not
    depend on where batches happen to end."""
    total = log[-1][1]
    trials = [0] + [r[1] for r in log]
    seconds = [0.0] + [r[3] for r in log]

    def time_at(x):
        for k in range(1, len(trials)):
            if trials[k] >= x:
                span = trials[k] - trials[k - 1]
                f = (x - trials[k - 1]) / span if span > 0 else 1.0
                return seconds[k - 1] + f * (seconds[k] - seconds[k - 1])
        return seconds[-1]

    early = 0.1 * total / max(time_at(0.1 * total), 1e-12)
    late = 0.5 * total / max(seconds[-1] - time_at(0.5 * total), 1e-12)
    return early, late


def case_params(case, device, scale=1.0):
    cuda = device.startswith("cuda")
    if case == "thesis":
        return dict(region={"shape": "disk", "center": [0, 0], "radius": 58.0}, r1=1.0, alpha=0.999925, o_max=0.285,
                    max_rejections=100_000)
    # The large cases are the same fill scaled up (s = 100 * scale): a base fill of about
    # 1e4 particles with M = 1e6 (found by search on the CPU), region measure and M times s,
    # alpha -> alpha**(1/s); GRF statistics are scale-invariant under that map, so n ~ 1e6 at
    # M = 1e8 for scale 1 (a fill of ~1e6 particles; alpha and M scaled apart would overshoot n
    # twenty-fold).
    s = 100.0 * scale
    alpha = (1.0 - 1e-5) ** (1.0 / s)
    M = int(round(1e6 * s))
    if case == "large3d":
        return dict(region={"shape": "sphere", "center": [0, 0, 0], "radius": 21.2 * s ** (1 / 3)}, r1=1.0,
                    alpha=alpha, o_max=0.285, max_rejections=M)
    return dict(region={"shape": "disk", "center": [0, 0], "radius": 96.0 * math.sqrt(s)}, r1=1.0, alpha=alpha,
                o_max=0.285, max_rejections=M)


def seam(case, device, repeats, seed=0, scale=1.0):
    """The periodic box against a rectangle (box) of the same size and parameters, by turns:
    the median ratio of trials/s (the fills differ only where a trial meets a particle
    across a seam, or the walls).  The thesis fill (2D; 3D: a cube of side 24) scaled by
    s = 10 scale as the large cases are (measure and M times s, alpha -> alpha^(1/s))."""
    import os

    import numpy as np

    dim = 3 if case == "seam3d" else 2
    s = 10.0 * scale
    side = (58.0 * math.sqrt(math.pi) if dim == 2 else 24.0) * s ** (1.0 / dim)
    params = dict(r1=1.0, alpha=(0.999925 if dim == 2 else 0.99995) ** (1.0 / s), o_max=0.285,
                  max_rejections=int(round(100_000 * s)))
    regions = {"periodic": {"shape": "periodic_box", "min": [0.0] * dim, "max": [side] * dim},
               "free": {"shape": "rectangle" if dim == 2 else "box", "min": [0.0] * dim, "max": [side] * dim}}
    for r in regions.values():
        grf(r, **{**params, "max_rejections": 1000}, seed=seed, device=device)  # compile, warm up
    rates, cpu, n = {k: [] for k in regions}, {k: [] for k in regions}, {}
    load = [os.getloadavg()[0]]
    for _ in range(repeats):
        for k, r in regions.items():
            c0 = time.process_time()  # this process's CPU time: less sensitive to a shared machine's load
            f = grf(r, **params, seed=seed, device=device)
            cpu[k].append(f.stats.trials / (time.process_time() - c0))
            rates[k].append(f.stats.trials_per_s)
            n[k] = f.n
        load.append(os.getloadavg()[0])
    ratio = np.array(rates["periodic"]) / np.array(rates["free"])
    cpu_ratio = np.array(cpu["periodic"]) / np.array(cpu["free"])
    return {"case": case, "scale": scale, "device": device, "device_name": device_name(device), "dimension": dim,
            "n": n["periodic"],
            "n_free": n["free"], "max_rejections": params["max_rejections"], "repeats": repeats,
            "trials_per_s": float(np.median(rates["periodic"])), "free_trials_per_s": float(np.median(rates["free"])),
            "ratio": float(np.median(ratio)), "ratio_spread": [float(ratio.min()), float(ratio.max())],
            "cpu_ratio": float(np.median(cpu_ratio)), "cpu_ratio_spread": [float(cpu_ratio.min()), float(cpu_ratio.max())],
            "load_average": load, "commit": commit()}


def run(case, device, scale=1.0, seed=0, profile=False, batch_accepts=None):
    p = {**case_params(case, device, scale), "batch_accepts": batch_accepts}
    grf(**{**p, "max_rejections": 1000}, seed=seed, device=device)  # compile, warm up
    wp.synchronize_device(device)
    f = grf(**p, seed=seed, device=device)
    prof = None
    if profile and device.startswith("cuda"):
        # kernel times of a second, identical fill (timing adds a little overhead per launch)
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_KERNEL_BUILTIN | wp.TIMING_MEMCPY |
                        wp.TIMING_MEMSET)
        grf(**p, seed=seed, device=device)
        res = wp.timing_end()
        prof = {}
        for r in res:
            name = r.name.replace("forward kernel ", "").split("__locals__")[-1]
            prof[name] = prof.get(name, 0.0) + r.elapsed / 1000.0
        prof = dict(sorted(((k, round(v, 4)) for k, v in prof.items()), key=lambda kv: -kv[1]))
    early, late = rates(f.stats.rate_log)
    return {"case": case, "scale": scale, "device": device, "device_name": device_name(device),
            "dimension": f.position.shape[1], "n": f.n, "max_rejections": p["max_rejections"],
            "trials": f.stats.trials, "seconds": f.stats.seconds, "trials_per_s": f.stats.trials_per_s,
            "trials_per_s_early": early, "trials_per_s_late": late, "batches": f.stats.batches,
            "packing_fraction": f.stats.packing_fraction, "rn_over_r1": f.stats.rn_over_r1,
            "batch_accepts": batch_accepts, "kernel_seconds": prof, "rate_log": f.stats.rate_log,
            "commit": commit()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--case", nargs="+", default=["thesis", "large2d", "large3d", "scaling"])
    ap.add_argument("--scale", type=float, default=1.0, help="multiplies n and M of the large cases")
    ap.add_argument("--profile", action="store_true", help="CUDA kernel seconds over the whole fill")
    ap.add_argument("--batch-accepts", type=int, nargs="+", default=[None],
                    help="accept caps per batch to compare (default: the fill's own; the result is the same)")
    ap.add_argument("--repeats", type=int, default=5, help="turns of each fill in the seam cases")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    wp.config.log_level = 30
    wp.init()
    results = []
    for c in [c for c in a.case if c.startswith("seam")]:
        r = seam(c, a.device, a.repeats, scale=a.scale)
        results.append(r)
        print(f"{c:>8} {r['dimension']:>3} n {r['n']:>7} (rectangle {r['n_free']}) trials/s {r['trials_per_s']:.3e} "
              f"against {r['free_trials_per_s']:.3e}: ratio {r['ratio']:.3f} ({r['ratio_spread'][0]:.3f}-"
              f"{r['ratio_spread'][1]:.3f}); per CPU second {r['cpu_ratio']:.3f} ({r['cpu_ratio_spread'][0]:.3f}-"
              f"{r['cpu_ratio_spread'][1]:.3f}), load {max(r['load_average']):.2f}", flush=True)
    a.case = [c for c in a.case if not c.startswith("seam")]
    print(f"{'case':>8} {'dim':>3} {'n':>9} {'M':>10} {'trials':>11} {'s':>8} {'trials/s':>10} {'early':>10} "
          f"{'late':>10} {'phi':>6}")
    jobs = []
    for c in a.case:
        if c == "scaling":
            jobs += [("large2d", a.scale * s) for s in (0.1, 0.3, 1.0)]
        else:
            jobs.append((c, a.scale))
    for (c, s), cap in [(j, cap) for j in jobs for cap in a.batch_accepts]:
        r = run(c, a.device, s, profile=a.profile, batch_accepts=cap)
        results.append(r)
        print(f"{c:>8} {r['dimension']:>3} {r['n']:>9} {r['max_rejections']:>10} {r['trials']:>11} {r['seconds']:>8.2f} "
              f"{r['trials_per_s']:>10.3e} {r['trials_per_s_early']:>10.3e} {r['trials_per_s_late']:>10.3e} "
              f"{r['packing_fraction']:>6.3f}" + (f"  accept cap {cap}" if cap else ""), flush=True)
        if r["kernel_seconds"]:
            print("   kernel s:", r["kernel_seconds"], flush=True)
    out = {"results": results}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)
    print(json.dumps({"results": [{k: v for k, v in r.items() if k != "rate_log"} for r in results]}))


if __name__ == "__main__":
    main()
