"""grfsim and LAMMPS side by side on the CPU: the same 2D body, the same compression-only
Hookean spring-dashpot, the same k, damping, step and skin (issue 18).

    python bench/peers/lammps.py [--lmp /tmp/lmp/bin/lmp] [--quick] [--n 10000 100000 1000000]
                                 [--json PATH] [--keep DIR]

LAMMPS comes from PyPI in a scratch venv of its own (the project does not install it):

    python3 -m venv /tmp/lmp && /tmp/lmp/bin/pip install lammps mpich numpy

and runs as a subprocess (``--lmp``: its ``lmp``; ``mpirun -np 2`` from beside it, with
``<venv>/lib`` on LD_LIBRARY_PATH), so grfsim's venv and LAMMPS's stay apart.
``bench/peers/README.md`` has the mapping of every parameter.

1. Collision check: two equal particles head on (collision.py), both codes at the same dt,
   against each other and against the damped oscillator.
2. Band check: grfsim's compression band with a sharp erf edge (beta D0 = ``--beta``) is a
   compression-only Hookean contact to how close: the same collision at several beta.
3. Error against dt on the collision (phase-averaged; collision.py): grfsim RK2 float64 and
   float32, grfsim velocity Verlet when Simulation has ``method``, LAMMPS velocity Verlet;
   the steps per period each needs for a target error.
4. Throughput on a GRF fill (radii 1 -> 0.5, O_max ``--o-max``, disk, no walls, no gravity,
   thesis material with k_t = 0), relaxed ``--relax`` steps in grfsim (float64) so that the
   fill's overlaps are mostly released, then handed with its velocities to both codes:
   particle-steps/s of grfsim (float32, float64, one core:
   Warp's CPU kernels are single-threaded) and LAMMPS (1 and 2 MPI ranks), the same number
   of steps from the same state after the same warm-up (compiles and set-up excluded;
   LAMMPS timed by its own loop time).
5. Ratios: per step, and per simulated time at equal error ((particle-steps/s) * dt at each
   code's dt for the target error).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", ".."))

import numpy as np  # noqa: E402

from grfsim import BandedForce, Simulation  # noqa: E402
from grfsim.fill import grf, make_body  # noqa: E402

import collision as C  # noqa: E402
import lammps_io  # noqa: E402

SPP = 50  # the engine's default steps per period: the scene's step in both codes
SKIN = 0.3  # the engine's default skin, in D0


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "cpu"


def commit() -> str:
    try:
        out = subprocess.check_output(["git", "rev-parse", "--short", "HEAD"], text=True, cwd=HERE).strip()
        dirty = subprocess.call(["git", "diff", "--quiet", "HEAD", "--", "."], cwd=HERE) != 0
        return out + ("+dirty" if dirty else "")
    except Exception:
        return "unknown"


# ---- the scene ------------------------------------------------------------------------------
def scene_body(n: int, o_max: float, beta: float, seed: int = 1):
    """A GRF fill of about n particles (radii 1 -> 0.5, alpha = 0.5^(1/n), M = 30 n) in a disk
    sized from a pilot fill's packing, with the thesis material (k_c = 62.83, c_c critical
    for the middle particle, density 1), no tensile band (k_t = 0, R = r) and band
    sharpness ``beta`` (per D0)."""
    mean_r2 = 0.75 / (2.0 * math.log(2.0))  # mean r^2 of r = 0.5^(i/n), i in [0, n)
    m = min(n, 5000)
    pilot = grf({"shape": "disk", "center": [0.0, 0.0], "radius": math.sqrt(m * mean_r2 / 0.6)}, 1.0,
                0.5 ** (1.0 / m), o_max, 30 * m, seed=seed, device="cpu")
    phi = pilot.stats.packing_fraction
    t = time.perf_counter()
    f = grf({"shape": "disk", "center": [0.0, 0.0], "radius": math.sqrt(n * mean_r2 / phi)}, 1.0, 0.5 ** (1.0 / n),
            o_max, 30 * n, seed=seed, device="cpu")
    body = make_body(f, k_t=0.0, c_t=0.0, beta=beta, attraction_ratio=1.0)
    body.meta["fill_seconds"] = time.perf_counter() - t
    return body


def contact_constants(body) -> dict:
    """The pair constants both codes use (user units): grfsim's series rule for a uniform
    material, k = k_c / 2, c = c_c / 2 (SPEC eq. 12)."""
    return {"k_n": float(body.k_c) / 2.0, "damp": float(body.c_c) / 2.0}


def reference_pair(body, zeta: float | None) -> C.Pair:
    """Two of the body's middle particles (index n/2: the one c_c is critical for) with the
    body's k_c; damping the body's c_c (zeta = 1) or scaled to ``zeta``.  Approach speed:
    an undamped peak overlap of 2% of r_i + r_j; contact begins inside the second step."""
    i = body.n // 2
    r, m = float(body.radius[i]), float(body.masses()[i])
    cc = contact_constants(body)
    p = C.Pair(r=r, m=m, k=cc["k_n"], c=cc["damp"], v0=1.0, gap=0.0)
    c = cc["damp"] if zeta is None else zeta * 2.0 * math.sqrt(p.k * m / 2)
    return C.Pair(r=r, m=m, k=p.k, c=c, v0=0.02 * 2 * r * p.omega, gap=0.0)


# ---- 1-2: collision and band checks ---------------------------------------------------------------
def collision_check(base: C.Pair, lmp: str, beta: float, spps=(50, 400)) -> dict:
    """Both codes at the same dt on one collision (contact in mid-step): their trajectories
    against each other, and contact time and restitution against the exact values."""
    out = {"zeta": base.zeta, "exact": {"restitution": base.restitution, "contact_time": base.contact_duration,
                                        "delta_max": base.delta_max}, "rows": []}
    for spp in spps:
        p = C.at_phase(base, spp, 0.5)
        g = C.run_grfsim(p, spp, "float64", beta)
        lm = C.run_lammps(p, g["dt"], lmp)
        n = min(len(g["gap"]), len(lm["gap"]))
        row = {"steps_per_period": spp, "dt": g["dt"], "steps": g["steps"],
               "trajectory_difference": float(np.max(np.abs(g["gap"][:n] - lm["gap"][:n])) / p.delta_max),
               "grfsim_rk2_float64": C.errors(p, g), "lammps": C.errors(p, lm)}
        if C.has_method():
            row["grfsim_vv_float64"] = C.errors(p, C.run_grfsim(p, spp, "float64", beta, "velocity_verlet"))
        out["rows"].append(row)
        out["lammps_version"] = lm["version"]
    return out


def band_check(base: C.Pair, n_samples: int, betas=(50.0, 1e3, 1e4, 1e5, 1e6, 1e7), spps=(400, 3200)) -> dict:
    """grfsim float64 with several band sharpnesses beta D0, on the collision's samples:
    the mean errors against the exact Hookean contact, and the mean distance of the
    trajectory from the sharpest band's at the same step (the band's own effect)."""
    rows = []
    for spp in spps:
        runs = {b: [] for b in betas}
        for ph, stretch in C.samples(n_samples):
            s = spp / stretch
            p = C.at_phase(base, s, ph)
            for b in betas:
                r = C.run_grfsim(p, s, "float64", b)
                runs[b].append((C.errors(p, r), r["gap"], p.delta_max))
        sharp = runs[max(betas)]
        for b in betas:
            errs = [e for e, _, _ in runs[b]]
            rows.append({"steps_per_period": spp, "beta_D0": b,
                         "trajectory": float(np.mean([e["trajectory"] for e in errs])),
                         "restitution": float(np.mean([e["restitution"] for e in errs])),
                         "vs_sharpest": float(np.mean([np.max(np.abs(g - gs)) / dm for (_, g, dm), (_, gs, _)
                                                       in zip(runs[b], sharp)]))})
    return {"zeta": base.zeta, "sharpest": max(betas), "samples": n_samples, "rows": rows}


# ---- 3: error against dt ----------------------------------------------------------------------
def integrators() -> list[tuple[str, str, str]]:
    """(code, method, precision) of every integrator measured."""
    out = [("grfsim", "rk2", "float64"), ("grfsim", "rk2", "float32")]
    if C.has_method():
        out += [("grfsim", "velocity_verlet", "float64"), ("grfsim", "velocity_verlet", "float32")]
    return out + [("lammps", "velocity_verlet", "float64")]


def key(code, method, precision) -> str:
    return f"{code} {method} {precision}"


def error_curves(base: C.Pair, spps, lmp: str, beta: float, n_samples: int) -> dict:
    """Per integrator, per nominal spp: each metric's mean and max over the samples (onset
    phase, step stretch) of collision.samples; every code meets the same samples."""
    curves = {}
    for code, method, prec in integrators():
        rows = []
        for spp in spps:
            errs = []
            for ph, stretch in C.samples(n_samples):
                s = spp / stretch
                p = C.at_phase(base, s, ph)
                if code == "grfsim":
                    r = C.run_grfsim(p, s, prec, beta, method)
                    if abs(r["dt"] * s * p.omega / (2 * math.pi) - 1) > 1e-9:  # the step rule shortened it
                        raise RuntimeError(f"grfsim's step at {s:.4g} steps per period is limited by "
                                           f"{r['dt_limited_by']}")
                else:
                    r = C.run_lammps(p, 2 * math.pi / (s * p.omega), lmp)
                errs.append(C.errors(p, r))
            row = {"steps_per_period": spp}
            for metric in ("trajectory", "restitution", "contact_time"):
                vals = [e[metric] for e in errs if metric in e]
                if vals:
                    row[metric] = float(np.mean(vals))
                    row[metric + "_max"] = float(np.max(vals))
            rows.append(row)
        curves[key(code, method, prec)] = rows
    return curves


def spp_for(curves: dict, metric: str, target: float) -> dict:
    out = {}
    for name, rows in curves.items():
        curve = [(r["steps_per_period"], r[metric]) for r in rows if metric in r]
        if curve:
            res = C.spp_at(curve, target)
            res["order"] = C.order_of(curve)
            out[name] = res
    return out


# ---- 4: throughput ----------------------------------------------------------------------------
def grfsim_rate(body, precision: str, method: str, steps: int, warmup: int) -> dict:
    kw = {"method": method} if method != "rk2" else {}
    t = time.perf_counter()
    sim = Simulation(body, force=BandedForce.bilinear(tension=False), device="cpu", precision=precision,
                     steps_per_period=SPP, skin=SKIN, **kw)
    sim.step(warmup)  # kernels compile on first use: outside the timing
    setup = time.perf_counter() - t
    r0 = sim.rebuilds
    t = time.perf_counter()
    sim.step(steps)
    sec = time.perf_counter() - t
    # where the time goes (a diagnostic, after the timing): one neighbour rebuild on its own
    t = time.perf_counter()
    sim.rebuild()
    rebuild_s = time.perf_counter() - t
    builds = sim.rebuilds - r0 - 1
    return {"code": "grfsim", "method": method, "precision": precision, "ranks": 1, "steps": steps, "seconds": sec,
            "particle_steps_per_s": body.n * steps / sec, "neighbour_builds": builds,
            "rebuild_seconds": rebuild_s, "rebuild_share": min(1.0, builds * rebuild_s / sec),
            "pairs_per_particle": sim.n_pairs_listed / body.n / 2,  # listed from both sides
            "setup_and_warmup_seconds": setup, "dt": sim.dt / sim.units.omega0, "dt_limited_by": sim.dt_limited_by}


def cell_order(x: np.ndarray, h: float) -> np.ndarray:
    """Indices of the particles in row-major order of square cells of side h: a fill places
    particles at random, and LAMMPS sorts its atoms only every 1000 steps (its default), so
    it gets them in spatial order from the start, as grfsim's first neighbour build does."""
    c = np.floor((x - x.min(axis=0)) / h).astype(np.int64)
    return np.lexsort((c[:, 0], c[:, 1]))


