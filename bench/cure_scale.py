"""The cure at scale: each body brought to force balance, with its elastic residual, the
cure stage's seconds by phase and its stepping loop's rate against its integrator's plain
step rate on the same body.

    python bench/cure_scale.py --scales 10 100 1000 --methods damped fire fire2 \
        [--precision float32 float64] [--seed 0] [--device cuda:0] [--max-steps N] \
        [--out DIR] [--json PATH] [--rate-steps 2000] [--skin S]

Bodies: grfsim paper's scaled thesis GRF fill (``grfsim.experiments.paper.scenes``; scale s has ~4,659 s
particles).  One record per (scale, method, precision) in ``--out`` as it ends (a record
already there is kept, so a run cut short resumes).  A record: n, device_name, method (and
FIRE's rules), precision, steps, reason, cured, elastic_residual (k_c D0, the cure's
max_force: the largest |F_i| at zero velocity on the returned body), stage_seconds (the cure,
set-up included), loop_seconds (its stepping), phases, fill_seconds, plain_rate (particle-
steps per second of the integrator alone on the cured body: RK2 with the drag, or velocity
Verlet for FIRE, at the scene's default skin, ``--rate-steps`` steps after as many to warm up), loop_fraction (the
cure's stepping rate over that), fire_step_rate (FIRE's own steps on the cured body) and
loop (the loop's rebuilds, skin checks and graph captures; their seconds are in phases).
``--skin``: the cure's neighbour-list skin (cure.skin, D0; default 'auto': 0.6 for FIRE,
the scene's 0.3 for the damped cure): fewer builds against longer lists.
"""
from __future__ import annotations

import argparse
import os
import time

import common  # noqa: E402,F401  (grfsim on the path)

import numpy as np  # noqa: E402
import warp as wp  # noqa: E402

from grfsim import Scene, stages  # noqa: E402
from grfsim.engine import Simulation  # noqa: E402
from grfsim.engine.setup import default_force  # noqa: E402
import json  # noqa: E402
from grfsim.experiments.paper import scenes  # noqa: E402
from grfsim.scene import Cure  # noqa: E402
from grfsim.stages.cure import slowest_mode_damping  # noqa: E402
from grfsim.units import units_for  # noqa: E402
from common import device_name, provenance, write_json  # noqa: E402


def plain_rate(body, method: str, device: str, precision: str, steps: int) -> tuple[float, float]:
    """Particle-steps per second of the cure's integrator alone on ``body`` (warm), and the
    body's elastic residual (k_c D0) from the host's norms of its forces at zero velocity
    (a check on the cure's device reduction)."""
    if method == "damped":
        drag = 2.0 * slowest_mode_damping(body) * units_for(body).omega0
        sim = Simulation(body, drag=drag, device=device, precision=precision)
    else:
        sim = Simulation(body, force=default_force(body).without_damping(), device=device, precision=precision,
                         method="velocity_verlet")
    f = sim.forces(elastic=True)
    residual = float(np.max(np.linalg.norm(f, axis=1))) / (float(np.max(body.k_c)) * sim.units.D0)
    sim.step(steps)
    wp.synchronize_device(sim.device)
    t0 = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(sim.device)
    return body.n * steps / (time.perf_counter() - t0), residual


def fire_rate(body, device: str, precision: str, steps: int) -> float:
    """Particle-steps per second of FIRE's own steps on the cured body (its reductions and
    mixing included; no rebuilds once at rest): what of the loop's cost is FIRE's step."""
    sim = Simulation(body, force=default_force(body).without_damping(), device=device, precision=precision,
                     method="fire")
    sim.step(steps)
    wp.synchronize_device(sim.device)
    t0 = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(sim.device)
    return body.n * steps / (time.perf_counter() - t0)


