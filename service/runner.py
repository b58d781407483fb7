"""Run one job: the same function for the local worker processes and for Dask tasks.

It reads the job's scene from the store, runs ``grfsim.run`` with progress written back to
the store, writes the result files to a temporary folder and renames it into place, and
records how the job ended.  A failure is classified for the client: ``invalid_input``
(the scene asks for something impossible; the message names the field), ``unstable`` (the
run blew up; the message says what to change), ``collapse`` (the body collapsed under its
own attraction: the model has no equilibrium, whatever the step), ``internal`` (a bug: the message says so).
"""
from __future__ import annotations

import os
import shutil
import socket
import time
import traceback
from pathlib import Path

from .store import JobStore

RESULT = "result.h5"
STRESS_STRAIN = "stress_strain.json"
PLOTS = ("plot.png", "plot.svg")
FILL_PNG = "fill.png"


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def resolve_from_job(store: JobStore, spec: dict) -> dict:
    """fill.from_job -> fill.path of that job's result (it must have succeeded)."""
    fill = spec.get("fill") or {}
    if fill.get("method") == "body" and fill.get("from_job"):
        src = store.get(str(fill["from_job"]))
        path = store.job_dir(src["id"]) / RESULT if src else None
        if src is None or src["status"] != "succeeded" or not path.exists():
            from grfsim.errors import InputError
            raise InputError("fill.from_job", f"job {fill['from_job']!r} has no finished result to start from")
        spec = {**spec, "fill": {"method": "body", "path": str(path)}}
    return spec


def execute(data_dir: str, job: dict, limits: dict | None = None, device: str | None = None) -> str:
    """Run a claimed job to its end; returns the final status.  Never raises for the job's
    own failures (they are recorded); lets KeyboardInterrupt/SystemExit through."""
    from grfsim.errors import CollapseError, GrfsimError, InputError, InstabilityError

    store = JobStore(data_dir)
    job_id = job["id"]
    final = store.job_dir(job_id)
    tmp = final.parent / f".{job_id}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    last = {"t": 0.0, "cancel": False}

    def progress(stage, done, total):
        now = time.monotonic()
        if now - last["t"] > 0.25:  # a row write and a cancel check at most 4 times a second
            last["t"] = now
            store.progress(job_id, stage, _overall(stage, done, total, stages))
            last["cancel"] = store.cancel_requested(job_id)

    def stop():
        return last["cancel"]

    stages = []
    try:
        import grfsim
        from grfsim.pipeline import Cancelled

        spec = resolve_from_job(store, job["spec"])
        scene = grfsim.Scene.from_dict(spec)
        stages[:] = scene.stages
        _check_limits_at_run(scene, limits or {})
        store.progress(job_id, stages[0], 0.0)
        result = grfsim.run(scene, device=device, progress=progress, stop=stop)
        if limits and limits.get("max_particles") and result.body.n > limits["max_particles"]:
            raise InputError("fill", f"the fill made {result.body.n} particles, over the service's limit of "
                                     f"{limits['max_particles']} (max_particles)")
        tmp.mkdir(parents=True)
        result.write(tmp / RESULT)
        from grfsim.io import write_json
        write_json(tmp / STRESS_STRAIN, result.stress_strain())
        from grfsim.plots import plot_fill
        f = result.bodies["fill"]
        plot_fill(tmp / FILL_PNG, f.position, f.radius, result.fill, title=f"fill: {f.n} particles")
        for p in PLOTS:  # the stress-strain plot, or the fill's picture when there is no test
            if result.test is not None:
                result.plot(tmp / p)
            else:
                plot_fill(tmp / p, f.position, f.radius, result.fill, title=f"fill: {f.n} particles")
        shutil.rmtree(final, ignore_errors=True)
        os.replace(tmp, final)  # the folder appears whole or not at all
        store.finish(job_id, _summary(result))
        return "succeeded"
    except Cancelled:
        shutil.rmtree(tmp, ignore_errors=True)
        store.mark_canceled(job_id)
        return "canceled"
    except InstabilityError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        store.fail(job_id, "unstable", str(e))
        return "failed"
    except CollapseError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        store.fail(job_id, "collapse", str(e))
        return "failed"
    except (InputError, GrfsimError) as e:
        shutil.rmtree(tmp, ignore_errors=True)
        store.fail(job_id, "invalid_input", str(e))
        return "failed"
    except Exception as e:  # noqa: BLE001 - recorded for the client, with the traceback for us
        shutil.rmtree(tmp, ignore_errors=True)
        store.fail(job_id, "internal", f"internal error ({type(e).__name__}: {e}); this is a grfsim bug, "
                                       f"please report it with the job's scene.\n{traceback.format_exc(limit=5)}")
        return "failed"


def _overall(stage, done, total, stages) -> float:
    """Progress 0-1 over the job: equal shares per stage (fill, cure, test move; cut is instant)."""
    if stage not in stages:
        return 0.0
    k = stages.index(stage)
    frac = min(max(done / total, 0.0), 1.0) if total else 0.0
    return min(0.999, (k + frac) / len(stages))


def _check_limits_at_run(scene, limits: dict) -> None:
    from grfsim.errors import InputError

    cap = limits.get("max_steps")
    if cap and scene.cure is not None and scene.cure.max_steps > cap:
        raise InputError("cure.max_steps", f"{scene.cure.max_steps} is over the service's limit of {cap} (max_steps)")


def _summary(result) -> dict:
    s = {"n": result.body.n, "seconds": result.seconds, "device": result.device,
         "isotropic_deviation": result.isotropic_deviation}
    if result.cure:
        s["cure"] = {k: getattr(result.cure, k) for k in ("reason", "steps", "periods", "cured", "fragmented",
                                                           "warning")}
    if result.fill:
        s["fill"] = {"n": result.fill.n, "packing_fraction": result.fill.packing_fraction}
    if result.test:
        s["test"] = {k: getattr(result.test, k) for k in ("protocol", "steps", "kinetic_to_work_max",
                                                           "kinetic_to_elastic_max")}
    return s


# ---- the local worker process --------------------------------------------------------------------
def worker_loop(data_dir: str, limits: dict, device: str | None, poll: float = 0.2) -> None:
    """Claim and run jobs one at a time until killed."""
    store = JobStore(data_dir)
    me = worker_name()
    while True:
        job = store.claim(me)
        if job is None:
            time.sleep(poll)
            continue
        execute(data_dir, job, limits, device)


def dask_task(data_dir: str, job_id: str, limits: dict, device: str | None = None) -> str:
    """The Dask path: claim this job (if nobody has) and run it on the Dask worker."""
    store = JobStore(data_dir)
    job = store.claim_id(job_id, worker_name())
    if job is None:
        # each job is submitted once: running already means an earlier attempt's worker died
        cur = store.get(job_id)
        if cur is not None and cur["status"] == "running":
            store.fail(job_id, "worker_lost", "the Dask worker running this job died before it finished; "
                                              "submit it again")
        return "skipped"
    return execute(data_dir, job, limits, device)
