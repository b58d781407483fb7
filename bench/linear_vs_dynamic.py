"""Each specimen's linear stiffness against the slope of its quasi-static compression curve.

    python bench/linear_vs_dynamic.py [--scene examples/thesis_grf.toml] [--json PATH]

The scene's fill and cure (cured in float64, to a force balance the linearisation can use),
its cut; each specimen settled alone (the default cure, float64: the dynamic test settles its
specimens the same way before the walls close), then
- linear: ``specimen_stiffness`` with glued platens and with the test's wall springs
  (contacts the walls make by 0.5% strain), and the body's ``linear_response``;
- dynamic: the scene's compression test (its precision), the least-squares slope of stress
  against wall strain (closure / height, the linear stiffness's strain) and against the
  20%-particle strain, over 0.5-2% strain.
Reports the ratios linear / dynamic per angle.  On the CPU the whole run takes minutes.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402

WINDOW = (0.005, 0.02)


def slope(strain, stress, lo=WINDOW[0], hi=WINDOW[1]) -> float:
    e, s = np.asarray(strain), np.asarray(stress)
    m = (e >= lo) & (e <= hi)
    if m.sum() < 3:
        return float("nan")
    return float(np.polyfit(e[m], s[m], 1)[0])


def checked(fn, body, **kw):
    """fn(body) with the balance check; past it, say so and measure without (the result
    then carries balance = nan and the message is printed)."""
    from grfsim.linear import NotAtBalance

    try:
        return fn(body, **kw)
    except NotAtBalance as e:
        print(f"  {body.meta.get('angle', 'body')}: {e}", flush=True)
        return fn(body, check=False, **kw)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="examples/thesis_grf.toml")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    from grfsim import Scene, stages
    from grfsim.linear import linear_isotropic_deviation, linear_response, specimen_stiffness
    from grfsim.scene import Cure

    scene = Scene.from_file(a.scene)
    t0 = time.perf_counter()
    _, body = stages.fill(scene, device=a.device)
    cured, cinfo = stages.cure(body, scene.cure, device=a.device, precision="float64")
    print(f"n = {body.n}, cured: {cinfo['cured']} in {cinfo['steps']} steps, {time.perf_counter() - t0:.0f} s",
          flush=True)
    tensor = checked(linear_response, cured)
    specimens = stages.cut(cured, scene.cut)
    settled = [stages.cure(s, Cure(), device=a.device, precision="float64")[0] for s in specimens]
    settled = [s.with_state(s.position, np.zeros_like(s.position)) for s in settled]
    lin = {}
    for s in settled:
        g = checked(specimen_stiffness, s, platen="glued")
        w = checked(specimen_stiffness, s, platen="wall_springs")
        lin[s.meta["angle"]] = (g, w)
    print(f"linear done, {time.perf_counter() - t0:.0f} s; dynamic test ...", flush=True)
    test = stages.compression_test(specimens, scene.test, device=a.device, precision=scene.precision)
    rows = []
    for c in test["specimens"]:
        ang = c["angle"]
        g, w = lin[ang]
        dyn_wall = slope(c["strain_wall"], c["stress"])
        dyn_20 = slope(c["strain"], c["stress"])
        rows.append({"angle": ang, "n": int(c["n"]), "linear_glued": g.stiffness, "linear_wall_springs": w.stiffness,
                     "wall_contacts": [w.bottom, w.top], "glued_layer": [g.bottom, g.top],
                     "dynamic_wall_strain": dyn_wall, "dynamic_20pct_strain": dyn_20,
                     "glued_over_dynamic": g.stiffness / dyn_wall, "walls_over_dynamic": w.stiffness / dyn_wall,
                     "glued_over_dynamic_20pct": g.stiffness / dyn_20, "balance": [g.balance, w.balance],
                     "iterations": [g.iterations, w.iterations], "poisson_linear_glued": g.poisson_ratio})
    dev = {k: linear_isotropic_deviation({r["angle"]: r[k] for r in rows}) for k in
           ("linear_glued", "linear_wall_springs", "dynamic_wall_strain")}
    out = {"scene": a.scene, "n": body.n, "cure": {k: cinfo[k] for k in ("cured", "steps", "reason")},
           "tensor": {"C": tensor.C.tolist(), "isotropy_index": tensor.isotropy_index,
                      "distance_to_isotropic": tensor.distance_to_isotropic, "E_mean": float(tensor.E.mean()),
                      "nu_mean": float(np.nanmean(tensor.nu)), "balance": tensor.balance},
           "specimens": rows, "deviation_percent": dev, "window": WINDOW,
           "kinetic_to_work_max": test["kinetic_to_work_max"], "seconds": time.perf_counter() - t0,
           "load": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()}
    print(f"{'angle':>6} {'glued':>9} {'walls':>9} {'dyn(wall)':>9} {'dyn(20%)':>9} {'g/d':>6} {'w/d':>6}")
    for r in rows:
        print(f"{r['angle']:6.0f} {r['linear_glued']:9.4g} {r['linear_wall_springs']:9.4g} "
              f"{r['dynamic_wall_strain']:9.4g} {r['dynamic_20pct_strain']:9.4g} {r['glued_over_dynamic']:6.3f} "
              f"{r['walls_over_dynamic']:6.3f}")
    print("deviation %:", json.dumps(dev))
    if a.json:
        tmp = a.json + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(out, fh, indent=1)
        os.replace(tmp, a.json)


if __name__ == "__main__":
    main()
