"""The ``grfsim`` command line."""
from __future__ import annotations

import argparse
import sys
import time

from .version import __version__


def _relax(args) -> int:
    from .errors import GrfsimError
    from .io import write_json
    from .progress import progress_bar
    from .engine import Simulation
    from .synthetic import dense_random_body

    from .cli_checks import check_file

    try:
        check_file("--json", args.json)
    except GrfsimError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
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
    from .cli_checks import check_file, check_plot
    from .errors import GrfsimError
    from .io import write_json
    from .plots import plot_fill
    from .progress import progress_bar
    from .quality import fill_warning
    from .results import write_fill_result
    from .scene import Scene
    from .stages import fill
    from .device import resolve_device

    try:
        stage_log = _logging(args)
        check_file("--out", args.out)
        check_file("--json", args.json)
        check_plot("--plot", args.plot)
        scene = Scene.from_file(args.spec)
        if scene.fill.method == "body":
            raise GrfsimError("fill.method: 'body' starts from an earlier result; there is nothing to fill")
        _check_limits(scene.model_copy(update={"cure": None, "cut": None, "test": None}), args)
        device = resolve_device(args.device or scene.device)
        with progress_bar(getattr(scene.fill, "max_rejections", 0), "fill", enabled=_bars(args)) as bar:
            def update(done, tot):
                bar(done, tot)
                if stage_log is not None:
                    stage_log("fill", done, tot)
            f, body = fill(scene, device=device, progress=update)
        if stage_log is not None:
            stage_log.close()
    except GrfsimError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    s = f.stats
    print(f"{scene.fill.method} fill on {device}: n = {f.n}, packing fraction {s.packing_fraction:.4f}"
          + (f", r_n/r1 = {s.rn_over_r1:.4f}, {s.trials} trials ({s.rejections} rejections) in "
             f"{s.seconds:.3f} s = {s.trials_per_s:.3g} trials/s" if s.trials is not None else ""))
    if s.distribution:
        d = s.distribution
        q = "; ".join(f"{law} " + ", ".join(f"{k} {v['achieved']:.4g} (target {v['target']:.4g})"
                                            for k, v in d["quantiles"][law].items()) for law in ("number", "volume"))
        print(f"size distribution: {d['placed']} of {d['sequence']} placed, Kolmogorov distance "
              f"{d['ks_number']:.3g}, packing fraction {d['packing_fraction']:.4f} (the sequence's "
              f"{d['target_packing_fraction']:.4f}) at O_max {scene.fill.o_max:g}; {q}")
    warnings = [w for w in (fill_warning(s),) if w]
    if args.out:
        write_fill_result(args.out, body, s, f.rejections_before, scene.to_dict(), scene.seed, device, warnings)
        print(f"wrote {args.out}")
    if args.plot:
        plot_fill(args.plot, f.position, f.radius, s, title=f"{scene.fill.method}: {f.n} particles",
                  distribution=scene.fill.distribution() if scene.fill.method == "grf" else None)
        print(f"wrote {args.plot}")
    if args.json:
        write_json(args.json, {"command": "fill", "device": device, "stats": s.to_dict(), "warnings": warnings})
        print(f"wrote {args.json}")
    return _warned(warnings, args)


def _logging(args, on_terminal: bool = False):
    """The log lines' handlers (``grfsim.log``) for this command; a StageLog when any writes.
    ``on_terminal``: a command that draws no bars logs on a terminal too."""
    from .cli_checks import check_file
    from .log import StageLog, configure

    check_file("--log", args.log)
    return StageLog() if configure(quiet=args.quiet, log_file=args.log, on_terminal=on_terminal) else None


def _bars(args) -> bool:
    """Progress bars: on a terminal's stderr, unless --quiet."""
    return not args.quiet and sys.stderr.isatty()


def _warned(warnings: list[str], args) -> int:
    """Print the quality gates' warnings on stderr; exit 3 (the results are written) unless
    --accept-warnings."""
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    if warnings and not args.accept_warnings:
        print(f"grfsim: {len(warnings)} warning{'s' if len(warnings) > 1 else ''}: the results are written, but "
              "they are not what the stages promise; exit status 3 (pass --accept-warnings to exit 0)",
              file=sys.stderr)
        return 3
    return 0


