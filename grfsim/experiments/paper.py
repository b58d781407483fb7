"""``grfsim paper``: the thesis experiment, end to end, as a claim to test.

A GRF body and a close-pack (CP) body of the same particle count, the same material and
the same protocol, are cured, cut at 0/30/60/90 degrees and compressed to 4%; the isotropic
deviation of each specimen is printed beside the thesis's values (SPEC section 6).  GRF runs
over several seeds (mean and spread); each delta is also given over strain windows, and
CP's pairs (0 with 60, 30 with 90) that the hexagonal packing's symmetry predicts.

Scales keep the thesis's fill statistics: a scale factor s multiplies the particle count
(region area and M by s, alpha -> alpha**(1/s), so r_n/r1 is the thesis's ~0.7):
small s = 0.2 (~930 particles, 2 CPU cores in minutes), thesis s = 1 (~4,660 particles in
a disk of radius 58 r1, specimens 150:300 of a 430 diameter as in the thesis), large s = 215
(~1e6 particles, for a GPU).  A number is accepted for any other s.
"""
from __future__ import annotations

import math
import os
import time
from pathlib import Path

from .. import material, stages
from ..device import resolve_device
from ..errors import InputError
from ..io import write_json
from .paper_body import body_job, map_jobs, run_body
from .paper_periodic import format_comparison, paper_periodic
from .paper_report import ANGLES, breakdown, format_report, summarise
from .paper_together import run_together
from ..scene import Scene

SCALES = {"small": 0.2, "thesis": 1.0, "large": 215.0}
# the thesis's fill (its figure 3 parameters) and material (text: kC = 3 kT = 20 pi r1^2)
R_THESIS, ALPHA, O_MAX, M_THESIS = 58.0, 0.999925, 0.285, 100_000


def scale_factor(scale: str | float) -> float:
    if isinstance(scale, str) and scale in SCALES:
        return SCALES[scale]
    try:
        s = float(scale)
    except ValueError:
        raise InputError("scale", f"{scale!r}: use small, thesis, large or a positive number") from None
    if not (0.01 <= s <= 1e5):
        raise InputError("scale", f"{s}: must be between 0.01 and 1e5")
    return s


def scenes(scale: str | float = "small", seeds=(0, 1, 2), protocol: str = "quasi_static",
           device: str = "auto") -> dict:
    """The scene documents of the experiment: {'grf': [one per seed], 'cp': scene} (dicts;
    the CP count is filled in from the first GRF body)."""
    s = scale_factor(scale)
    R = R_THESIS * math.sqrt(s)
    width = 2 * R * 150.0 / 430.0
    common = {"dimension": 2, "device": device, "precision": "float32",
              "material": {"density": material.DENSITY, "k_c": material.THESIS_K_C, "k_t": material.THESIS_K_T,
                           "c_c": material.DAMPING, "c_t": material.DAMPING, "beta": material.BETA,
                           "attraction_ratio": material.ATTRACTION_RATIO},
              # steps to cure grow with the body (13,800 at s = 1, 40,800-48,200 at s = 10, over
              # 200,000 at s = 100: bench/RESULTS.md): the limit grows faster, s^0.75
              "cure": {"max_steps": int(max(200_000, 60_000 * s ** 0.75))},
              "cut": {"angles": ANGLES, "width": width, "height": 2 * width},
              "test": {"strain": 0.04, "samples": 1375, "protocol": protocol}}
    region = {"shape": "disk", "center": [0.0, 0.0], "radius": R}
    grf = [{**common, "seed": int(seed), "fill": {"method": "grf", "region": region, "r1": 1.0,
                                                  "alpha": ALPHA ** (1.0 / s), "o_max": O_MAX,
                                                  "max_rejections": int(round(M_THESIS * s))}}
           for seed in seeds]
    cp = {**common, "seed": 0, "fill": {"method": "close_pack", "region": region, "count": None}}
    return {"grf": grf, "cp": cp, "scale": s}


