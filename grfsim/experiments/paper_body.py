"""One body of ``grfsim paper``: its job record (``body_job``), its run (fill, cure, cut, the
linear stage, then a test per protocol: ``run_body``), its files and its plain summary
(picklable, JSON-able); several bodies in worker processes (``map_jobs``)."""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import isotropy, quality, stages
from ..io import write_json
from ..pipeline import breakdown_row, run
from ..scene import Scene
from ..stages import Ticker


def body_job(doc, name, protocols, out, device, plot_fill=False, files=True):
    return {"scene": doc, "name": name, "protocols": list(protocols), "out": str(out), "device": device,
            "plot_fill": plot_fill, "files": files}


def map_jobs(fn, items, jobs):
    if jobs <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    import multiprocessing as mp
    with mp.get_context("spawn").Pool(jobs) as pool:
        return pool.map(fn, items, chunksize=1)


def run_body(job: dict) -> dict:
    """One body: fill, cure, cut once, then a test per protocol.  Writes its files; returns
    a plain summary (picklable, JSON-able)."""

    t0 = time.perf_counter()
    stage_log = body_log(job)
    base = run(Scene.from_dict(base_document(job["scene"])), device=job.get("device"), progress=stage_log)

    def test(scene, ticker):
        if stage_log is not None:
            ticker.progress = lambda d, t: stage_log(f"test ({scene.test.protocol})", d, t)
        return stages.compression_test(base.specimens, scene.test, integrator=scene.integrator, device=base.device,
                                       precision=scene.precision, settled=base.settled, ticker=ticker)

    try:
        return finish_body(job, base, test, t0)
    finally:
        if stage_log is not None:
            stage_log.close()


def body_log(job: dict):
    """The body's log lines (``grfsim.log``) when the command line asked for them: a spawned
    worker sets the command line's handlers up again (``job['log']``: configure's keywords)."""
    cfg = job.get("log")
    if not cfg:
        return None
    from ..log import LOGGER, StageLog, configure

    if not LOGGER.handlers:
        configure(**cfg)
    return StageLog(prefix=f"{job['name']}: ")


def base_document(doc: dict) -> dict:
    """A body's scene up to the linear stage (fill, cure, cut, settle, linear response)."""
    return {**{k: v for k, v in doc.items() if k != "test"}, "linear": {}}


def finish_body(job: dict, base, test, t0: float) -> dict:
    """A body's tests (``test(scene, ticker) -> CompressionResult`` for each protocol), files
    and summary, from its run up to the linear stage (``base``, a pipeline Result); the
    summary's ``breakdown``: the base's stage rows and each protocol's test's
    (``test_<protocol>``: the ticker's stepping, where the test ran on it)."""
    doc, protocols, out, name = job["scene"], job["protocols"], Path(job["out"]), job["name"]
    summary = {"name": name, "seed": doc["seed"], "n": base.body.n,
               "fill": _plain(base.fill.to_dict() if base.fill else None),
               "cure": _plain({k: v for k, v in base.cure.to_dict().items() if k != "history"}),
               "specimen_n": [s.n for s in base.specimens], "seconds": dict(base.seconds), "protocols": {},
               "device": base.device, "fabric_anisotropy_body": base.isotropy.body_fabric.anisotropy,
               "linear": _linear_summary(base.linear), "warnings": quality.warnings(base),
               "breakdown": {"stages": dict(base.breakdown.get("stages", {}))}}
    for p in protocols:
        scene = Scene.from_dict({**doc, "test": {**doc["test"], "protocol": p}})
        t = time.perf_counter()
        ticker = Ticker()
        result = test(scene, ticker)
        ticker.meter.close()
        if ticker.meter.particle_steps:  # (run together, the test's row is the ensemble's, already there)
            summary["breakdown"]["stages"][f"test_{p}"] = breakdown_row(time.perf_counter() - t,
                                                                        *ticker.meter.totals())
        iso = isotropy.report(result, base.body, base.specimens, target_strain=scene.test.strain)
        res = replace(base, scene=scene, test=result, isotropy=iso,
                      seconds={**base.seconds, "test": time.perf_counter() - t})
        res.warnings = quality.warnings(res)
        summary["warnings"] += [w for w in res.warnings if w not in summary["warnings"]]
        h5 = out / f"{name}_{p}.h5"
        if job.get("files", True):
            res.write(h5)
            write_json(out / f"{name}_{p}_stress_strain.json", res.stress_strain())
        summary["seconds"][f"test_{p}"] = res.seconds["test"]
        summary["protocols"][p] = _protocol_summary(result, iso, h5)
        if base.linear is not None and base.linear.specimens:  # each specimen's secant beside its linear stiffness
            summary["protocols"][p]["beside_linear"] = stages.beside_dynamic(base.linear, result, scene.test.strain)
    if job.get("plot_fill") and job.get("files", True) and base.fill is not None:
        from ..plots import plot_fill
        f = base.bodies["fill"]
        plot_fill(out / f"{name}_fill.png", f.position, f.radius, base.fill, title=f"{name}: {f.n} particles")
    summary["seconds"]["total"] = time.perf_counter() - t0
    write_json(out / f"{name}_summary.json", summary)  # each body as it ends: a long run's part survives
    return summary


def _linear_summary(lin) -> dict:
    """The body's linear response: each specimen's stiffness, the linear isotropic deviation,
    the tensor's C, isotropy index and E by direction."""
    d = lin.to_dict()
    t = d["tensor"]
    return {"stiffness": d["stiffness"], "isotropic_deviation": d["isotropic_deviation"],
            "mean": float(np.mean(list(d["isotropic_deviation"].values()))),
            "tensor": {k: t[k] for k in ("C", "isotropy_index", "distance_to_isotropic", "bulk", "shear", "E_mean",
                                         "E_min", "E_max", "nu_mean", "angles", "E", "stress", "soft_spot")}}


def _protocol_summary(test, iso, h5) -> dict:
    rep = iso.to_dict()
    return {"isotropic_deviation": rep["isotropic_deviation"], "windows": rep["windows"],
            "wall_strain": rep["wall_strain"], "mean": rep["mean_isotropic_deviation"],
            "load_fraction": rep["particle_strain"]["load_fraction"], "low_load": rep["particle_strain"]["low_load"],
            "kinetic_to_work_max": test.kinetic_to_work_max, "kinetic_to_work_final": test.kinetic_to_work_final,
            "kinetic_to_elastic_max": test.kinetic_to_elastic_max, "steps": test.steps,
            "dt_limited_by": test.dt_limited_by, "particle_steps_per_s": test.particle_steps_per_s,
            "result": str(h5), "curves": [{"strain": np.asarray(c.strain).tolist(),
                                           "stress": np.asarray(c.stress).tolist(), "angle": c.angle}
                                          for c in test.specimens]}


def _plain(d):
    if d is None:
        return None
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()
            if not isinstance(v, (list, dict)) or k in ("units",)}
