"""Error against run time of the integrators (RK2, velocity Verlet), float32 and float64, at
several steps per period: the work-precision plot of docs/accuracy.md.

    python bench/accuracy.py [--spp 10 20 35 50 100 200 400] [--methods rk2 velocity_verlet] [--device cuda:0]
                             [--precision float32 float32_fast float64]
                             [--json PATH] [--plot docs/accuracy.png]

(a) Two equal particles colliding head on (compression band only, linear spring-dashpot,
    damping ratio 0.1, the default band sharpness beta D0 = 50): the trajectory (the gap
    against time) against a float64 run at 800 steps per period (the integrator's error),
    and restitution and contact time against the damped oscillator's analytic values
    (integrator plus model error: the erf band softens the contact edge; the 800-spp run's
    own deviation from the analytic values is reported as the model's floor).
(b) A small cured GRF body (examples/tiny.toml's fill, cured once in float64) cut at 0 and
    90 degrees and compressed to 1%: the stress-strain curves against a float64 run at 800
    steps per period (L2 and max error, relative to the reference's peak stress).
Wall time is that of the integration alone (kernels compiled before timing).
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import time

import common  # noqa: E402,F401  (grfsim on the path)

import numpy as np  # noqa: E402

from grfsim import Body, Scene, Simulation, stages  # noqa: E402
from grfsim.engine import simulation  # noqa: E402
from grfsim.scene import Cure, Cut  # noqa: E402
from grfsim.scene import Test as TestSpec  # noqa: E402
from common import commit, device_name  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")
ZETA, V0, K, MU = 0.1, 0.05, 1.0, 0.5
REF_SPP = 800
DEVICE = "cpu"  # --device
FAST = "_fast"  # a precision named float32_fast: float32 with Warp's fast math (simulation.KERNEL_OPTIONS)


def precision_of(name: str) -> str:
    """The engine's precision of ``name``, with the module options it names set."""
    simulation.KERNEL_OPTIONS = {"fast_math": True} if name.endswith(FAST) else None
    return name.removesuffix(FAST)


EVALUATIONS = {"rk2": 2, "velocity_verlet": 1}  # force evaluations a step: the cost that scales with N


def pair(spp: float, precision: str, method: str = "rk2"):
    """Gap (t) of a head-on collision, and the contact time and restitution measured."""
    c = 2 * ZETA * math.sqrt(K * MU)
    x = np.array([[0.0, 0.0], [1.01, 0.0]])
    v = np.array([[V0 / 2, 0.0], [-V0 / 2, 0.0]])
    body = Body(position=x, velocity=v, radius=0.5, mass=1.0, k_c=2 * K, k_t=0.0, c_c=2 * c, c_t=0.0, beta=50.0,
                attraction_ratio=1.0)
    sim = Simulation(body, device=DEVICE, precision=precision_of(precision), steps_per_period=spp, method=method)
    wn = math.sqrt(K / MU)
    t_end = 0.01 / V0 + math.pi / (wn * math.sqrt(1 - ZETA**2)) + 0.02 / V0  # approach, contact, leave
    steps = int(math.ceil(t_end / sim.dt * sim.units.omega0))
    t, g, vr = [0.0], [0.01], [-V0]
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step(1)
        p, q = sim.positions(), sim.velocities()
        t.append(sim.time)
        g.append(p[1, 0] - p[0, 0] - 1.0)
        vr.append(q[1, 0] - q[0, 0])
    wall = time.perf_counter() - t0
    t, g = np.array(t), np.array(g)
    inside = np.nonzero(g < 0)[0]
    i0, i1 = inside[0], inside[-1]
    t_in = t[i0 - 1] + (t[i0] - t[i0 - 1]) * g[i0 - 1] / (g[i0 - 1] - g[i0])
    t_out = t[i1] + (t[i1 + 1] - t[i1]) * (-g[i1]) / (g[i1 + 1] - g[i1])
    return {"t": t, "gap": g, "contact_time": t_out - t_in, "restitution": vr[-1] / V0, "wall_s": wall,
            "steps": steps}


