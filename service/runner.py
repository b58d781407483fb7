"""Run one job: the same function for the local worker processes and for Dask tasks.

It reads the job's scene from the store, runs ``grfsim.run`` with progress written back to
the store, writes the result files to a temporary folder and renames it into place, and
records how the job ended (``grfsim.client.ErrorType``): ``invalid_input`` (the scene asks for
something impossible; the message names the field), ``limit`` (the run outgrew a work
limit), ``timeout`` (past GRFSIM_MAX_JOB_SECONDS), ``unstable`` (the run blew up; the message
says what to change), ``collapse`` (the body collapsed under its own attraction: the model
has no equilibrium, whatever the step), ``internal`` (a bug: the message says so).

``stop()``, polled at every progress report, says whether to cancel (the client asked) and
raises ``TimeLimitError`` once the job's wall time is spent; the pool's supervisor kills a
worker whose job outlives either by a grace period.  A worker process dies with the service
that started it (``die_with``).
"""
from __future__ import annotations

import os
import shutil
import signal
import socket
import sys
import threading
import time
import traceback

from grfsim.client import SUCCEEDED, ErrorType, JobStatus
from grfsim.limits import Limits

from .store import JobStore

RESULT = "result.h5"
STRESS_STRAIN = "stress_strain.json"
PLOTS = ("plot.png", "plot.svg")
FILL_PNG = "fill.png"
# a job whose worker dies this many times at the same checkpoint fails (it likely kills any worker)
MAX_LOSSES_AT_CHECKPOINT = 3


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def resolve_from_job(store: JobStore, job: dict) -> dict:
    """fill.from_job -> fill.path of that job's result (it must be the same client's and
    have succeeded)."""
    spec = job["spec"]
    fill = spec.get("fill") or {}
    if fill.get("method") == "body" and fill.get("from_job"):
        src = store.get(str(fill["from_job"]), job.get("client"))
        path = store.job_dir(src["id"]) / RESULT if src else None
        if src is None or src["status"] not in SUCCEEDED or not path.exists():
            from grfsim.errors import InputError
            raise InputError("fill.from_job", f"job {fill['from_job']!r} has no finished result to start from")
        spec = {**spec, "fill": {"method": "body", "path": str(path)}}
    return spec


def run_job(scene, *, device, progress, stop, limits: Limits | None, files=None):
    """The one call of ``grfsim.run``, with the job's limits (the stages refuse step, trial,
    particle counts and wall time over them as they go) and its run folder."""
    import grfsim

    return grfsim.run(scene, device=device, progress=progress, stop=stop, limits=limits, files=files)


def run_files(store: JobStore, job_id: str, scene):
    """The job's run folder: its stages' checkpoints (every ``output.checkpoint_every``
    steps or ``checkpoint_every_seconds``, and at each stage's end), resumed from where a dead worker left them; the service
    keeps no trajectory (nothing serves it).  docs/trajectories.md."""
    from grfsim.runfiles import RunFiles
    from grfsim.scene import Output

    import logging

    out = scene.output or Output()
    files = RunFiles(store.run_dir(job_id), Output(checkpoint_every=out.checkpoint_every,
                                                   checkpoint_every_seconds=out.checkpoint_every_seconds), resume=True)
    files.on_resume = lambda key, step: logging.getLogger("grfsim.service").info(
        "job %s: %s resumed at step %d from its checkpoint", job_id, key, step)
    return files


def checkpoint_mark(store: JobStore, job_id: str) -> list | None:
    """Where the job's checkpoints stand: [[stage key, steps done], ...], None without any."""
    from grfsim.runfiles import read_checkpoint

    found = []
    for p in sorted((store.run_dir(job_id) / "checkpoints").glob("*.h5")):
        try:
            found.append([p.stem, read_checkpoint(p)[2]["done"]])
        except Exception:  # noqa: BLE001 - a damaged file is no checkpoint
            continue
    return found or None


def resume_or_fail(store: JobStore, job_id: str):
    """``lose_workers``'s retry: True (queue the job again, to resume) while it has a
    checkpoint and has not died MAX_LOSSES_AT_CHECKPOINT times at the same one; then the
    message it fails with; False without a checkpoint (it fails ``worker_lost``)."""
    import json

    mark = checkpoint_mark(store, job_id)
    if mark is None:
        return False
    ledger = store.run_dir(job_id) / "losses.json"
    seen = json.loads(ledger.read_text()) if ledger.exists() else {"mark": None, "losses": 0}
    losses = seen["losses"] + 1 if seen["mark"] == mark else 1
    ledger.write_text(json.dumps({"mark": mark, "losses": losses}))
    if losses >= MAX_LOSSES_AT_CHECKPOINT:
        where = ", ".join(f"{k} at step {d}" for k, d in mark)
        return (f"the worker running this job died {losses} times resuming from the same checkpoint ({where}): "
                "the job likely kills its worker (out of memory?); make it smaller or submit it again")
    return True