def _stage_bars(enabled: bool):
    """A progress bar per stage (on a terminal), as run()'s progress callback."""
    from tqdm import tqdm

    state = {"stage": None, "bar": None}
    if not enabled:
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


def _limits(args):
    """The work limits of this command: GRFSIM_MAX_* over the defaults, none with --no-limits."""
    from .errors import InputError
    from .limits import Limits

    try:
        return None if args.no_limits else Limits.from_env()
    except ValueError as e:
        raise InputError("environment", str(e)) from None


def _check_limits(scene, args, body=None):
    """The work estimate against the limits (LimitError, exit 2, when over one)."""
    from .errors import LimitError
    from .estimate import check

    try:
        check(scene, _limits(args), body=body)
    except LimitError as e:
        raise LimitError(e.field, f"{e.message}; pass --no-limits to run it anyway", e.estimate, e.limit) from None


def _run_job(scene, args, body, progress):
    """The one call of pipeline.run, with this command's limits (and run folder)."""
    from .pipeline import run

    return run(scene, device=args.device, body=body, progress=progress, limits=_limits(args),
               files=getattr(args, "files", None))


def _scene_and_folder(args):
    """The scene, and the run folder (``grfsim.runfiles.RunFiles``) of --run-dir or
    --resume, or None: a resumed run's scene is the one its folder holds; a fresh run's
    is copied there.  SIGTERM then checkpoints at the next sample and stops."""
    import signal
    from pathlib import Path

    from .cli_checks import check_folder
    from .errors import InputError
    from .io import write_json
    from .runfiles import RunFiles
    from .scene import Scene

    if args.resume and args.run_dir:
        raise InputError("--resume", "give --resume DIR or --run-dir DIR, not both")
    folder = args.resume or args.run_dir
    if args.resume:
        saved = Path(args.resume) / "scene.json"
        if not saved.is_file():
            raise InputError("--resume", f"{args.resume} holds no run (no scene.json)")
        scene = Scene.from_file(saved)
        if args.scene is not None and Scene.from_file(args.scene) != scene:
            raise InputError("--resume", f"the scene differs from the one the run in {args.resume} started with")
    elif args.scene is None:
        raise InputError("scene", "give a scene document (or --resume DIR)")
    else:
        scene = Scene.from_file(args.scene)
    if folder is None:
        if scene.output is not None:
            raise InputError("output", "the scene's [output] writes trajectories and checkpoints to a run folder: "
                                       "give --run-dir DIR")
        return scene, None
    check_folder("--resume" if args.resume else "--run-dir", folder)
    if not args.resume:
        write_json(Path(folder) / "scene.json", scene.to_dict())
    files = RunFiles(folder, scene.output, resume=bool(args.resume))
    files.on_resume = lambda key, step: print(f"{key}: resumed at step {step} from {folder}", file=sys.stderr)

    def stop(signum, frame):
        files.terminate = True

    signal.signal(signal.SIGTERM, stop)
    return scene, files


def _run(args) -> int:
    from .cli_checks import check_body_path, check_file, check_plot, cut_fits_region
    from .errors import GrfsimError, InputError
    from .io import write_json
    from .log import both
    from .runfiles import Stopped

    try:
        stage_log = _logging(args)
        check_file("--out", args.out)
        if args.out:
            check_file("--out", args.out + ".xdmf")
        check_file("--json", args.json)
        check_plot("--plot", args.plot)
        scene, args.files = _scene_and_folder(args)
        if args.plot and scene.test is None:
            raise InputError("--plot", "needs a test stage (the stress-strain curves it draws)")
        cut_fits_region(scene)
        body = None
        if scene.fill.method == "body" and scene.fill.path is not None:
            from .h5body import load_body

            check_body_path(scene)
            body = load_body(scene.fill.path)
        _check_limits(scene, args, body=body)
        update, close = _stage_bars(_bars(args))
        try:
            res = _run_job(scene, args, body, both(update, stage_log))
        finally:
            close()
            if stage_log is not None:
                stage_log.close()
    except Stopped as e:
        print(str(e), file=sys.stderr)
        return 143
    except GrfsimError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except MemoryError:
        print("error: out of memory: the job is larger than this machine holds", file=sys.stderr)
        return 1
    _print_run(scene, res)
    if args.out:
        res.write(args.out)
        print(f"wrote {args.out} and {args.out}.xdmf")
    if args.json:
        write_json(args.json, res.stress_strain())
        print(f"wrote {args.json}")
    if args.plot:
        res.plot(args.plot)
        print(f"wrote {args.plot}")
    return _warned(res.warnings, args)