def relaxed(body, steps: int):
    """The body after ``steps`` untimed grfsim steps (float64 RK2, the scene's step): the
    fill's overlaps (up to O_max) mostly released, positions and velocities as they stand."""
    if steps <= 0:
        return body, 0.0
    t = time.perf_counter()
    sim = Simulation(body, force=BandedForce.bilinear(tension=False), device="cpu", precision="float64",
                     steps_per_period=SPP, skin=SKIN)
    sim.step(steps)
    out = sim.to_body()
    out.meta = dict(body.meta)
    return out, time.perf_counter() - t


def write_scene(wd: str, body, skin: float) -> str:
    path = os.path.join(wd, "body.data")
    o = cell_order(body.position, 2.0 * float(np.max(body.radius)) + skin)
    lammps_io.write_data(path, body.position[o], body.radius[o], body.masses()[o], body.velocity[o])
    return "body.data"


def lammps_rates(wd: str, data: str, body, dt: float, skin: float, steps: int, warmup: int, lmp: str, ranks_list,
                 gran_hooke: bool) -> list[dict]:
    """LAMMPS on ``data`` (in ``wd``): the same scene (pair granular) on each of
    ``ranks_list``, and gran/hooke on one rank as a speed reference."""
    cc = contact_constants(body)
    cases = [("granular", cc["damp"], r) for r in ranks_list]
    if gran_hooke:
        # damping per effective mass: the middle pair's (not the same damping elsewhere)
        m_mid = float(body.masses()[body.n // 2])
        cases.append(("gran/hooke", cc["damp"] / (m_mid / 2), 1))
    out = []
    for style, damp, ranks in cases:
        script = lammps_io.input_script(data, k_n=cc["k_n"], damp=damp, dt=dt, skin=skin, runs=[warmup, steps],
                                        pair=style)
        res = lammps_io.run(lmp, script, wd, ranks=ranks)
        loop = res["runs"][1]
        out.append({"code": "lammps", "method": "velocity_verlet", "precision": "float64", "ranks": ranks,
                    "pair_style": style, "steps": loop["steps"], "seconds": loop["seconds"],
                    "particle_steps_per_s": loop["atoms"] * loop["steps"] / loop["seconds"],
                    "neighbour_builds": loop["neighbour_builds"], "dangerous_builds": loop["dangerous_builds"],
                    "pairs_per_particle": loop["neighbours_per_atom"],  # half list: each pair once
                    "sections": loop.get("sections", {}),
                    "rebuild_share": loop.get("sections", {}).get("Neigh", 0.0) / loop["seconds"],
                    "atoms_at_end": loop["atoms"], "warnings": res["warnings"], "version": res["version"],
                    "same_scene": style == "granular"})
    return out


def median_rows(rounds: list[list[dict]]) -> list[dict]:
    """One row per configuration: the median rate over the rounds, every round's beside it."""
    out = []
    for rows in zip(*rounds):
        row = dict(rows[0])
        rates = [r["particle_steps_per_s"] for r in rows]
        row["particle_steps_per_s"] = float(np.median(rates))
        row["seconds"] = float(np.median([r["seconds"] for r in rows]))
        row["rounds_particle_steps_per_s"] = rates
        out.append(row)
    return out


def throughput(n: int, args, device: str) -> list[dict]:
    """Each configuration on the same relaxed body, ``args.repeats`` rounds taken in turn
    (so that a change of the machine's load falls on all of them alike); medians."""
    body = scene_body(n, args.o_max, args.beta)
    body, relax_s = relaxed(body, args.relax)
    steps = args.steps or max(40, int(8e7 // body.n))
    warmup = max(20, steps // 10)
    v = np.linalg.norm(body.velocity, axis=1)
    print(f"  n = {body.n}: fill {body.meta['fill_seconds']:.1f} s, relaxed {args.relax} steps ({relax_s:.1f} s; "
          f"largest speed {v.max():.3g}), {steps} steps after {warmup}, {args.repeats} rounds", flush=True)
    D0 = 2.0 * float(np.min(body.radius))
    rounds = []
    with lammps_io.Workdir(args.keep) as wd:
        data = write_scene(wd, body, SKIN * D0)
        for _ in range(args.repeats):
            rows = [grfsim_rate(body, prec, method, steps, warmup) for prec in ("float32", "float64")
                    for method in ["rk2"] + (["velocity_verlet"] if C.has_method() else [])]
            rows += lammps_rates(wd, data, body, rows[0]["dt"], SKIN * D0, steps, warmup, args.lmp, args.ranks,
                                 args.gran_hooke)
            rounds.append(rows)
            print("    " + ", ".join(f"{r['code']} {r.get('pair_style', r['precision'])} x{r['ranks']} "
                                     f"{r['particle_steps_per_s']:.3g}" for r in rows), flush=True)
    rows = median_rows(rounds)
    for r in rows:
        r.update({"device": device, "dimension": 2, "n": body.n, "o_max": args.o_max, "beta_D0": args.beta,
                  "relax_steps": args.relax, "warmup_steps": warmup})
    return rows


# ---- 5: ratios --------------------------------------------------------------------------------
def round_ratio(g: dict, lr: dict) -> float:
    """grfsim's rate over LAMMPS's: the median of the ratios within each round (the two
    measured minutes apart, under the same load), else of the medians."""
    a, b = g.get("rounds_particle_steps_per_s"), lr.get("rounds_particle_steps_per_s")
    if a and b and len(a) == len(b):
        return float(np.median(np.asarray(a) / np.asarray(b)))
    return g["particle_steps_per_s"] / lr["particle_steps_per_s"]


def ratios(results: list[dict], spp_at: dict, label: str) -> list[dict]:
    """grfsim over LAMMPS (granular, same scene) per step (round_ratio) and per simulated
    time at equal error: psps * dt, dt = period / spp at the target."""
    out = []
    lam = {(r["n"], r["ranks"]): r for r in results if r["code"] == "lammps" and r["same_scene"]}
    lam_spp = spp_at.get(key("lammps", "velocity_verlet", "float64"), {}).get("spp")
    for g in (r for r in results if r["code"] == "grfsim"):
        g_spp = spp_at.get(key("grfsim", g["method"], g["precision"]), {}).get("spp")
        for (n, ranks), lr in lam.items():
            if n != g["n"]:
                continue
            per_step = round_ratio(g, lr)
            per_time = per_step * lam_spp / g_spp if (g_spp and lam_spp) else None
            out.append({"n": n, "grfsim": f"{g['method']} {g['precision']}", "lammps_ranks": ranks,
                        "error": label, "per_step": per_step, "grfsim_spp": g_spp, "lammps_spp": lam_spp,
                        "per_simulated_time_at_equal_error": per_time})
    return out


def targets(curves: dict, zeta: dict, results: list[dict], a) -> list[dict]:
    """For each case, metric and target error: each integrator's steps per period there,
    and the ratios."""
    out = []
    plan = [("scene", "trajectory", a.targets), ("bounce", "trajectory", a.targets),
            ("bounce", "restitution", a.restitution_targets), ("elastic", "trajectory", a.targets)]
    for case, metric, tgts in plan:
        for tgt in tgts:
            at = spp_for(curves[case], metric, tgt)
            label = f"{case} (zeta {zeta[case]:.2f}) {metric} {tgt:g}"
            out.append({"case": case, "zeta": zeta[case], "metric": metric, "target": tgt, "spp": at,
                        "ratios": ratios(results, at, label)})
    return out


def reanalyse(path: str, a) -> None:
    """Redo the ratios of a run's JSON from its measured results and curves (nothing is
    measured again); the file is rewritten."""
    doc = json.load(open(path))
    eq = doc["equal_error"]
    eq["targets"] = targets(eq["curves"], eq["zeta"], doc["results"], a)
    doc["ratios_commit"] = commit()
    report(doc)
    write_json(path, doc)


def write_json(path: str, doc: dict) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(doc, fh, indent=1, default=float)
    os.replace(tmp, path)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--lmp", default=os.environ.get("LMP", "/tmp/lmp/bin/lmp"), help="LAMMPS's lmp (its venv's bin/)")
    p.add_argument("--quick", action="store_true", help="N = 1e4 only, few steps, short error curves")
    p.add_argument("--n", type=int, nargs="+", default=None)
    p.add_argument("--steps", type=int, default=None, help="timed steps (default 8e7 / n, at least 40)")
    p.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    p.add_argument("--repeats", type=int, default=None, help="rounds of every timing, medians (default 3; 1 quick)")
    p.add_argument("--o-max", type=float, default=0.15, help="the fill's largest overlap (bench/step.py's GRF body)")
    p.add_argument("--relax", type=int, default=200, help="untimed grfsim steps before both codes start from the state")
    p.add_argument("--beta", type=float, default=1e7, help="grfsim band sharpness beta D0 (large: a Hookean step)")
    p.add_argument("--spp", type=float, nargs="+", default=None, help="steps per period of the error curves")
    p.add_argument("--targets", type=float, nargs="+", default=[1e-2, 1e-3], help="trajectory error targets")
    p.add_argument("--restitution-targets", type=float, nargs="+", default=[1e-3, 1e-4])
    p.add_argument("--no-gran-hooke", dest="gran_hooke", action="store_false",
                   help="skip the gran/hooke speed reference (damping per effective mass)")
    p.add_argument("--keep", default=None, help="keep LAMMPS's files in this folder")
    p.add_argument("--json")
    p.add_argument("--reanalyse", metavar="JSON", help="redo the ratios of an earlier run's JSON (no measuring)")
    a = p.parse_args(argv)
    if a.reanalyse:
        return reanalyse(a.reanalyse, a)
    if not os.path.exists(a.lmp):
        sys.exit(f"no LAMMPS at {a.lmp}: python3 -m venv /tmp/lmp && /tmp/lmp/bin/pip install lammps mpich numpy "
                 f"(or pass --lmp)")
    sizes = a.n or ([10_000] if a.quick else [10_000, 100_000, 1_000_000])
    if a.quick and a.steps is None:
        a.steps = 300
    a.repeats = a.repeats or (1 if a.quick else 3)
    spps = a.spp or ([25, 50, 100, 200, 400] if a.quick else [25, 50, 100, 200, 400, 800, 1600, 3200, 6400])
    device, measured_commit = cpu_name(), commit()  # the code that measures: HEAD when the run starts
    load = {"before": os.getloadavg()}
    t_all = time.perf_counter()

    material = scene_body(2000, a.o_max, a.beta)  # the material and its middle particle (as every size's)
    pairs = {"scene": reference_pair(material, None), "bounce": reference_pair(material, 0.1),
             "elastic": reference_pair(material, 0.0)}
    print("collision check and band check ...", flush=True)
    check_spps = (50, 400) if a.quick else (50, 400, 3200)
    check = {c: collision_check(pairs[c], a.lmp, a.beta, check_spps) for c in ("bounce", "scene")}
    n_samples = 4 if a.quick else 8
    band = band_check(pairs["bounce"], n_samples, spps=(400,) if a.quick else (400, 3200))
    print(f"error against dt ({n_samples} samples per step size) ...", flush=True)
    curves = {c: error_curves(pairs[c], spps, a.lmp, a.beta, n_samples) for c in pairs}
    print("throughput ...", flush=True)
    results = []
    for n in sizes:
        results += throughput(n, a, device)
    load["after"] = os.getloadavg()

    equal = {"reference": "two middle particles of the scene head on (collision.py), each error the mean over "
                          f"{n_samples} samples of contact-onset phase and step stretch",
             "zeta": {c: pairs[c].zeta for c in pairs}, "samples": C.samples(n_samples), "curves": curves,
             "targets": []}
    equal["targets"] = targets(curves, equal["zeta"], results, a)
    doc = {"results": results, "collision_check": check, "band_check": band, "equal_error": equal,
           "device": device, "cores": os.cpu_count(), "commit": measured_commit, "date": time.strftime("%Y-%m-%d"),
           "load_average": load, "o_max": a.o_max, "relax_steps": a.relax, "repeats": a.repeats, "beta_D0": a.beta,
           "steps_per_period": SPP, "skin_D0": SKIN,
           "seconds": time.perf_counter() - t_all, "command": " ".join(sys.argv),
           "grfsim_has_velocity_verlet": C.has_method()}
    report(doc)
    if a.json:
        write_json(a.json, doc)


def report(doc: dict) -> None:
    """The short table on stdout."""
    print(f"\n{doc['device']}, commit {doc['commit']}, load {doc['load_average']['before']} -> "
          f"{doc['load_average']['after']}")
    for case, chk in doc["collision_check"].items():
        for r in chk["rows"]:
            print(f"collision {case} zeta={chk['zeta']:.2f} spp={r['steps_per_period']}: |grfsim - LAMMPS| "
                  f"{r['trajectory_difference']:.2e} of delta_max; vs exact: grfsim "
                  f"{r['grfsim_rk2_float64']['trajectory']:.2e}, LAMMPS {r['lammps']['trajectory']:.2e}"
                  + (f"; restitution err grfsim {r['grfsim_rk2_float64']['restitution']:.2e} LAMMPS "
                     f"{r['lammps']['restitution']:.2e}" if "restitution" in r["lammps"] else ""))
    print("\nband check (spp, beta D0: trajectory err vs exact, distance from the sharpest, restitution err):")
    for r in doc["band_check"]["rows"]:
        print(f"  {r['steps_per_period']:>5} {r['beta_D0']:>9g} {r['trajectory']:.2e} {r['vs_sharpest']:.2e} "
              f"{r['restitution']:.2e}")
    print(f"\n{'code':>7} {'integrator':>15} {'prec':>8} {'ranks':>5} {'n':>9} {'particle-steps/s':>16} "
          f"{'builds':>6} {'rebuild share':>13} {'pairs/particle':>14}")
    for r in doc["results"]:
        print(f"{r['code']:>7} {r.get('pair_style', r['method']):>15} {r['precision']:>8} {r['ranks']:>5} "
              f"{r['n']:>9} {r['particle_steps_per_s']:>16.3e} {r['neighbour_builds']:>6} "
              f"{r.get('rebuild_share', float('nan')):>13.2f} {r['pairs_per_particle']:>14.2f}")
    print("\nratios grfsim / LAMMPS (granular): per step | per simulated time at equal error")
    for t in doc["equal_error"]["targets"]:
        spp = {k: (v["spp"] and round(v["spp"], 1)) for k, v in t["spp"].items()}
        print(f"  {t['case']} {t['metric']} {t['target']:g}: spp at target {spp}")
        for r in t["ratios"]:
            pt = r["per_simulated_time_at_equal_error"]
            print(f"    n={r['n']:>8} {r['grfsim']:>24} vs {r['lammps_ranks']} rank(s): {r['per_step']:.3f} | "
                  + (f"{pt:.3f}" if pt else "n/a"))


if __name__ == "__main__":
    main()