def execute(data_dir: str, job: dict, limits: Limits | None = None, device: str | None = None) -> str:
    """Run a claimed job to its end; returns the final status.  Never raises for the job's
    own failures (they are recorded); lets KeyboardInterrupt/SystemExit through."""
    from grfsim.errors import (CollapseError, GrfsimError, InputError, InstabilityError, LimitError,
                               TimeLimitError)
    from grfsim.pipeline import Cancelled

    store = JobStore(data_dir)
    job_id = job["id"]
    final = store.job_dir(job_id)
    tmp = final.parent / f".{job_id}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    t0 = time.monotonic()
    max_s = limits.max_seconds if limits is not None else None
    last = {"t": 0.0, "cancel": False, "p": 0.0}
    stages: list[str] = []

    def progress(stage, done, total, force=False):
        now = time.monotonic()
        if force or now - last["t"] > 0.25:  # a row write and a cancel check at most 4 times a second
            last["t"] = now
            last["p"] = max(last["p"], overall(stage, done, total, stages))  # never backwards
            store.progress(job_id, stage, last["p"])
            last["cancel"] = store.cancel_requested(job_id)

    def stop():
        if max_s is not None and time.monotonic() - t0 > max_s:
            raise TimeLimitError(time.monotonic() - t0, max_s)
        return last["cancel"]

    def fail(kind, message):
        shutil.rmtree(tmp, ignore_errors=True)
        store.fail(job_id, kind, message)
        return JobStatus.FAILED.value

    try:
        import grfsim

        scene = grfsim.Scene.from_dict(resolve_from_job(store, job))
        stages[:] = plan(scene)
        store.progress(job_id, stages[0][0], 0.0)
        result = run_job(scene, device=device, progress=progress, stop=stop, limits=limits,
                         files=run_files(store, job_id, scene))
        if limits is not None and limits.max_particles and result.body.n > limits.max_particles:
            raise LimitError("fill", f"the fill made {result.body.n} particles, over the limit of "
                                     f"{limits.max_particles} (max_particles, GRFSIM_MAX_PARTICLES)",
                             result.body.n, limits.max_particles)
        stop()
        _write(tmp, result, lambda done, total: progress("write", done, total, force=True))
        shutil.rmtree(final, ignore_errors=True)
        os.replace(tmp, final)  # the folder appears whole or not at all
        ended = store.finish(job_id, job_summary(result), warned=bool(result.warnings))
        if ended not in SUCCEEDED:  # canceled as it finished, or lost meanwhile: no files
            shutil.rmtree(final, ignore_errors=True)
        return (ended or JobStatus.FAILED).value
    except Cancelled:
        shutil.rmtree(tmp, ignore_errors=True)
        store.mark_canceled(job_id)
        return JobStatus.CANCELED.value
    except TimeLimitError as e:
        return fail(ErrorType.TIMEOUT, str(e))
    except LimitError as e:
        return fail(ErrorType.LIMIT, str(e))
    except MemoryError:
        return fail(ErrorType.LIMIT, "the job ran out of memory: make it smaller (fewer particles, samples or "
                                     "specimens)")
    except InstabilityError as e:
        return fail(ErrorType.UNSTABLE, str(e))
    except CollapseError as e:
        return fail(ErrorType.COLLAPSE, str(e))
    except (InputError, GrfsimError) as e:
        return fail(ErrorType.INVALID_INPUT, str(e))
    except Exception as e:  # noqa: BLE001 - recorded for the client, with the traceback for us
        return fail(ErrorType.INTERNAL, f"internal error ({type(e).__name__}: {e}); this is a grfsim bug, please "
                                        f"report it with the job's scene.\n{traceback.format_exc(limit=5)}")