def paper(scale: str | float = "small", seeds=(0, 1, 2), protocols=("quasi_static",), device: str = "auto",
          out: str | Path = "out/paper", jobs: int | None = None, log=print, files: bool = True,
          periodic: bool = False, together: bool | None = None, log_stages: dict | None = None) -> dict:
    """Run the experiment; write every job's HDF5/JSON, the plots and ``paper.json``
    into ``out``; return the report (the ``grfsim paper --json`` document).
    ``files=False`` writes only ``paper.json`` (benchmarks; no h5py or matplotlib needed).
    ``periodic``: also the same bodies as periodic cells (``grfsim.paper_periodic``), in the
    report's ``periodic`` block beside the finite ones.
    ``together``: the bodies' cure, settle and tests each in one simulation
    (``grfsim.paper_together``; default on CUDA, where small bodies are bound by launches);
    otherwise one body after another, or ``jobs`` processes.
    ``log_stages``: log each body's stages (``grfsim.log.configure``'s keywords, for the
    worker processes too)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    device = resolve_device(device)
    docs = scenes(scale, seeds, protocols[0] if protocols else "quasi_static", device)
    t0 = time.perf_counter()
    first = body_job(docs["grf"][0], f"grf_seed{seeds[0]}", protocols, out, device, plot_fill=True, files=files)
    jobs = jobs or (min(os.cpu_count() or 1, 2) if device == "cpu" else 1)
    # the CP body needs the first GRF body's count: fill it (fast) before the pool starts

    f0, _ = stages.fill(Scene.from_dict({k: v for k, v in docs["grf"][0].items() if k not in ("cure", "cut", "test")}),
                     device=device)
    cp_doc = {**docs["cp"], "fill": {**docs["cp"]["fill"], "count": f0.n}}
    todo = [first] + [body_job(d, f"grf_seed{d['seed']}", protocols, out, device, files=files) for d in docs["grf"][1:]]
    todo.append(body_job(cp_doc, "cp", protocols, out, device, plot_fill=True, files=files))
    for j in todo:
        j["log"] = log_stages
    together = device.startswith("cuda") if together is None else bool(together)
    log(f"grfsim paper: scale {docs['scale']:g} ({f0.n} particles per body), GRF seeds {list(seeds)} and CP, "
        f"protocols {list(protocols)}, on {device}" + (", bodies together" if together else
                                                       f", {jobs} processes" if jobs > 1 else ""))
    if together:
        summaries = run_together(todo, device)
    else:
        summaries = map_jobs(run_body, todo, jobs)
    report = summarise(summaries, protocols, docs["scale"])
    report["seconds"] = time.perf_counter() - t0
    report["breakdown"] = breakdown(summaries, report["seconds"])
    report["device"] = device
    report["together"] = together
    for p in protocols if files else ():
        from ..plots import plot_paper

        g0 = next(s for s in summaries if s["name"].startswith("grf"))
        cp = next(s for s in summaries if s["name"] == "cp")
        panels = [(f"GRF seed {g0['seed']}, {g0['n']} particles ({p})", g0["protocols"][p]["curves"]),
                  (f"CP, {cp['n']} particles ({p})", cp["protocols"][p]["curves"])]
        for ext in ("png", "svg"):
            plot_paper(out / f"stress_strain_{p}.{ext}", panels)
    if files:
        from ..plots import plot_polar_modulus

        curves = [(s["name"].replace("_", " "), s["linear"]["tensor"]["angles"], s["linear"]["tensor"]["E"])
                  for s in summaries]
        for ext in ("png", "svg"):
            plot_polar_modulus(out / f"young_modulus_polar.{ext}", curves,
                               title=f"Young's modulus E(theta), scale {docs['scale']:g}")
    periodic_lines = []
    if periodic:
        report["periodic"] = paper_periodic(docs, protocols, device, out, jobs, files, report, log)
        periodic_lines = format_comparison(report["periodic"])
    write_json(out / "paper.json", report)
    for line in format_report(report) + periodic_lines:
        log(line)
    return report
