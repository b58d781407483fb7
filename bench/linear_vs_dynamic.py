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
- statics (--static): the engine itself under glued platens: the platen layers displaced by
  a strain and held (their mass x 1e9), the rest relaxed by the default cure in float64, the
  platen reactions from ``Simulation.forces()``: the banded force's own secant stiffness at
  that strain, against which the linear one must agree as the strain goes to zero.
Reports the ratios linear / dynamic per angle and the dynamic curve's slopes over several
windows.  The cured body and settled specimens are cached (--cache).  On the CPU the whole
run takes 15-30 minutes.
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
WINDOWS = ((0.001, 0.005), (0.005, 0.02), (0.02, 0.04))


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


def prepared(scene, scene_path: str, device: str, cache: str):
    """The scene's cured body (float64) and its cut specimens settled alone, cached."""
    from grfsim import stages
    from grfsim.scene import Cure

    path = os.path.join(cache, os.path.basename(scene_path) + f".seed{scene.seed}.npz")
    t0 = time.perf_counter()
    _, body = stages.fill(scene, device=device)
    if os.path.exists(path):
        z = np.load(path, allow_pickle=False)
        cured = body.with_state(z["cured"], np.zeros_like(z["cured"]))
        cinfo = json.loads(str(z["info"]))
    else:
        cured, info = stages.cure(body, scene.cure, device=device, precision="float64")
        cinfo = {k: getattr(info, k) for k in ("cured", "steps", "reason")}
    specimens = stages.cut(cured, scene.cut)
    if os.path.exists(path):
        settled = [s.with_state(z[f"settled{k}"], np.zeros_like(s.position)) for k, s in enumerate(specimens)]
    else:
        settled = [stages.cure(s, Cure(), device=device, precision="float64")[0] for s in specimens]
        settled = [s.with_state(s.position, np.zeros_like(s.position)) for s in settled]
        os.makedirs(cache, exist_ok=True)
        tmp = path + ".tmp.npz"
        np.savez(tmp, cured=cured.position, info=json.dumps(cinfo),
                 **{f"settled{k}": s.position for k, s in enumerate(settled)})
        os.replace(tmp, path)
    print(f"n = {body.n}, cured: {cinfo['cured']} in {cinfo['steps']} steps; specimens settled, "
          f"{time.perf_counter() - t0:.0f} s", flush=True)
    return body, cured, cinfo, specimens, settled


def engine_glued(s, strain: float, device: str) -> float:
    """The engine's secant stiffness under glued platens at ``strain`` (see the module doc)."""
    from dataclasses import replace

    from grfsim import Simulation, stages
    from grfsim.linear.response import _extent, platen_sets
    from grfsim.scene import Cure

    bottom, top, _ = platen_sets(s, "glued", None, 0.005)
    lo, hi = _extent(s, 1)
    delta = strain * (hi - lo)
    x = s.position.copy()
    x[bottom, 1] += 0.5 * delta
    x[top, 1] -= 0.5 * delta
    m = np.array(np.broadcast_to(s.mass, (s.n,)), dtype=float)
    m[bottom | top] *= 1e9  # held: they barely move while the rest relaxes
    held = replace(s, position=x, velocity=np.zeros_like(x), mass=m, meta=dict(s.meta))
    relaxed, _ = stages.cure(held, Cure(), device=device, precision="float64")
    relaxed = relaxed.with_state(relaxed.position, np.zeros_like(x))
    F = Simulation(relaxed, device=device, precision="float64").forces()
    F0 = Simulation(s, device=device, precision="float64").forces()
    fb, ft = -(F - F0)[bottom, 1].sum(), -(F - F0)[top, 1].sum()  # what the platens apply
    width = _extent(s, 0)[1] - _extent(s, 0)[0]
    return 0.5 * (fb - ft) / width / strain


