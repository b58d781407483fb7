"""One large 2D GRF body through the pipeline's stages on one device: fill, cure, cut, test,
with the memory each needs and the time each takes.

    python bench/scale.py --n 1e8 [--device cuda:0] [--cure-steps S] [--test-steps S] [--json PATH]

The body is ``grfsim paper``'s GRF body scaled to about n particles (disk, thesis material,
alpha and M scaled as the paper does).  Curing to equilibrium and a full compression test
take a number of steps that grows with the body's size (waves must cross it many times), so
both stages run a bounded number of steps here and report their rate; the steps a full run
would need come from the paper's own runs at smaller sizes (see bench/RESULTS.md).
The test runs one specimen (the 0 degree cut) under the thesis protocol's walls.
"""
import argparse
import json
import math
import subprocess
import time

import common  # noqa: E402,F401  (grfsim on the path)

import numpy as np  # noqa: E402
import warp as wp  # noqa: E402

from common import commit, device_name  # noqa: E402


def gpu_memory_used(device):
    """Device memory in use (bytes, nvidia-smi: all of it, the CUDA context included)."""
    if not device.startswith("cuda"):
        return None
    try:
        out = subprocess.check_output(["nvidia-smi", "--query-gpu=memory.used", "--format=csv,noheader,nounits"],
                                      text=True)
        return int(out.split()[0]) * 2**20
    except Exception:
        return None


def timed_steps(sim, steps):
    """Seconds for ``steps`` steps after 10 warm-up steps, and the diagnostics at the end
    (checked by the stability guard)."""
    sim.step(10)
    wp.synchronize()
    t = time.perf_counter()
    sim.step(steps)
    d = sim.diagnostics()
    sim.check(d)
    wp.synchronize()
    return time.perf_counter() - t, d


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=float, default=1e5)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--cure-steps", type=int, default=200)
    ap.add_argument("--test-steps", type=int, default=200)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    wp.config.log_level = 30
    wp.init()
    from grfsim import stages
    from grfsim.experiments.paper import scenes
    from grfsim.scene import Scene
    from grfsim import Simulation
    from grfsim.units import units_for

    dev = a.device
    scale = a.n / 4659.0
    doc = scenes(scale, seeds=(0,), device=dev)["grf"][0]
    scene = Scene.from_dict(doc)
    rows = {}
    mem = {}

    def mark(stage, seconds, **kw):
        rows[stage] = {"seconds": seconds, **kw}
        print(f"{stage:>12} {seconds:9.2f} s  " + "  ".join(f"{k}={v}" for k, v in kw.items()), flush=True)

    t = time.perf_counter()
    f, body = stages.fill(scene, device=dev)
    wp.synchronize()
    mark("fill", time.perf_counter() - t, n=f.n, trials=f.stats.trials,
         trials_per_s=round(f.stats.trials_per_s), packing=round(f.stats.packing_fraction, 4))
    mem["after_fill"] = gpu_memory_used(dev)
    n = body.n
    # cure: the cure stage's simulation (background drag), a bounded number of steps
    spec = scene.cure
    u = units_for(body)
    t = time.perf_counter()
    zeta = stages.slowest_mode_damping(body) if spec.background_damping == "auto" else spec.background_damping
    sim = Simulation(body, device=dev, precision=scene.precision,
                     steps_per_period=scene.integrator.steps_per_period, skin=scene.integrator.skin,
                     drag=2.0 * zeta * u.omega0)
    wp.synchronize()
    mark("cure_setup", time.perf_counter() - t, bytes_per_particle=round(sim.bytes_per_particle(), 1),
         neighbours=round(sim.n_pairs_listed / n, 2), dt_limited_by=sim.dt_limited_by)
    mem["cure_simulation"] = gpu_memory_used(dev)
    r0 = sim.rebuilds
    sec, d = timed_steps(sim, a.cure_steps)
    mark("cure_steps", sec, steps=a.cure_steps, particle_steps_per_s=round(n * a.cure_steps / sec),
         rebuilds=sim.rebuilds - r0, kinetic_per_particle=d.kinetic / n / (u.m0 * u.velocity**2))
    t = time.perf_counter()
    cured = sim.to_body()
    del sim
    mark("cure_readback", time.perf_counter() - t)
    t = time.perf_counter()
    specimens = stages.cut(cured, scene.cut)
    mark("cut", time.perf_counter() - t, specimens=[s.n for s in specimens])
    # test: one specimen between the thesis protocol's walls (its damping, its wall speed)
    s0 = stages.thesis_damping(specimens[0], stages.THESIS_DAMPING_RATIO)
    y_bot, y_top = float(np.min(s0.position[:, 1] - s0.radius)), float(np.max(s0.position[:, 1] + s0.radius))
    duration = stages.loading_duration(scene.test.model_copy(update={"protocol": "thesis"}), s0, [y_top - y_bot])
    walls = stages.loading_walls(s0, y_bot, y_top, scene.test.strain, duration)
    t = time.perf_counter()
    tsim = Simulation(s0, walls=walls, device=dev, precision=scene.precision,
                      steps_per_period=scene.integrator.steps_per_period, skin=scene.integrator.skin)
    wp.synchronize()
    full_steps = int(math.ceil(duration * tsim.units.omega0 / tsim.dt))
    mark("test_setup", time.perf_counter() - t, n=s0.n, bytes_per_particle=round(tsim.bytes_per_particle(), 1),
         full_test_steps=full_steps)
    mem["test_simulation"] = gpu_memory_used(dev)
    sec, d = timed_steps(tsim, a.test_steps)
    mark("test_steps", sec, steps=a.test_steps, particle_steps_per_s=round(s0.n * a.test_steps / sec),
         wall_force=d.wall_forces[1][1] if d.wall_forces else None,
         projected_full_test_s=round(sec / a.test_steps * full_steps, 1))
    out = {"device": dev, "device_name": device_name(dev), "commit": commit(), "n": n, "scale": scale,
           "stages": rows, "gpu_memory_bytes": mem,
           "gpu_memory_bytes_per_particle": {k: (v / n if v else None) for k, v in mem.items()}}
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1, default=float)
    print(json.dumps(out, default=float))


if __name__ == "__main__":
    main()