def one(scale: float, seed: int, method: str, precision: str, device: str, max_steps: int | None,
        rate_steps: int, skin: float | None = None) -> dict:
    doc = scenes(scale, seeds=[seed], device=device)["grf"][0]
    scene = Scene.from_dict({k: v for k, v in doc.items() if k in ("dimension", "seed", "device", "precision",
                                                                    "material", "fill")})
    t0 = time.perf_counter()
    _, body = stages.fill(scene, device=device)
    wp.synchronize()
    fill_seconds = time.perf_counter() - t0
    rules = "fire2" if method == "fire2" else "fire"
    spec = Cure(method="damped" if method == "damped" else "fire", fire_rules=rules, precision=precision,
                max_steps=max_steps or doc["cure"]["max_steps"], skin="auto" if skin is None else skin)
    out, res = stages.cure(body, spec, device=device, precision=precision)
    loop = res.phases.get("stepping", float("nan"))
    rate, host_residual = plain_rate(out, spec.method, device, precision, rate_steps)
    loop_rate = body.n * res.steps / loop if loop > 0 else float("nan")
    own = fire_rate(out, device, precision, rate_steps) if spec.method == "fire" else None
    return {**provenance(device), "scale": scale, "seed": seed, "n": body.n, "device_name": device_name(device),
            "skin": res.loop.get("skin"), "method": spec.method, "fire_rules": rules if spec.method == "fire" else None, "precision": precision,
            "steps": res.steps, "reason": res.reason, "cured": res.cured, "elastic_residual": res.max_force,
            "elastic_residual_host": host_residual, "cure_precision": res.precision,
            "kinetic_per_particle": res.kinetic_per_particle, "max_speed": res.max_speed,
            "stage_seconds": res.seconds, "loop_seconds": loop, "phases": res.phases, "loop": res.loop,
            "fill_seconds": fill_seconds,
            "plain_rate": rate, "fire_step_rate": own, "loop_rate": loop_rate, "loop_fraction": loop_rate / rate, "fire": res.fire,
            "warning": res.warning}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0])
    ap.add_argument("--methods", nargs="+", default=["damped", "fire", "fire2"], choices=["damped", "fire", "fire2"])
    ap.add_argument("--precision", nargs="+", default=["float32"], choices=["float32", "float64"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--rate-steps", type=int, default=2000)
    ap.add_argument("--skin", type=float, nargs="+", default=[None],
                    help="the cure's list skin(s), D0 (default: the scene's); several are run by turns")
    ap.add_argument("--out")
    ap.add_argument("--json")
    a = ap.parse_args()
    records = []
    for scale in a.scales:
        for method in a.methods:
            for prec, skin in [(p, k) for p in a.precision for k in a.skin]:
                tag = "" if skin is None else f"_skin{skin:g}"
                path = a.out and os.path.join(a.out, f"cure_s{scale:g}_seed{a.seed}_{method}_{prec}{tag}.json")
                if path and os.path.exists(path):
                    with open(path) as fh:
                        r = json.load(fh)
                else:
                    r = one(scale, a.seed, method, prec, a.device, a.max_steps, a.rate_steps, skin)
                    if path:
                        os.makedirs(a.out, exist_ok=True)
                        write_json(path, r)
                records.append(r)
                print(f"s={scale:g} n={r['n']} {method:6s} {prec} skin {r.get('skin', 0.3):g}: {r['reason']:14s} steps {r['steps']:7d}  "
                      f"residual {r['elastic_residual']:.2e} (host {r.get('elastic_residual_host', float('nan')):.2e})  stage {r['stage_seconds']:.2f} s  loop "
                      f"{r['loop_seconds']:.2f} s  fill {r['fill_seconds']:.2f} s  loop/plain "
                      f"{r['loop_fraction']:.2f}  builds {r['loop'].get('rebuilds')} looks {r['loop'].get('skin_checks')}  phases "
                      + " ".join(f"{k} {v:.2f}" for k, v in r["phases"].items()), flush=True)
    if a.json:
        write_json(a.json, {"records": records})


if __name__ == "__main__":
    main()