def collision_table(spps, precisions, methods=("rk2",)):
    wn = math.sqrt(K / MU)
    wd = wn * math.sqrt(1 - ZETA**2)
    tc, e = math.pi / wd, math.exp(-math.pi * ZETA / math.sqrt(1 - ZETA**2))
    ref = pair(REF_SPP, "float64")
    for method, prec in ((m, p) for m in methods for p in precisions):
        pair(10, prec, method)  # compile outside the timing
    rows = []
    for method, prec, spp in ((m, p, s) for m in methods for p in precisions for s in spps):
        r = pair(spp, prec, method)
        within = r["t"] <= ref["t"][-1]  # compare where the reference ran
        traj = np.interp(r["t"][within], ref["t"], ref["gap"])
        rows.append({"case": "collision", "method": method, "precision": prec, "steps_per_period": spp,
                     "wall_s": r["wall_s"],
                     "restitution_error": abs(r["restitution"] / e - 1),
                     "contact_time_error": abs(r["contact_time"] / tc - 1),
                     "trajectory_max_error": float(np.max(np.abs(r["gap"][within] - traj)) / 0.035),
                     "steps": r["steps"], "force_evaluations": r["steps"] * EVALUATIONS[method]})
    ref_err = {"restitution_error": abs(ref["restitution"] / e - 1), "contact_time_error": abs(ref["contact_time"] / tc - 1)}
    return rows, ref_err


def body_specimens():
    scene = Scene.from_file(os.path.join(ROOT, "examples", "tiny.toml"))
    _, body = stages.fill(scene, device=DEVICE)
    cured, _ = stages.cure(body, Cure(max_steps=40_000, ke_tolerance=1e-12, speed_tolerance=1e-7), device=DEVICE,
                           precision="float64")
    return stages.cut(cured, Cut(angles=[0, 90], width=10.0, height=20.0))


def body_curve(specimens, spp, precision, method="rk2"):
    from grfsim.scene import Integrator

    t0 = time.perf_counter()
    res = stages.compression_test(specimens, TestSpec(strain=0.01, samples=200, settle=False),
                                  integrator=Integrator(steps_per_period=spp, method=method), device=DEVICE,
                                  precision=precision_of(precision))
    return res, time.perf_counter() - t0


def body_table(spps, precisions, methods=("rk2",)):
    specimens = body_specimens()
    ref, _ = body_curve(specimens, REF_SPP, "float64")
    grid = np.linspace(0.0005, 0.0099, 200)
    ref_s = [np.interp(grid, c.strain_wall, c.stress) for c in ref.specimens]
    rows = []
    for method, prec in ((m, p) for m in methods for p in precisions):
        body_curve(specimens, 10, prec, method)  # compile this variant's kernels outside the timing
    for method, prec, spp in ((m, p, s) for m in methods for p in precisions for s in spps):
        res, wall = body_curve(specimens, spp, prec, method)
        l2, mx = 0.0, 0.0
        for c, rs in zip(res.specimens, ref_s):
            s = np.interp(grid, c.strain_wall, c.stress)
            peak = float(np.max(np.abs(rs)))
            l2 = max(l2, float(np.sqrt(np.mean((s - rs) ** 2))) / peak)
            mx = max(mx, float(np.max(np.abs(s - rs))) / peak)
        rows.append({"case": "body_test", "method": method, "precision": prec, "steps_per_period": spp,
                     "wall_s": wall,
                     "stress_l2_error": l2, "stress_max_error": mx, "steps": res.steps,
                     "force_evaluations": res.steps * EVALUATIONS[method],
                     "n": int(sum(s.n for s in specimens))})
    return rows