def _print_run(scene, res) -> None:
    """What a run did, stage by stage, and its isotropy (stdout)."""
    print(f"grfsim {__version__}: stages {' -> '.join(scene.stages)} on {res.device}: body of {res.body.n} particles")
    from .stages import BY_NAME

    rows = res.breakdown.get("stages", {})
    for st, sec in res.seconds.items():
        stage = BY_NAME.get(st)
        extra = stage.line(res) if stage is not None and stage.line is not None and stage.ran(res) else ""
        print(f"  {st:>8}: {sec:8.2f} s" + (f"  {extra}" if extra else "") + _stepping(rows.get(st)))
    if "total" in res.breakdown:
        print(f"  {'total':>8}: {res.breakdown['total']['seconds']:8.2f} s" + _stepping(res.breakdown["total"]))
    if res.isotropy and res.isotropy.isotropic_deviation:
        print("isotropic deviation (%): " + ", ".join(f"{k} deg {v:.2f}" for k, v in
                                                     res.isotropy.isotropic_deviation.items()))
    if res.isotropy:
        print(f"fabric anisotropy: body {res.isotropy.body_fabric.anisotropy:.4f} (contacts), "
              f"{res.isotropy.body_fabric.bond_anisotropy:.4f} (bonds)")
    if res.linear is not None:
        lin = res.linear
        if lin.specimens:
            print("linear stiffness: " + ", ".join(f"{k} deg {v:.5g}" for k, v in lin.stiffness.items())
                  + "; linear isotropic deviation (%): "
                  + ", ".join(f"{k} deg {v:.2f}" for k, v in lin.isotropic_deviation.items()))
        if lin.tensor is not None:
            t = lin.tensor
            print(f"elastic tensor: E {float(min(t.E)):.5g}-{float(max(t.E)):.5g}, isotropy index "
                  f"{t.isotropy_index:.4f}")


def _stepping(row: dict | None) -> str:
    """A stage breakdown row's stepping (docs/results.md), or nothing for a stage without steps."""
    if not row or not row.get("particle_steps"):
        return ""
    plain = row.get("plain_rate")
    share = f", {row['fraction']:.0%} of the plain step rate {plain:.3g}/s" if plain else ""
    return f"  [{row['particle_steps']:.3g} particle-steps at {row['rate']:.3g}/s{share}]"


def _paper(args) -> int:
    from .cli_checks import check_file, check_folder
    from .errors import GrfsimError
    from .io import write_json
    from .experiments.paper import paper

    protocols = {"both": ["quasi_static", "thesis"], "none": []}.get(args.protocol, [args.protocol])
    try:
        check_folder("--out", args.out)
        check_file("--json", args.json)
        logs = _logging(args, on_terminal=True) is not None  # paper draws no bars: its log lines show progress
        rep = paper(scale=args.scale, seeds=list(range(args.seeds)), protocols=protocols, device=args.device,
                    out=args.out, jobs=args.jobs, periodic=args.periodic, together=args.together,
                    log_stages={"quiet": args.quiet, "log_file": args.log, "on_terminal": True} if logs else None)
    except GrfsimError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}/ (paper.json, stress_strain_*.png/svg, one HDF5 + XDMF + JSON per body and protocol)")
    if args.json:
        write_json(args.json, rep)
        print(f"wrote {args.json}")
    return _warned(rep.get("warnings", []), args)


