"""The ``grfsim`` command line."""
from __future__ import annotations

import argparse
import json
import sys
import time

from . import __version__


def _relax(args) -> int:
    from .errors import GrfsimError
    from .io import write_json
    from .progress import progress_bar
    from .engine import Simulation
    from .synthetic import dense_random_body

    body = dense_random_body(args.n, args.dimension, seed=args.seed)
    t0 = time.perf_counter()
    try:
        sim = Simulation(body, device=args.device, precision=args.precision,
                         steps_per_period=args.steps_per_period)
        setup = time.perf_counter() - t0
        with progress_bar(args.steps, "relax") as bar:
            t1 = time.perf_counter()
            diags = sim.run(args.steps, sample_every=max(1, args.steps // 10), progress=bar)
            wall = time.perf_counter() - t1
    except GrfsimError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"grfsim {__version__}: {body.n} particles ({args.dimension}D) relaxing under the banded bilinear "
          f"force on {sim.device}, {args.precision}")
    print(f"units: D0={sim.units.D0:.4g}  m0={sim.units.m0:.4g}  omega0={sim.units.omega0:.4g}  "
          f"dt={sim.dt / sim.units.omega0:.4g} ({args.steps_per_period:g} steps per period)")
    print(f"{'step':>7} {'time':>9} {'kinetic':>11} {'elastic':>11} {'total':>11} {'|p|':>9} "
          f"{'max speed':>10} {'contacts':>8}")
    for d in diags:
        p = sum(c * c for c in d.momentum) ** 0.5
        print(f"{d.step:7d} {d.time:9.3f} {d.kinetic:11.4e} {d.elastic:11.4e} {d.total:11.4e} {p:9.2e} "
              f"{d.max_speed:10.3e} {d.contacts:8d}")
    rate = body.n * args.steps / wall
    print(f"{args.steps} steps in {wall:.2f} s ({rate:.3g} particle-steps/s; set-up and compile {setup:.2f} s; "
          f"{sim.rebuilds} neighbour rebuilds)")
    if args.json:
        write_json(args.json, {"command": "relax", "n": body.n, "dimension": args.dimension, "device": sim.device,
                               "precision": args.precision, "units": sim.units.as_dict(), "steps": args.steps,
                               "wall_time_s": wall, "particle_steps_per_s": rate, "rebuilds": sim.rebuilds,
                               "diagnostics": [d.as_dict() for d in diags]})
        print(f"wrote {args.json}")
    return 0


def _fill(args) -> int:
    from .errors import GrfsimError
    from .io import write_json
    from .plots import plot_fill
    from .progress import progress_bar
    from .results import write_fill_result
    from .scene import Scene
    from .stages import fill
    from .device import resolve_device

    try:
        scene = Scene.from_file(args.spec)
        if scene.fill.method == "body":
            raise GrfsimError("fill.method: 'body' starts from an earlier result; there is nothing to fill")
        device = resolve_device(args.device or scene.device)
        with progress_bar(getattr(scene.fill, "max_rejections", 0), "fill") as bar:
            f, body = fill(scene, device=device, progress=bar)
    except GrfsimError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    s = f.stats
    print(f"{scene.fill.method} fill on {device}: n = {f.n}, packing fraction {s.packing_fraction:.4f}"
          + (f", r_n/r1 = {s.rn_over_r1:.4f}, {s.trials} trials ({s.rejections} rejections) in "
             f"{s.seconds:.3f} s = {s.trials_per_s:.3g} trials/s" if s.trials is not None else ""))
    if args.out:
        write_fill_result(args.out, body, s, f.rejections_before, scene.to_dict(), scene.seed, device)
        print(f"wrote {args.out}")
    if args.plot:
        plot_fill(args.plot, f.position, f.radius, s, title=f"{scene.fill.method}: {f.n} particles")
        print(f"wrote {args.plot}")
    if args.json:
        write_json(args.json, {"command": "fill", "device": device, "stats": s.to_dict()})
        print(f"wrote {args.json}")
    return 0


def _stage_bars():
    """A progress bar per stage (on a terminal), as run()'s progress callback."""
    import sys as _sys

    from tqdm import tqdm

    state = {"stage": None, "bar": None}
    if not _sys.stderr.isatty():
        return None, lambda: None

    def update(stage, done, total):
        if stage != state["stage"]:
            if state["bar"] is not None:
                state["bar"].close()
            state["stage"] = stage
            state["bar"] = tqdm(total=total, desc=stage, dynamic_ncols=True, leave=False)
        state["bar"].n = done
        state["bar"].refresh()

    def close():
        if state["bar"] is not None:
            state["bar"].close()
    return update, close


def _run(args) -> int:
    from .errors import GrfsimError
    from .io import write_json
    from .pipeline import run
    from .scene import Scene

    try:
        scene = Scene.from_file(args.scene)
        update, close = _stage_bars()
        try:
            res = run(scene, device=args.device, progress=update)
        finally:
            close()
    except GrfsimError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"grfsim {__version__}: stages {' -> '.join(scene.stages)} on {res.device}: body of {res.body.n} particles")
    for st, sec in res.seconds.items():
        extra = ""
        if st == "fill" and res.fill:
            extra = f"  n = {res.fill.n}, packing fraction {res.fill.packing_fraction:.4f}"
        if st == "cure":
            c = res.cure
            extra = f"  {c.reason} after {c.steps} steps ({c.periods:.1f} periods)"
            if c.warning:
                print(f"warning: {c.warning}", file=sys.stderr)
        if st == "cut":
            extra = "  specimens: " + ", ".join(f"{s.meta['angle']:g} deg {s.n}" for s in res.specimens)
        if st == "test":
            t = res.test
            extra = (f"  {t.protocol}, {t.steps} steps, kinetic/work <= {t.kinetic_to_work_max:.3g}, "
                     f"kinetic/elastic <= {t.kinetic_to_elastic_max:.3g}")
        print(f"  {st:>8}: {sec:8.2f} s{extra}")
    if res.isotropy and res.isotropy.isotropic_deviation:
        print("isotropic deviation (%): " + ", ".join(f"{k} deg {v:.2f}" for k, v in
                                                     res.isotropy.isotropic_deviation.items()))
    if res.isotropy:
        print(f"fabric anisotropy: body {res.isotropy.body_fabric.anisotropy:.4f}")
    if args.out:
        res.write(args.out)
        print(f"wrote {args.out} and {args.out}.xdmf")
    if args.json:
        write_json(args.json, res.stress_strain())
        print(f"wrote {args.json}")
    if args.plot:
        if res.test is None:
            print("error: --plot needs a test stage", file=sys.stderr)
            return 2
        res.plot(args.plot)
        print(f"wrote {args.plot}")
    return 0