def _newton(s, x, free, F0, bottom, top, width, eps):
    """Newton corrections at fixed platens to a residual of 1e-10 (user force) on the free
    particles; returns the new positions and the forces there.  Raises NotPositiveDefinite
    when CG meets non-positive curvature, RuntimeError when 20 corrections do not do."""
    from grfsim.linear import banded_system
    from grfsim.linear.solve import DirichletSolver, host_pcg

    for _ in range(20):
        sy = banded_system(s.with_state(x, np.zeros_like(x)))
        F = np.where(free, sy.force.numpy(), 0.0)
        if np.abs(F).max() < 1e-10:
            return x, sy.force.numpy()
        A = DirichletSolver(sy, free)
        du, _, _ = host_pcg(A.A_host, A.M_host.matvec, F.ravel(), 1e-10, 100_000)
        x = x + du.reshape(x.shape)
    raise RuntimeError(f"Newton did not converge at strain {eps:g}")


def static_path(s, step: float, max_strain: float, min_step: float | None = None, state: dict | None = None
                ) -> list[dict]:
    """The banded force's static path under glued platens by Newton continuation: strain
    steps of ``step`` (halved, down to ``min_step`` = step / 1024 by default, where Newton fails), each a tangent
    predictor and Newton corrections.  Each point: strain, secant stiffness (platen reaction
    over strain), tangent stiffness (``specimen_stiffness`` there).  It stops where no step
    down to ``min_step`` finds a stable equilibrium (CG meets non-positive curvature): the
    branch ends there (a fold), and the particles rearrange.  ``state``, if given, receives
    the last stable positions ("x")."""
    from grfsim.linear import NotPositiveDefinite, banded_system, specimen_stiffness
    from grfsim.linear.response import _extent, platen_sets
    from grfsim.linear.solve import DirichletSolver

    min_step = min_step or step / 1024
    bottom, top, _ = platen_sets(s, "glued", None, 0.005)
    height = _extent(s, 1)[1] - _extent(s, 1)[0]
    width = _extent(s, 0)[1] - _extent(s, 0)[0]
    F0 = banded_system(s).force.numpy()
    free = np.repeat(~(bottom | top)[:, None], s.dim, axis=1)
    x, eps, out, h = s.position.copy(), 0.0, [], step
    while eps < max_strain - 1e-12:
        du = np.zeros_like(x)
        du[bottom, 1], du[top, 1] = 0.5 * h * height, -0.5 * h * height
        try:
            pred = x + DirichletSolver(banded_system(s.with_state(x, np.zeros_like(x))), free,
                                       maxiter=100_000).solve(du).u
            x_new, F = _newton(s, pred, free, F0, bottom, top, width, eps + h)
            tangent = specimen_stiffness(s.with_state(x_new, np.zeros_like(x)), check=False,
                                         maxiter=100_000).stiffness
        except (NotPositiveDefinite, RuntimeError) as e:
            if h / 2 < min_step:
                out.append({"strain": eps + h, "unstable": str(e)})
                break
            h /= 2
            continue
        x, eps = x_new, eps + h
        R = F - F0
        secant = 0.5 * (-R[bottom, 1].sum() + R[top, 1].sum()) / width / eps
        out.append({"strain": eps, "secant": secant, "tangent": tangent})
        h = min(step, 2 * h)
    if state is not None:
        state["x"] = x
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="examples/thesis_grf.toml")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--static", nargs="*", type=float, default=None, help="strains of the engine statics")
    ap.add_argument("--path", nargs=2, type=float, default=None, metavar=("STEP", "MAX"),
                    help="the static path under glued platens by Newton continuation")
    ap.add_argument("--no-dynamic", action="store_true")
    ap.add_argument("--seats", nargs="+", type=float, default=[0.005, 0.01, 0.02])
    ap.add_argument("--cache", default=os.path.expanduser("~/.cache/grfsim/linear_vs_dynamic"))
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    from grfsim import Scene, stages
    from grfsim.linear import linear_isotropic_deviation, linear_response, specimen_stiffness

    scene = Scene.from_file(a.scene)
    t0 = time.perf_counter()
    body, cured, cinfo, specimens, settled = prepared(scene, a.scene, a.device, a.cache)
    tensor = checked(linear_response, cured)
    rows = {}
    for s in settled:
        g = checked(specimen_stiffness, s, platen="glued")
        r = {"angle": s.meta["angle"], "n": s.n, "linear_glued": g.stiffness, "glued_layer": [g.bottom, g.top],
             "balance": g.balance, "iterations": g.iterations, "poisson_linear_glued": g.poisson_ratio}
        for seat in a.seats:
            w = checked(specimen_stiffness, s, platen="wall_springs", seat_strain=seat)
            r[f"linear_walls_seat_{seat:g}"] = w.stiffness
            r[f"wall_contacts_seat_{seat:g}"] = [w.bottom, w.top]
        for e in a.static or []:
            r[f"engine_glued_{e:g}"] = engine_glued(s, e, a.device)
            print(f"  {s.meta['angle']:g}: engine glued at {e:g}: {r[f'engine_glued_{e:g}']:.5g} "
                  f"(linear {g.stiffness:.5g})", flush=True)
        if a.path:
            r["static_path"] = static_path(s, *a.path)
            last = r["static_path"][-1]
            r["stable_to_strain"] = r["static_path"][-2]["strain"] if "unstable" in last and \
                len(r["static_path"]) > 1 else (0.0 if "unstable" in last else None)
            print(f"  {s.meta['angle']:g}: static path stable to strain {r['stable_to_strain']}", flush=True)
        rows[s.meta["angle"]] = r
    print(f"linear done, {time.perf_counter() - t0:.0f} s", flush=True)
    out = {"scene": a.scene, "n": body.n, "cure": cinfo,
           "tensor": {"C": tensor.C.tolist(), "isotropy_index": tensor.isotropy_index,
                      "distance_to_isotropic": tensor.distance_to_isotropic, "E_mean": float(tensor.E.mean()),
                      "E_min": float(tensor.E.min()), "E_max": float(tensor.E.max()),
                      "nu_mean": float(np.nanmean(tensor.nu)), "balance": tensor.balance}}
    if not a.no_dynamic:
        test = stages.compression_test(specimens, scene.test, device=a.device, precision=scene.precision)
        for c in test.specimens:
            r = rows[c.angle]
            for lo, hi in WINDOWS:
                r[f"dynamic_wall_{lo:g}_{hi:g}"] = slope(c.strain_wall, c.stress, lo, hi)
                r[f"dynamic_20pct_{lo:g}_{hi:g}"] = slope(c.strain, c.stress, lo, hi)
            r["glued_over_dynamic_wall"] = r["linear_glued"] / r["dynamic_wall_0.005_0.02"]
            r["glued_over_dynamic_20pct"] = r["linear_glued"] / r["dynamic_20pct_0.005_0.02"]
            k = max(1, len(c.stress) // 200)
            r["curve"] = {q: np.asarray(getattr(c, q))[::k].tolist() for q in ("strain", "strain_wall", "stress")}
        out["kinetic_to_work_max"] = test.kinetic_to_work_max
    keys = [k for k in next(iter(rows.values())) if k.startswith(("linear_", "engine_", "dynamic_", "stable_"))
            and isinstance(next(iter(rows.values()))[k], float)]
    out["deviation_percent"] = {k: linear_isotropic_deviation({a_: r[k] for a_, r in rows.items()})
                                for k in keys if not k.startswith("stable_") and all(r[k] > 0 for r in rows.values())}
    out["specimens"] = list(rows.values())
    out["seconds"] = time.perf_counter() - t0
    out["load"] = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"{'quantity':>26} " + " ".join(f"{a_:>9g}" for a_ in rows))
    for k in keys:
        print(f"{k:>26} " + " ".join(f"{r[k]:9.4g}" for r in rows.values()))
    print("linear isotropic deviation (glued), %:", json.dumps(out["deviation_percent"].get("linear_glued")))
    if a.json:
        tmp = a.json + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(out, fh, indent=1)
        os.replace(tmp, a.json)


if __name__ == "__main__":
    main()