NO_LIMITS = ("run even when the work estimate is over a limit (GRFSIM_MAX_PARTICLES, _STEPS, _TRIALS, _BYTES, "
             "_OUTPUT_BYTES; see the README)")


def _plugins(sub) -> None:
    """Commands other installed packages add (entry points 'grfsim.commands': a function
    that adds a subparser), e.g. ``serve`` from the job service."""
    from importlib.metadata import entry_points

    for ep in entry_points(group="grfsim.commands"):
        try:
            ep.load()(sub)
        except ImportError:  # its package's own dependencies are missing: the command is not offered
            continue


def _run_flags(p) -> None:
    """The flags of the commands that run stages: log lines, quiet, the quality gates' exit."""
    p.add_argument("--log", metavar="FILE", help="also append the log lines (a line per stage and about every "
                                                 "10 s of work) to FILE")
    p.add_argument("--quiet", action="store_true", help="no progress bars or log lines on stderr (errors and "
                                                         "warnings still)")
    p.add_argument("--accept-warnings", action="store_true",
                   help="exit 0 when the results carry warnings (a body not at rest, a test not quasi-static, a "
                        "fill that missed its size distribution); without it such a run exits 3")


def _warmup(args) -> int:
    from .warmup import warmup

    warmup(args.device)
    return 0


def main(argv=None) -> int:
    from .cli_checks import positive_int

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
    f.add_argument("--no-limits", action="store_true", help=NO_LIMITS)
    _run_flags(f)
    f.set_defaults(func=_fill)
    r = sub.add_parser("run", help="run a scene's stages (fill -> cure -> cut -> [linear] -> test) with a "
                                       "progress bar per stage")
    r.add_argument("scene", nargs="?", help="scene document (.toml or .json)")
    r.add_argument("--out", help="write the job's HDF5 here (and an XDMF sidecar beside it)")
    r.add_argument("--run-dir", metavar="DIR", help="write the stages' trajectories ([output]) and checkpoints "
                                                    "here (docs/trajectories.md)")
    r.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its stages' last checkpoints")
    r.add_argument("--json", help="write the stress-strain JSON here")
    r.add_argument("--plot", help="write the stress-strain plot here (.png or .svg)")
    r.add_argument("--device", default=None, help="cpu, cuda or cuda:N (default: the scene's)")
    r.add_argument("--no-limits", action="store_true", help=NO_LIMITS)
    _run_flags(r)
    r.set_defaults(func=_run)
    q = sub.add_parser("paper", help="the thesis experiment: GRF (several seeds) and CP bodies, cured, cut, tested")
    q.add_argument("--scale", default="small", help="small (2 CPU cores, minutes), thesis, large (GPU), or a factor")
    q.add_argument("--seeds", type=positive_int, default=3, help="number of GRF seeds (0, 1, ...), at least 1")
    q.add_argument("--protocol", choices=("quasi_static", "thesis", "both", "none"), default="quasi_static",
                   help="the dynamic test's protocol; none: the linear response only")
    q.add_argument("--device", default="auto")
    q.add_argument("--out", default="out/paper", help="folder for the results")
    q.add_argument("--jobs", type=positive_int, default=None, help="processes (default: 2 on the CPU, 1 on CUDA)")
    q.add_argument("--json", help="also write the report here")
    q.add_argument("--together", action=argparse.BooleanOptionalAction, default=None,
                   help="run the bodies' cure, settle and tests side by side in one simulation each "
                        "(default: on CUDA; --no-together: one body after another)")
    q.add_argument("--periodic", action="store_true",
                   help="also the same GRF and CP bodies as periodic cells, beside the finite ones")
    _run_flags(q)
    q.set_defaults(func=_paper)
    w = sub.add_parser("warmup", help="compile the common jobs' kernels into Warp's cache, so a first run is no "
                                      "compile (grfsim.warmup)")
    w.add_argument("--device", default="auto")
    w.set_defaults(func=_warmup)
    _plugins(sub)
    args = p.parse_args(argv)
    from .log import reset

    try:
        return args.func(args)
    finally:
        reset()  # the command's log handlers end with it (a caller's logging is left as it was)


if __name__ == "__main__":
    sys.exit(main())