def _write(tmp, result, tick=lambda done, total: None) -> None:
    """The job's files; ``tick(done, total)`` after each (the plots take seconds)."""
    from grfsim.io import write_json
    from grfsim.plots import plot_fill

    tmp.mkdir(parents=True)
    f = result.bodies["fill"]
    steps = [lambda: result.write(tmp / RESULT), lambda: write_json(tmp / STRESS_STRAIN, result.stress_strain()),
             lambda: plot_fill(tmp / FILL_PNG, f.position, f.radius, result.fill, title=f"fill: {f.n} particles")]
    for p in PLOTS:  # the stress-strain plot, or the fill's picture when there is no test
        if result.test is not None:
            steps.append(lambda p=p: result.plot(tmp / p))
        else:
            steps.append(lambda p=p: plot_fill(tmp / p, f.position, f.radius, result.fill,
                                               title=f"fill: {f.n} particles"))
    tick(0, len(steps))
    for i, step in enumerate(steps):
        step()
        tick(i + 1, len(steps))


WRITE_WEIGHT = 0.5  # the files and plots after the last step (seconds, for a large body)


def plan(scene) -> list[tuple[str, float]]:
    """The phases a job reports progress in, in order, with their shares of the job (each
    stage's ``Stage.phases``: the cure and the test take most of the work; the linear stage
    and a settling test report 'settle'), then 'write'."""
    from grfsim.stages import STAGES

    out = {}
    for stage in STAGES:
        if stage.asked(scene):
            for name, weight in stage.phases(scene):
                out.setdefault(name, weight)
    return list(out.items()) + [("write", WRITE_WEIGHT)]


def phases(scene) -> list[str]:
    """The names of ``plan(scene)``."""
    return [name for name, _ in plan(scene)]


def overall(stage, done, total, plan) -> float:
    """Progress 0-1 over the job: the phases before ``stage`` in ``plan`` done, and its share
    by done/total; 0.999 at most until the job is finished.  ``plan``: ``plan(scene)``'s
    (name, weight) pairs, or names (each of weight 1).  A phase outside the plan gives 0 (the
    caller keeps the largest value so far, so progress never runs back)."""
    names = [p if isinstance(p, str) else p[0] for p in plan]
    if stage not in names:
        return 0.0
    k = names.index(stage)
    try:
        frac = min(max(done / total, 0.0), 1.0) if total else 0.0
    except (TypeError, ZeroDivisionError, OverflowError):
        frac = 0.0
    w = [1.0 if isinstance(p, str) else p[1] for p in plan]
    return min(0.999, (sum(w[:k]) + frac * w[k]) / sum(w))


def job_summary(result) -> dict:
    """The job's summary: its size, seconds and deltas, and each stage's headline figures
    (``Stage.summary``; the whole of each is in the result files)."""
    from grfsim.stages import STAGES

    s = {"n": result.body.n, "seconds": result.seconds, "breakdown": result.breakdown, "device": result.device,
         "isotropic_deviation": result.isotropic_deviation, "warnings": list(result.warnings)}
    for stage in STAGES:
        if stage.summary is not None and stage.ran(result):
            figures = stage.summary(result)
            if figures is not None:
                s[stage.name] = figures
    return s


# ---- the local worker process --------------------------------------------------------------------
def die_with(parent: int) -> None:
    """End this process when ``parent`` (the service) dies: the kernel's parent-death signal
    (Linux), and a thread that checks the parent twice a second (anywhere), so that a killed
    service leaves no worker that could claim a job."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # it died before the signal was armed
        os._exit(1)

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="grfsim-parent-watch", daemon=True).start()


def worker_loop(data_dir: str, limits: Limits | None, device: str | None, parent: int | None = None,
                poll: float = 0.2) -> None:
    """Claim and run jobs one at a time until killed (or the service dies)."""
    if parent is not None:
        die_with(parent)
    from .logs import setup

    setup()  # a spawned process: its own handler
    store = JobStore(data_dir)
    me = worker_name()
    while True:
        if parent is not None and os.getppid() != parent:
            os._exit(1)
        job = store.claim(me)
        if job is None:
            time.sleep(poll)
            continue
        execute(data_dir, job, limits, device)


def dask_task(data_dir: str, job_id: str, limits: Limits | None, device: str | None = None) -> str:
    """The Dask path: claim this job (if nobody has) and run it on the Dask worker."""
    from .logs import setup

    setup()
    store = JobStore(data_dir)
    job = store.claim_id(job_id, worker_name())
    if job is None:
        # each job is submitted once: running already means an earlier attempt's worker died
        cur = store.get(job_id, any_client=True)
        if cur is not None and cur["status"] == JobStatus.RUNNING:
            store.fail(job_id, ErrorType.WORKER_LOST, "the Dask worker running this job died before it finished; "
                                                      "submit it again")
        return "skipped"
    return execute(data_dir, job, limits, device)