def _paper(args) -> int:
    from .errors import GrfsimError
    from .io import write_json
    from .paper import paper

    protocols = ["quasi_static", "thesis"] if args.protocol == "both" else [args.protocol]
    try:
        rep = paper(scale=args.scale, seeds=list(range(args.seeds)), protocols=protocols, device=args.device,
                    out=args.out, jobs=args.jobs)
    except GrfsimError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}/ (paper.json, stress_strain_*.png/svg, one HDF5 + XDMF + JSON per body and protocol)")
    if args.json:
        write_json(args.json, rep)
        print(f"wrote {args.json}")
    return 0


def _serve(args) -> int:
    import uvicorn

    from service.app import create_app
    from service.config import Settings

    settings = Settings.from_env(data_dir=args.data_dir, workers=args.workers)
    if settings.dask_scheduler:
        print(f"grfsim serve: jobs run on the Dask cluster at {settings.dask_scheduler}", file=sys.stderr)
    else:
        print(f"grfsim serve: {settings.workers} worker processes, data in {settings.data_dir}", file=sys.stderr)
    uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level=args.log_level)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="grfsim", description="Graduated random fill and the Boscovich banded force.")
    p.add_argument("--version", action="version", version=f"grfsim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("relax", help="relax a dense random body under the banded force and print diagnostics")
    r.add_argument("--n", type=int, default=3000)
    r.add_argument("--dimension", type=int, choices=(2, 3), default=2)
    r.add_argument("--steps", type=int, default=2000)
    r.add_argument("--steps-per-period", type=float, default=50)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--device", default="auto")
    r.add_argument("--precision", choices=("float32", "float64"), default="float32")
    r.add_argument("--json", help="write the results as JSON to this path")
    r.set_defaults(func=_relax)
    f = sub.add_parser("fill", help="fill a region (GRF or close pack) from a scene document")
    f.add_argument("spec", help="scene document (.toml or .json) with a 'fill' table")
    f.add_argument("--out", help="write the body to this HDF5 file")
    f.add_argument("--json", help="write the fill statistics as JSON to this path")
    f.add_argument("--plot", help="draw the body and the acceptance curve (PNG or SVG)")
    f.add_argument("--device", default=None, help="cpu, cuda or cuda:N (default: the scene's)")
    f.set_defaults(func=_fill)
    r = sub.add_parser("run", help="run a scene's stages (fill -> cure -> cut -> test) with a progress bar per stage")
    r.add_argument("scene", help="scene document (.toml or .json)")
    r.add_argument("--out", help="write the job's HDF5 here (and an XDMF sidecar beside it)")
    r.add_argument("--json", help="write the stress-strain JSON here")
    r.add_argument("--plot", help="write the stress-strain plot here (.png or .svg)")
    r.add_argument("--device", default=None, help="cpu, cuda or cuda:N (default: the scene's)")
    r.set_defaults(func=_run)
    q = sub.add_parser("paper", help="the thesis experiment: GRF (several seeds) and CP bodies, cured, cut, tested")
    q.add_argument("--scale", default="small", help="small (2 CPU cores, minutes), thesis, large (GPU), or a factor")
    q.add_argument("--seeds", type=int, default=3, help="number of GRF seeds (0, 1, ...)")
    q.add_argument("--protocol", choices=("quasi_static", "thesis", "both"), default="quasi_static")
    q.add_argument("--device", default="auto")
    q.add_argument("--out", default="out/paper", help="folder for the results")
    q.add_argument("--jobs", type=int, default=None, help="processes (default: 2 on the CPU, 1 on CUDA)")
    q.add_argument("--json", help="also write the report here")
    q.set_defaults(func=_paper)
    v = sub.add_parser("serve", help="the REST job service (FastAPI + uvicorn) with its worker processes")
    v.add_argument("--host", default="127.0.0.1")
    v.add_argument("--port", type=int, default=8000)
    v.add_argument("--workers", type=int, default=None, help="worker processes (default $GRFSIM_WORKERS or 2)")
    v.add_argument("--data-dir", default=None, help="job store and results (default $GRFSIM_DATA_DIR or ./grfsim-data)")
    v.add_argument("--log-level", default="warning")
    v.set_defaults(func=_serve)
    args = p.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
