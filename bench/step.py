"""Particle-steps per second of one RK2 step of the banded force (and of a compression-only
Hookean scene), and device bytes per particle.

    python bench/step.py [--device cpu|cuda:0] [--dimension 2|3] [--n N ...] [--scene banded|hookean ...]
                         [--steps S] [--json PATH]

--body grf (default): a GRF fill (radii 1 to 0.5, O_max = 0.15, packing ~0.76 in 2D), the
issue's "GRF-like dense body", centres in fill order; --body random: random centres at
packing 0.8 (2D) / 0.6 (3D), overlapping, so it explodes (the worst case for rebuilds).
R = 1.5 r for the banded scene, R = r and no tensile band for Hookean. The body moves for
a few steps before timing; the time includes neighbour rebuilds (counted in the output).

--seam R: the cost of the periodic cell instead.  The same GRF fill of a periodic box is
stepped with its cell (minimum image, wrapped grid) and without (its seams open), by turns,
R times each, in one process; the ratio of their step rates per listed pair (the periodic
body has the seam's pairs too) and per particle, with the machine's load beside them.  The
open body has a free surface (its particles there have fewer candidates and pairs), so the
ratio is the seam and the surface together; "min image" is the seam's own part: the share of
the periodic body's step spent on the minimum image, from its pair pass and list build timed
with and without it on the same state and lists (``minimum_image_cost``); "candidates": the
points the periodic body's list build looks at over the open body's, "build/cand": their
builds' speed ratio per candidate; "alone": the ratio of the step alone, no rebuild (as a
cured body steps between its rare rebuilds); "builds": the periodic body's rebuilds per step
over the open body's (the skin rule's, from their own motion).  The bodies' own motion
differs (the open one's surface draws in), so "equal" and "work" start both from one saved
state, on one rebuild schedule (``equal_schedule``): "equal" the ratio per particle, "work"
with the open body's time scaled to the periodic body's pairs and candidates, the seam's cost
per unit of work.
"""
from __future__ import annotations

import argparse
import itertools
import json
import time

import common  # noqa: E402,F401  (grfsim on the path)

import warp as wp  # noqa: E402

from common import commit, device_name  # noqa: E402
from grfsim import Simulation  # noqa: E402
from grfsim.engine import neighbors  # noqa: E402
from grfsim.synthetic import dense_random_body  # noqa: E402


def grf_like_body(n, dim, scene, device, ratio=1.5, periodic=False, beta=None):
    """A GRF body of about n particles, radii falling from 1 to 0.5 (alpha = 0.5^(1/n)),
    O_max = 0.15 (packing ~0.76 in 2D), with the thesis material: overlaps bounded as a
    fill leaves them, centres in fill (random) order.  ``periodic``: the fill of a periodic
    box of the same measure (a periodic body), ending at n particles: without that end a 3D
    cell, which has no surface to lose trials to, kept filling to ~4n with radii down to
    0.06 (the seam records of bench/RESULTS.md name which body they used); ``beta``: the band
    sharpness per D0 (default the material's)."""
    import math

    import numpy as np

    from grfsim.fill import grf, make_body

    mean_r2, mean_r3 = 0.75 / (2 * math.log(2)), 0.875 / (3 * math.log(2))
    if dim == 2:
        region = {"shape": "disk", "center": [0, 0], "radius": math.sqrt(n * math.pi * mean_r2 / (math.pi * 0.76))}
    else:
        region = {"shape": "sphere", "center": [0, 0, 0], "radius": (n * mean_r3 / 0.55) ** (1 / 3)}
    if periodic:
        side = (n * (math.pi * mean_r2 / 0.76 if dim == 2 else 4 / 3 * math.pi * mean_r3 / 0.55)) ** (1 / dim)
        region = {"shape": "periodic_box", "min": [0.0] * dim, "max": [side] * dim}
    alpha = 0.5 ** (1.0 / n)
    radii = alpha ** np.arange(n, dtype=np.float64) if periodic else None
    f = grf(region, 1.0, alpha, 0.15, 30 * n, seed=1, device=device if device.startswith("cuda") else "cpu",
            radii=radii)
    return make_body(f, attraction_ratio=ratio if scene == "banded" else 1.0,
                     k_t=20.94 if scene == "banded" else 0.0, **({} if beta is None else {"beta": beta}))