def order(rows, key, lo=20, hi=200):
    """Slope of log(error) against log(steps per period) over [lo, hi] (negated: the order)."""
    pts = [(r["steps_per_period"], r[key]) for r in rows if lo <= r["steps_per_period"] <= hi and r[key] > 0]
    if len(pts) < 2:
        return float("nan")
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(-np.polyfit(x, y, 1)[0])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=float, nargs="+", default=[10, 20, 35, 50, 100, 200, 400])
    ap.add_argument("--precision", nargs="+", default=["float32", "float64"],
                    help="float32, float64, or float32_fast (float32 with Warp's fast math)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--methods", nargs="+", default=["rk2", "velocity_verlet"])
    ap.add_argument("--json")
    ap.add_argument("--plot")
    a = ap.parse_args()
    global DEVICE
    DEVICE = a.device
    col, ref_err = collision_table(a.spp, a.precision, a.methods)
    body = body_table(a.spp, a.precision, a.methods)
    out = {"device": device_name(DEVICE), "commit": commit(), "date": datetime.date.today().isoformat(),
           "load_average": os.getloadavg(), "reference_steps_per_period": REF_SPP,
           "reference_method": "rk2 float64",
           "reference_model_error": ref_err, "results": col + body, "orders": {}}
    for method, prec in ((m, p) for m in a.methods for p in a.precision):
        c = [r for r in col if r["precision"] == prec and r["method"] == method]
        b = [r for r in body if r["precision"] == prec and r["method"] == method]
        out["orders"][f"{method} {prec}"] = {"trajectory": order(c, "trajectory_max_error"),
                                             "body_stress_l2": order(b, "stress_l2_error")}
    print(f"{'case':>10} {'method':>15} {'prec':>8} {'spp':>5} {'wall s':>8} {'restit.':>9} {'contact t':>9} "
          f"{'traj max':>9} {'stress L2':>9} {'stress max':>10}")
    for r in col + body:
        print(f"{r['case']:>10} {r['method']:>15} {r['precision']:>8} {r['steps_per_period']:5.0f} {r['wall_s']:8.3f} "
              f"{r.get('restitution_error', float('nan')):9.2e} {r.get('contact_time_error', float('nan')):9.2e} "
              f"{r.get('trajectory_max_error', float('nan')):9.2e} {r.get('stress_l2_error', float('nan')):9.2e} "
              f"{r.get('stress_max_error', float('nan')):10.2e}")
    print("measured orders (slope over 20-200 steps per period):", json.dumps(out["orders"]))
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    if a.plot:
        plot(out, a.plot)


def plot(out, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 9.6))
    panels = [(axes[row, col], case, key, title, x)
              for row, x in enumerate(("wall_s", "force_evaluations"))
              for col, (case, key, title) in enumerate((
                  ("collision", "trajectory_max_error", "two-particle collision: trajectory"),
                  ("body_test", "stress_l2_error", "cured body, test to 1%: stress (L2)")))]
    for ax, case, key, title, x in panels:
        for (method, prec), style in ((("rk2", "float64"), "o-C0"), (("rk2", "float32"), "s--C0"),
                                      (("velocity_verlet", "float64"), "o-C3"), (("velocity_verlet", "float32"), "s--C3")):
            rows = [r for r in out["results"] if r["case"] == case and r["precision"] == prec
                    and r.get("method", "rk2") == method]
            if not rows:
                continue
            label = {"rk2": "RK2", "velocity_verlet": "velocity Verlet"}[method]
            ax.loglog([r[x] for r in rows], [max(r[key], 1e-17) for r in rows], style[:-2], color=style[-2:],
                      label=f"{label} {prec}")
            for r in rows:
                ax.annotate(f"{r['steps_per_period']:g}", (r[x], max(r[key], 1e-17)), fontsize=7,
                            textcoords="offset points", xytext=(3, 3))
        ax.set_xlabel({"wall_s": "wall time (s, one CPU core)",
                       "force_evaluations": "force evaluations (steps x 2 for RK2, x 1 for velocity Verlet)"}[x])
        ax.set_ylabel("error (relative; labels: steps per period)")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=130)


if __name__ == "__main__":
    main()
