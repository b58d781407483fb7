"""``grfsim paper --periodic``: the thesis experiment's bodies as periodic cells, beside the
finite ones.

The GRF cell is a square of the finite disk's area, filled with the same r1, alpha, O_max and
M; the CP cell is the one its hexagonal lattice tiles (``hex_cell_for``), of the first GRF
cell's particle count and about the same area.  Each cell is cured (the periodic engine),
cut into the same specimens (from its tiling, so a specimen may cross the seams), and
tested with the same protocol; its tensor is the bulk tensor of the cell itself
(``grfsim.linear.periodic``).  The report gives, beside the finite bodies', the isotropic
deviation delta of the specimens (dynamic test and linear), the bulk tensor's isotropy index
and the cell's stress after the cure (the cell cannot expand as a free body does).
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .. import stages
from ..fill.close_pack_periodic import hex_cell_for
from .paper_body import body_job, map_jobs, run_body
from .paper_report import summarise
from ..scene import Scene


def periodic_scenes(docs: dict, device: str) -> dict:
    """The periodic counterparts of ``paper.scenes``' documents: the GRF fill in a square cell
    of the disk's area, the CP lattice's own cell of the first GRF cell's count and about
    that area."""
    region = docs["grf"][0]["fill"]["region"]
    area = math.pi * region["radius"] ** 2
    side = math.sqrt(area)
    cell = {"shape": "periodic_box", "min": [0.0, 0.0], "max": [side, side]}
    grf = [{**d, "fill": {**d["fill"], "region": cell}} for d in docs["grf"]]
    count = first_count(grf[0], device)
    r = math.sqrt(0.9069 * area / (math.pi * count))  # the hexagonal packing fraction pi / (2 sqrt 3)
    lo, hi = hex_cell_for(count, r)
    cp = {**docs["cp"], "fill": {"method": "close_pack", "region": {"shape": "periodic_box", "min": list(lo),
                                                                     "max": list(hi)}, "radius": r}}
    return {"grf": grf, "cp": cp}


def paper_periodic(docs: dict, protocols, device: str, out: Path, jobs: int, files: bool, finite: dict,
                   log=print) -> dict:
    """Run the periodic bodies (``paper_body.run_body`` each) and summarise them as ``paper``
    does; the report's ``periodic`` block, with ``comparison``: the finite and periodic
    figures side by side."""
    t0 = time.perf_counter()
    pdocs = periodic_scenes(docs, device)
    todo = [body_job(d, f"periodic_grf_seed{d['seed']}", protocols, out, device, files=files) for d in pdocs["grf"]]
    todo.append(body_job(pdocs["cp"], "periodic_cp", protocols, out, device, files=files))
    log(f"grfsim paper --periodic: the same bodies as periodic cells (GRF {pdocs['grf'][0]['fill']['region']['max']}"
        f", CP {pdocs['cp']['fill']['region']['max']})")
    summaries = map_jobs(run_body, todo, jobs)
    for s in summaries:  # the names summarise expects
        s["name"] = s["name"].replace("periodic_", "")
    rep = summarise(summaries, protocols, finite["scale"])
    rep["cells"] = {"grf": pdocs["grf"][0]["fill"]["region"], "cp": pdocs["cp"]["fill"]["region"]}
    rep["stress"] = {s["name"]: s["linear"]["tensor"].get("stress") for s in summaries}
    rep["comparison"] = comparison(finite, rep, protocols[0])
    rep["seconds"] = time.perf_counter() - t0
    return rep


def comparison(finite: dict, periodic: dict, protocol: str) -> dict:
    """Mean delta over angles (dynamic test and linear) and the tensor's isotropy index, GRF
    (mean and sd over seeds) and CP, finite beside periodic."""
    out = {}
    for name, rep in (("finite", finite), ("periodic", periodic)):
        g, c = rep["grf"], rep["cp"]
        out[name] = {"grf_delta": g[protocol]["mean_over_angles"], "cp_delta": c[protocol]["mean_over_angles"],
                     "grf_linear_delta": g["linear"]["mean_over_angles"], "cp_linear_delta":
                     c["linear"]["mean_over_angles"], "grf_isotropy_index": g["linear"]["isotropy_index"],
                     "cp_isotropy_index": c["linear"]["isotropy_index"], "grf_n": g[protocol]["n"],
                     "cp_n": c[protocol]["n"]}
    return out


def format_comparison(rep: dict) -> list[str]:
    c = rep["comparison"]
    f, p = c["finite"], c["periodic"]

    def ms(x):
        return f"{x['mean']:7.2f} ± {x['std']:<5.2f}" if isinstance(x, dict) else f"{x:7.2f}{'':8}"

    def iso(x):
        return f"{x['mean']:.4f} ± {x['std']:.4f}"

    lines = ["", "finite bodies beside periodic cells (same fills, material, cut and protocol):",
             f"{'':>24} | {'finite':>22} | {'periodic':>22}",
             f"{'GRF delta (%)':>24} | {ms(f['grf_delta']):>22} | {ms(p['grf_delta']):>22}",
             f"{'CP delta (%)':>24} | {ms(f['cp_delta']):>22} | {ms(p['cp_delta']):>22}",
             f"{'GRF linear delta (%)':>24} | {ms(f['grf_linear_delta']):>22} | {ms(p['grf_linear_delta']):>22}",
             f"{'CP linear delta (%)':>24} | {ms(f['cp_linear_delta']):>22} | {ms(p['cp_linear_delta']):>22}",
             f"{'GRF isotropy index':>24} | {iso(f['grf_isotropy_index']):>22} | {iso(p['grf_isotropy_index']):>22}",
             f"{'CP isotropy index':>24} | {iso(f['cp_isotropy_index']):>22} | {iso(p['cp_isotropy_index']):>22}",
             f"{'particles GRF / CP':>24} | {str(f['grf_n'][0]) + ' / ' + str(f['cp_n']):>22} | "
             f"{str(p['grf_n'][0]) + ' / ' + str(p['cp_n']):>22}"]
    stress = rep.get("stress", {})
    for name, s in stress.items():
        if s is not None:
            lines.append(f"  {name}: the cured cell's stress {np.round(np.asarray(s), 4).tolist()} (the cell is held "
                         "at the fill's size)")
    return lines


def first_count(d: dict, device: str) -> int:
    """The particle count of a GRF scene's fill (the CP cell is made to match it)."""
    doc = {k: v for k, v in d.items() if k not in ("cure", "cut", "test")}
    f, _ = stages.fill(Scene.from_dict(doc), device=device)
    return f.n