def kernel_profile(sim, steps):
    """CUDA kernel times (ms per step) over ``steps`` plain-launched steps, and of one rebuild."""
    graphs, sim.graphs = sim.graphs, False
    sim.lists.steps_to_check = 10**9  # no look at the motion: steps alone
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_KERNEL_BUILTIN | wp.TIMING_MEMCPY | wp.TIMING_MEMSET)
    sim.step(steps)
    res = wp.timing_end()
    per_step = {}
    for r in res:
        per_step[r.name] = per_step.get(r.name, 0.0) + r.elapsed / steps
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_KERNEL_BUILTIN | wp.TIMING_MEMCPY | wp.TIMING_MEMSET)
    sim.rebuild()
    res = wp.timing_end()
    rebuild = {}
    for r in res:
        rebuild[r.name] = rebuild.get(r.name, 0.0) + r.elapsed
    sim.graphs = graphs
    short = lambda d: {k.replace("forward kernel ", "").split("__locals__")[-1]: round(v, 4) for k, v in
                       sorted(d.items(), key=lambda kv: -kv[1])}
    return {"ms_per_step": short(per_step), "ms_per_rebuild": short(rebuild)}


def measure(device, dim, n, scene, steps, warmup, precision="float32", body_kind="grf", skin=0.3, graphs=None,
            profile=False, ratio=1.5, one_pass=None, erf_tails=None, settle=0, kernel_options=None, method="rk2",
            pair_once=False, cured=False, beta=None):
    packing = 0.8 if dim == 2 else 0.6
    t_body = time.perf_counter()
    if body_kind == "grf":
        body = grf_like_body(n, dim, scene, device, ratio, beta=beta)
        n = body.n
    else:
        body = dense_random_body(n, dim, packing=packing, tension=(scene == "banded"), seed=1)
    if cured:  # the default cure first: a body near rest, as a test or a linear stage starts from
        from grfsim import stages
        from grfsim.scene import Cure

        body = stages.cure(body, Cure(), device=device, precision=precision)[0]
    t_body = time.perf_counter() - t_body
    t_setup = time.perf_counter()
    sim = Simulation(body, device=device, precision=precision, skin=skin, graphs=graphs, one_pass=one_pass,
                     erf_tails=erf_tails, kernel_options=kernel_options, method=method, pair_once=pair_once)
    t_setup = time.perf_counter() - t_setup
    t_settle = time.perf_counter()
    sim.step(settle)  # let the fill's overlaps relax first: a body near rest, as in a cure's late part or a test
    wp.synchronize_device(device)
    t_settle = time.perf_counter() - t_settle
    sim.step(warmup)
    wp.synchronize_device(device)
    r0 = sim.rebuilds
    t0 = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(device)
    dt = time.perf_counter() - t0
    rebuilt = sim.rebuilds - r0  # in the timed steps
    # where the time goes: a rebuild on its own, and steps with no rebuild check
    t1 = time.perf_counter()
    for _ in range(3):
        sim.rebuild()
    wp.synchronize_device(device)
    t_rebuild = (time.perf_counter() - t1) / 3
    sim.lists.steps_to_check = 10**9  # no look at the motion: steps alone
    k = max(5, steps // 4)
    sim.step(1)  # capture outside the timing
    wp.synchronize_device(device)
    t1 = time.perf_counter()
    sim.step(k)
    wp.synchronize_device(device)
    t_step = (time.perf_counter() - t1) / k
    out = {"rebuild_seconds": t_rebuild, "step_only_particle_steps_per_s": n / t_step, "device": device,
           "rebuild_share": min(1.0, rebuilt * t_rebuild / dt) if dt > 0 else float("nan"),
           "device_name": device_name(device), "dimension": dim, "n": n, "scene": scene,
           "precision": precision, "steps": steps, "seconds": dt, "particle_steps_per_s": n * steps / dt,
           "body": body_kind, "skin": skin, "attraction_ratio": ratio, "graphs": sim.graphs, "one_pass": sim.lists.one_pass,
           "list_overflows": sim.lists.overflows,
           "rebuilds": rebuilt, "neighbours_per_particle": sim.n_pairs_listed / n,
           "bytes_per_particle": sim.bytes_per_particle(), "body_seconds": t_body, "setup_seconds": t_setup,
           "settle_steps": settle, "settle_seconds": t_settle, "erf_tails": sim.spec.erf_tails,
           "kernel_options": dict(sim.spec.module_options), "method": method, "pair_once": bool(sim.lists.pair_once),
           "pair_lanes": getattr(sim.lists, "pair_lanes", None),
           "cured": bool(cured), "beta_D0": beta,
           "commit": commit()}
    if profile and device.startswith("cuda"):
        out["profile"] = kernel_profile(sim, 10)
    return out


def _median_time(fn, device, repeats):
    out = []
    for _ in range(repeats):
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        fn()
        wp.synchronize_device(device)
        out.append(time.perf_counter() - t0)
    return sorted(out)[len(out) // 2]


@wp.kernel(enable_backward=False)
def grid_candidates(grid: wp.uint64, G: wp.array(dtype=wp.vec3), radius: float, out: wp.array(dtype=wp.int32)):
    """How many points particle i's list build looks at (its hash-grid query's candidates)."""
    i = wp.tid()
    c = int(0)
    query = wp.hash_grid_query(grid, G[i], radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        c += 1
    out[i] = c


def candidates(sim, device):
    """(n,) the points each particle's list build looks at (its grid query's candidates), in
    the body's particle order, for the lists as last built."""
    import numpy as np

    nl, st = sim.lists, sim.state
    out = wp.zeros(st.n, dtype=wp.int32, device=device)
    wp.launch(grid_candidates, st.n, inputs=[nl.grid.id, nl.grid_points, float(nl.query_radius), out], device=device)
    c = np.empty(st.n)
    c[st.ids.numpy()] = out.numpy()
    return c


def build_cost(sim, device, repeats=5):
    """(seconds of a list build, candidates per particle its grid query looks at)."""
    seconds = _median_time(lambda: sim.lists.build(sim.state), device, repeats)
    return seconds, float(candidates(sim, device).mean())


def minimum_image_cost(sim, device, repeats=5):
    """The minimum image's own time in a periodic body: its pair pass (the RK2 stage kernel,
    or each-pair-once's pair kernel) and a list build timed with the seam bands as set and
    with them shut (the same state, lists and memory traffic, the minimum image skipped: the
    forces and lists then wrong, the time right); the lists are rebuilt after.  Seconds."""
    st, nl, k = sim.state, sim.lists, sim.k
    if nl.pair_once:
        def pair_pass():
            wp.launch(k.pair_forces, (st.n, nl.pair_lanes),
                      inputs=[st.x, st.v, nl.half, st.mat, nl.pair_lanes, nl.pair_buffer], device=device)
    else:
        def pair_pass():
            wp.launch(k.steps.rk2_stage1, st.n, inputs=[st.x, st.v, nl.struct, st.mat, sim.wall_set.struct,
                                                        sim.clock, k.scalar(sim._dt), st.x1, st.v1, st.a1],
                      device=device)
    m = st.mat
    v3 = type(m.seam_lo)
    bands = (v3(*m.seam_lo), v3(*m.seam_hi))  # copies: a struct's vector field reads as a view of it
    sim.rebuild()
    pairs = sim.n_pairs_listed  # of this state, checked again once the bands are back
    out = {}
    for label, (lo, hi) in (("bands", bands), ("no_minimum_image", (type(bands[0])(*[-1e30] * 3),
                                                                    type(bands[0])(*[1e30] * 3)))):
        m.seam_lo, m.seam_hi = lo, hi
        out[label] = {"pair_pass_seconds": _median_time(pair_pass, device, repeats),
                      "build_seconds": _median_time(lambda: nl.build(st), device, repeats)}
    m.seam_lo, m.seam_hi = bands
    sim.rebuild()
    assert sim.n_pairs_listed == pairs, "the seam bands were not restored"
    return out


def step_alone_ratio(sims, device, steps, repeats):
    """The median ratio (periodic / open) of the step alone, no rebuild (as a cured body runs
    between its rare rebuilds; the skin rule is held off for these few steps, so only their
    time counts), by turns from the same lists each time."""
    import numpy as np

    rates = {p: [] for p in sims}
    for _ in range(repeats):
        for p, sim in sims.items():
            saved = wp.clone(sim.state.x), wp.clone(sim.state.v)
            sim.lists.steps_to_check = 10**9
            wp.synchronize_device(device)
            t0 = time.perf_counter()
            sim.step(steps)
            wp.synchronize_device(device)
            rates[p].append(1.0 / (time.perf_counter() - t0))
            wp.copy(sim.state.x, saved[0])
            wp.copy(sim.state.v, saved[1])
            sim.lists.steps_to_check = 0
    return float(np.median(np.array(rates[True]) / np.array(rates[False])))


def snapshot(sim) -> list:
    """Copies of every per-particle array a build's sort moves (state, ids, images, material),
    to start a body again from the same state (``restore``)."""
    st = sim.state
    arrays = [st.x, st.v, st.a1, st.ids] + ([st.image] if st.image is not None else []) + \
        ([st.mat.group] if st.has_groups else []) + [getattr(st.mat, name) for name in st.per_particle]
    return [(a, wp.clone(a)) for a in arrays]


def restore(sim, snap) -> None:
    for a, saved in snap:
        wp.copy(a, saved)
    sim.rebuild()


def equal_schedule(sims, device, every, cycles, repeats):
    """Both bodies (``sims``: built from one state), on one rebuild schedule: ``every`` steps then a rebuild,
    ``cycles`` times (the skin rule held off; ``every`` the faster-rebuilding body's own
    interval, so both stay within their skins), by turns, each turn from its body's saved state.
    The steps and the builds are timed apart, so the bodies' work can be taken out: the
    periodic body lists more pairs and its builds look at more candidates (a cell has no free
    surface).  ``work_ratio``: the open body's time scaled to the periodic body's work (its
    steps by the pairs, its builds by the candidates) over the periodic body's time, the
    seam's own cost per unit of work (1: none)."""
    import numpy as np

    snaps = {p: snapshot(sim) for p, sim in sims.items()}
    cand = {p: build_cost(sim, device, repeats=1)[1] for p, sim in sims.items()}
    t = {p: {"steps": [], "builds": [], "pairs": []} for p in sims}
    for _ in range(repeats):
        for p, sim in sims.items():
            restore(sim, snaps[p])
            sim.lists.steps_to_check = 10**9
            ts = tb = 0.0
            pairs = 0
            for _ in range(cycles):
                wp.synchronize_device(device)
                t0 = time.perf_counter()
                sim.step(every)
                wp.synchronize_device(device)
                t1 = time.perf_counter()
                sim.rebuild()
                sim.lists.steps_to_check = 10**9  # (a build starts the skin rule's looks again)
                wp.synchronize_device(device)
                ts, tb = ts + t1 - t0, tb + time.perf_counter() - t1
                pairs += sim.n_pairs_listed
            t[p]["steps"].append(ts)
            t[p]["builds"].append(tb)
            t[p]["pairs"].append(pairs / cycles)
            sim.lists.steps_to_check = 0
    a = {p: {k: np.array(v) for k, v in t[p].items()} for p in t}
    P, O = a[True], a[False]
    whole = (O["steps"] + O["builds"]) / (P["steps"] + P["builds"])
    steps_per_pair = O["steps"] * (P["pairs"] / O["pairs"]) / P["steps"]
    builds_per_cand = O["builds"] * (cand[True] / cand[False]) / P["builds"]
    work = (O["steps"] * (P["pairs"] / O["pairs"]) + O["builds"] * (cand[True] / cand[False])) / \
        (P["steps"] + P["builds"])
    med = lambda x: float(np.median(x))  # noqa: E731
    return {"every": every, "cycles": cycles, "ratio_per_particle": med(whole),
            "ratio_spread": [float(whole.min()), float(whole.max())], "steps_ratio_per_pair": med(steps_per_pair),
            "builds_ratio_per_candidate": med(builds_per_cand), "work_ratio": med(work),
            "work_spread": [float(work.min()), float(work.max())],
            "pairs_ratio": med(P["pairs"] / O["pairs"]), "candidates_ratio": cand[True] / cand[False],
            "build_share": med(P["builds"] / (P["steps"] + P["builds"]))}


def interior_candidates(sims, device) -> dict:
    """Grid candidates per particle of the interior particles, more than two reaches from
    every periodic face (full stencils in both grids; ``sims``: built from one state):
    periodic over open.  Apart from the open body's surface, this is the seam's own excess
    of candidates: 1 where the cell's grid cells are the reach wide, as the open body's are."""
    import numpy as np

    counts = {}
    for p, sim in sims.items():
        sim.rebuild()
        counts[p] = candidates(sim, device)
    per = sims[True]
    cell, x = per.body.cell, per.positions()
    margin = 2 * per.lists.max_reach * per.units.D0
    inside = np.ones(len(x), dtype=bool)
    for a in cell.axes:
        inside &= (x[:, a] > cell.lo[a] + margin) & (x[:, a] < cell.lo[a] + cell.lengths[a] - margin)
    return {"share": float(inside.mean()), "ratio": float(counts[True][inside].mean() / counts[False][inside].mean()),
            "grid_cell_over_reach": [float(cell.lengths[a]) / per.units.D0 / per.lists.grid_dims[a] / per.lists.max_reach
                                     for a in cell.axes]}


def seam_cost(device, dim, n, scene, steps, repeats, precision="float32"):
    """Steps of one periodic GRF body with its cell and with its seams open, by turns; the
    median ratio (periodic / open) of particle-steps/s and of pair-steps/s."""
    import os
    from dataclasses import replace

    body = grf_like_body(n, dim, scene, device, periodic=True)
    sims = {True: Simulation(body, device=device, precision=precision),
            False: Simulation(replace(body, cell=None), device=device, precision=precision)}
    rows, cpu = {True: [], False: []}, {True: [], False: []}
    for sim in sims.values():
        sim.step(50)  # compile, warm up
    load = [os.getloadavg()[0]]
    for _ in range(repeats):
        for periodic, sim in sims.items():
            wp.synchronize_device(device)
            t0, c0 = time.perf_counter(), time.process_time()
            sim.step(steps)
            wp.synchronize_device(device)
            rows[periodic].append(body.n * steps / (time.perf_counter() - t0))
            cpu[periodic].append(body.n * steps / (time.process_time() - c0))  # less sensitive to the load
        load.append(os.getloadavg()[0])
    import numpy as np

    builds0 = {p: sim.rebuilds for p, sim in sims.items()}
    t0 = time.perf_counter()
    sims[True].step(steps)
    wp.synchronize_device(device)
    step_seconds = (time.perf_counter() - t0) / steps
    sims[False].step(steps)
    builds_per_step = (sims[True].rebuilds - builds0[True]) / steps
    open_builds_per_step = (sims[False].rebuilds - builds0[False]) / steps
    mi = minimum_image_cost(sims[True], device)
    d_pair = mi["bands"]["pair_pass_seconds"] - mi["no_minimum_image"]["pair_pass_seconds"]
    d_build = mi["bands"]["build_seconds"] - mi["no_minimum_image"]["build_seconds"]
    passes = 2  # RK2: two force evaluations a step
    image_share = (passes * d_pair + builds_per_step * d_build) / step_seconds
    builds = {p: build_cost(sims[p], device) for p in sims}
    alone = step_alone_ratio(sims, device, min(steps, 20), repeats)
    every = max(1, int(1.0 / max(builds_per_step, open_builds_per_step, 1e-9)))
    # one state for both: the open body anew from the periodic body's state as it stands
    same = {True: sims[True], False: Simulation(replace(sims[True].to_body(), cell=None), device=device,
                                                precision=precision)}
    interior = interior_candidates(same, device)
    equal = equal_schedule(same, device, min(every, 50), max(2, steps // min(every, 50)), repeats)
    pairs = {p: sims[p].n_pairs_listed / body.n for p in sims}
    ratio = np.array(rows[True]) / np.array(rows[False])
    cpu_ratio = np.array(cpu[True]) / np.array(cpu[False])
    return {"bench": "seam", "device": device, "device_name": device_name(device), "dimension": dim, "n": body.n,
            "scene": scene, "precision": precision, "steps": steps, "repeats": repeats,
            "particle_steps_per_s": float(np.median(rows[True])), "open_particle_steps_per_s": float(np.median(rows[False])),
            "ratio_per_particle": float(np.median(ratio)), "ratio_spread": [float(ratio.min()), float(ratio.max())],
            "ratio_per_pair": float(np.median(ratio) * pairs[True] / pairs[False]),
            "cpu_ratio_per_particle": float(np.median(cpu_ratio)),
            "cpu_ratio_spread": [float(cpu_ratio.min()), float(cpu_ratio.max())],
            "cpu_ratio_per_pair": float(np.median(cpu_ratio) * pairs[True] / pairs[False]),
            "neighbours_per_particle": pairs[True], "open_neighbours_per_particle": pairs[False],
            "minimum_image": mi, "builds_per_step": builds_per_step, "open_builds_per_step": open_builds_per_step,
            "step_seconds": step_seconds,
            "minimum_image_share_of_step": image_share,
            "build_seconds": builds[True][0], "open_build_seconds": builds[False][0],
            "candidates_per_particle": builds[True][1], "open_candidates_per_particle": builds[False][1],
            "step_alone_ratio_per_particle": alone, "equal_schedule": equal, "interior_candidates": interior,
            "build_ratio_per_candidate": (builds[False][0] / builds[False][1]) / (builds[True][0] / builds[True][1]),
            "load_average": load, "commit": commit()}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--dimension", type=int, nargs="+", default=[2])
    p.add_argument("--n", type=int, nargs="+")
    p.add_argument("--scene", nargs="+", default=["banded", "hookean"], choices=["banded", "hookean"])
    p.add_argument("--steps", type=int, default=None)
    p.add_argument("--warmup", type=int, default=50)
    p.add_argument("--precision", default="float32")
    p.add_argument("--body", choices=["grf", "random"], default="grf",
                   help="grf: a GRF fill (radii 1-0.5, O_max 0.15, the issue's GRF-like body); random: random "
                        "centres at packing 0.8 (overlapping, explodes: a worst case for rebuilds)")
    p.add_argument("--skin", type=float, default=0.3, help="neighbour-list buffer in D0 (the engine's default 0.3)")
    p.add_argument("--graphs", choices=["auto", "on", "off", "both"], default="auto",
                   help="replay steps from captured graphs (auto: on for CUDA); both: measure each")
    p.add_argument("--profile", action="store_true", help="CUDA kernel times per step and per rebuild")
    p.add_argument("--attraction-ratio", type=float, default=1.5, help="R / r of the banded scene's body")
    p.add_argument("--lists", choices=["auto", "one-pass", "two-pass", "both"], default="auto",
                   help="neighbour-list rebuilds: one grid query into room from the last count, or count then fill "
                        "(auto: the engine's default, one-pass on the CPU only)")
    p.add_argument("--erf-tails", nargs="+", default=[None], choices=["all", "zero", "none"],
                   help="band edges that skip erf where it rounds to +-1 (default: the engine's per device); "
                        "several: measure each")
    p.add_argument("--kernel-options", nargs="+", type=json.loads, default=[None],
                   help='Warp module options of the engine kernels as JSON, e.g. \'{"fast_math": true}\'; '
                        "several: measure each")
    p.add_argument("--settle", type=int, default=0,
                   help="untimed steps before the warm-up: the fill's overlaps relax, as in a body near rest")
    p.add_argument("--method", nargs="+", default=["rk2"], choices=["rk2", "velocity_verlet"])
    p.add_argument("--pair-once", choices=["auto", "off", "on", "both"], default="auto",
                   help="each pair evaluated once (a pair buffer) instead of from both sides of full lists "
                        "(auto: the engine's choice for the device and the band's sharpness)")
    p.add_argument("--pair-lanes", type=int, nargs="+", default=[None],
                   help="threads a particle of each pair once's pair pass (default: the engine's by the particle "
                        "count, neighbors.pair_lanes_for); several: measure each")
    p.add_argument("--cured", action="store_true", help="cure the body (the default cure) before timing it")
    p.add_argument("--beta", type=float, nargs="+", default=[None],
                   help="band sharpness beta D0 of the GRF body (default the material's, 50); several: measure each "
                        "(1e5 and up: sharp edges, a Hookean contact)")
    p.add_argument("--seam", type=int, default=0, metavar="R",
                   help="the periodic cell's cost: a periodic body with its cell and with its seams open, by "
                        "turns, R times each (the ratio of their rates)")
    p.add_argument("--json")
    a = p.parse_args(argv)
    from grfsim.device import init_warp

    init_warp()
    cuda = a.device.startswith("cuda")
    sizes = a.n or ([1_000_000, 4_000_000, 16_000_000] if cuda else [10_000, 100_000, 1_000_000])
    results = []
    if a.seam:
        print(f"{'dim':>3} {'scene':>8} {'n':>9} {'periodic ps/s':>14} {'open ps/s':>11} {'ratio':>6} {'per pair':>8} "
              f"{'spread':>13} {'cpu ratio':>9} {'per pair':>8} {'spread':>13} {'load':>5} {'min image':>9} "
              f"{'candidates':>10} {'build/cand':>10} {'alone':>6} {'builds':>6} {'equal':>6} {'work':>6}")
        for dim in a.dimension:
            for scene in a.scene:
                for n in sizes:
                    steps = a.steps or max(10, int(1e7 // n))
                    r = seam_cost(a.device, dim, n, scene, steps, a.seam, a.precision)
                    results.append(r)
                    print(f"{dim:>3} {scene:>8} {r['n']:>9} {r['particle_steps_per_s']:>14.3e} "
                          f"{r['open_particle_steps_per_s']:>11.3e} {r['ratio_per_particle']:>6.3f} "
                          f"{r['ratio_per_pair']:>8.3f} {r['ratio_spread'][0]:>6.3f}-{r['ratio_spread'][1]:<6.3f} "
                          f"{r['cpu_ratio_per_particle']:>9.3f} {r['cpu_ratio_per_pair']:>8.3f} "
                          f"{r['cpu_ratio_spread'][0]:>6.3f}-{r['cpu_ratio_spread'][1]:<6.3f} "
                          f"{max(r['load_average']):>5.2f} {r['minimum_image_share_of_step']:>9.3f} "
                          f"{r['candidates_per_particle'] / r['open_candidates_per_particle']:>10.3f} "
                          f"{r['build_ratio_per_candidate']:>10.3f} {r['step_alone_ratio_per_particle']:>6.3f} "
                          f"{r['builds_per_step'] / max(r['open_builds_per_step'], 1e-30):>6.2f} "
                          f"{r['equal_schedule']['ratio_per_particle']:>6.3f} {r['equal_schedule']['work_ratio']:>6.3f}",
                          flush=True)
        if a.json:
            with open(a.json, "w") as f:
                json.dump({"results": results}, f, indent=2)
        return
    print(f"{'dim':>3} {'scene':>8} {'n':>10} {'particle-steps/s':>17} {'step only':>10} {'rebuilds':>8} "
          f"{'rebuild s':>9} {'nbrs':>5} {'B/particle':>10}")
    for dim in a.dimension:
        for scene in a.scene:
            for n in sizes:
                steps = a.steps or (200 if cuda else max(10, int(3e7 // n)))
                modes = {"auto": [None], "on": [True], "off": [False], "both": [False, True]}[a.graphs]
                lists = {"auto": [None], "one-pass": [True], "two-pass": [False], "both": [False, True]}[a.lists]
                once = {"auto": [None], "off": [False], "on": [True], "both": [False, True]}[a.pair_once]
                runs = [(*c, pl) for c in itertools.product(modes, lists, a.erf_tails, a.kernel_options, a.method,
                                                            once, a.beta)
                        for pl in (a.pair_lanes if c[5] is not False else [None])]
                for g, op, et, ko, me, po, be, pl in runs:
                    neighbors.PAIR_LANES = pl
                    r = measure(a.device, dim, n, scene, steps, a.warmup, a.precision, a.body, a.skin, g,
                                a.profile, a.attraction_ratio, op, et, a.settle, ko, me, po, a.cured, be)
                    results.append(r)
                    print(f"{dim:>3} {scene:>8} {n:>10} {r['particle_steps_per_s']:>17.3e} "
                          f"{r['step_only_particle_steps_per_s']:>10.3e} {r['rebuilds']:>8} "
                          f"{r['rebuild_seconds']:>9.4f} {r['neighbours_per_particle']:>5.1f} "
                          f"{r['bytes_per_particle']:>10.1f} graphs={r['graphs']} one_pass={r['one_pass']} "
                          f"erf_tails={r['erf_tails']} settle={r['settle_steps']} {r['method']} "
                          f"pair_once={r['pair_once']} lanes={r['pair_lanes']} beta_D0={r['beta_D0'] or 'material'} {r['kernel_options'] or ''}",
                          flush=True)
                    if "profile" in r:
                        print("   ms/step:", r["profile"]["ms_per_step"], flush=True)
                        print("   ms/rebuild:", r["profile"]["ms_per_rebuild"], flush=True)
    out = {"results": results}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
