"""Linear response cost against body size: pairs and blocks, assembly, CG solves and iterations.

    python bench/linear.py [--device cpu|cuda:0] [--sizes 1e3 1e4 1e5] [--methods host scipy warp]
                           [--preconditioners auto block_jacobi amg] [--matvecs float64 float32]
                           [--lattice SIZES]
                           [--dim 2] [--no-cure] [--no-check] [--json PATH]

Bodies: the large2d (large3d) GRF fills of bench/fill.py scaled to each size, cured on the
device with the engine's default cure (float32; a fill is far from balance and its Hessian
indefinite: CG does not converge on it), cached under --cache (the CPU cure of 1e4 particles
takes minutes, 1e5 about an hour).  Each body: ``linear_response`` (3 strain
modes in 2D, 6 in 3D) with the balance check off unless --check (the cure's float32 rest
leaves ~1e-5 k_c D0, under the default tolerance), timed as setup (pair list, blocks,
outer layer, hull) + assembly and solve per mode, with CG's iterations.  The machine's load
(``uptime``) is recorded beside the figures.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402

from step import commit, device_name  # noqa: E402


def body_of_size(n: float, dim: int, cure: bool, cache: str, device: str = "cpu", seed: int = 0):
    """A GRF body of about n particles (bench/fill.py's large cases scaled), cured if asked."""
    import grfsim
    from grfsim.fill import grf, make_body
    from grfsim.scene import Cure
    from fill import case_params

    path = os.path.join(cache, f"linear_{dim}d_{int(n)}_{seed}_{'cured' if cure else 'fill'}.npz")
    f = grf(**case_params("large3d" if dim == 3 else "large2d", device, scale=n / 1e6), seed=seed, device=device)
    body = make_body(f)
    if not cure:
        return body, {}
    if os.path.exists(path):
        z = np.load(path)
        return body.with_state(z["position"], np.zeros_like(z["position"])), json.loads(str(z["info"]))
    t0 = time.perf_counter()
    cured, info = grfsim.cure(body, Cure(), device=device, precision="float32")
    meta = {"cure_steps": info.steps, "cured": info.cured, "cure_seconds": time.perf_counter() - t0}
    os.makedirs(cache, exist_ok=True)
    tmp = path + ".tmp.npz"
    np.savez(tmp, position=cured.position, info=json.dumps(meta))
    os.replace(tmp, path)
    return cured.with_state(cured.position, np.zeros_like(cured.position)), meta


def lattice_of_size(n: float, dim: int):
    """The hexagonal banded body (touching equal disks, at balance by construction) of about
    n particles: a stand-in where a GRF body of that size cannot be cured in the time at hand
    (2D only)."""
    from grfsim.linear.lattices import hex_body

    if dim != 2:
        raise SystemExit("--lattice is 2D only")
    return hex_body(math.sqrt(n / (2 * math.pi / math.sqrt(3))), 0.5), {"body": "hexagonal lattice"}


def measure(body, device: str, method: str, check: bool, preconditioner: str = "auto",
            matvec: str = "auto") -> dict:
    from grfsim.linear import linear_response
    from grfsim.linear import solve

    # the solver's "auto" rules decide by size (the preconditioner by AMG_FROM, Warp CG's
    # arithmetic from WARP_MATVEC); the bench forces both; the record names the arithmetic taken
    # (by all the body's degrees of freedom: nearly all are free)
    auto, mv = solve.AMG_FROM, solve.WARP_MATVEC
    solve.AMG_FROM = {"amg": 0, "block_jacobi": 1 << 62}.get(preconditioner, auto)
    solve.WARP_MATVEC = matvec
    try:
        t0 = time.perf_counter()
        t = linear_response(body, device=device, method=method, check=check, maxiter=100_000)
        wall = time.perf_counter() - t0
    finally:
        solve.AMG_FROM, solve.WARP_MATVEC = auto, mv
    taken = "block_jacobi" if method == "warp" else preconditioner
    return {"method": method, "preconditioner": taken, "matvec": solve.warp_matvec(matvec, body.n * body.dim) if method == "warp" else "float64",
            "setup_and_assembly_s": t.seconds[0], "solve_s": t.seconds[1], "wall_s": wall,
            "iterations": t.iterations, "residuals": t.residuals, "balance": t.balance,
            "isotropy_index": t.isotropy_index, "boundary": t.boundary}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", nargs="+", type=float, default=[1e3, 3e3, 1e4, 3e4, 1e5])
    ap.add_argument("--methods", nargs="+", default=None, help="default: host, scipy and warp on the CPU, warp on CUDA")
    ap.add_argument("--preconditioners", nargs="+", default=["auto"], choices=["auto", "block_jacobi", "amg"],
                    help="the host CG's preconditioners to time (Warp's CG: block Jacobi)")
    ap.add_argument("--matvecs", nargs="+", default=["auto"], choices=["auto", "float64", "float32"],
                    help="Warp's CG's arithmetic to time (float32: refined in float64, grfsim.linear.solve)")
    ap.add_argument("--warp-max", type=float, default=4e3, help="on the CPU, Warp's CG only up to this size")
    ap.add_argument("--dim", type=int, default=2, choices=[2, 3])
    ap.add_argument("--no-cure", action="store_true", help="bodies straight from the fill (CG will not converge)")
    ap.add_argument("--check", action="store_true", help="apply the balance check (default off: timing)")
    ap.add_argument("--lattice", nargs="*", type=float, default=[],
                    help="sizes measured on the hexagonal banded body instead of a cured GRF body")
    ap.add_argument("--cache", default=os.path.expanduser("~/.cache/grfsim/bench_linear"))
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    import grfsim

    device = grfsim.resolve_device(a.device)
    methods = a.methods or (["host", "scipy", "warp"] if device == "cpu" else ["warp"])
    rows, warmed = [], set()
    for n in a.sizes:
        if n in a.lattice:
            body, meta = lattice_of_size(n, a.dim)
        else:
            body, meta = body_of_size(n, a.dim, not a.no_cure, a.cache, device)
            meta = {"body": "GRF, cured" if not a.no_cure else "GRF fill", **meta}
        cases = [(m, pc, mv) for m in methods for pc in (["auto"] if m == "warp" else a.preconditioners)
                 for mv in (a.matvecs if m == "warp" else ["float64"])]
        for m, pc, mv in cases:
            if device == "cpu" and m == "warp" and body.n > a.warp_max:
                continue
            if m not in warmed:  # compile and warm up
                measure(body, device, m, a.check)
                warmed.add(m)
            r = {"n": body.n, "dim": a.dim, "device": device, **meta, **measure(body, device, m, a.check, pc, mv),
                 "load": os.getloadavg()[0]}
            rows.append(r)
            print(f"{r['n']:>8} {m:>6} {pc:>12} {mv:>7}  setup+assembly {r['setup_and_assembly_s']:8.3f} s  solve "
                  f"{r['solve_s']:8.3f} s  CG iterations {r['iterations']}  load {r['load']:.1f}", flush=True)
    out = {"results": rows, "device_name": device_name(device), "commit": commit(),
           "load": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()}
    if a.json:
        tmp = a.json + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(out, fh, indent=1)
        os.replace(tmp, a.json)
    print(out["load"])


if __name__ == "__main__":
    main()
