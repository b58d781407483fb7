"""The two floors of one step of the banded force, for each algorithm (RK2 or velocity Verlet;
each pair from both sides of full lists, or once), measured on this device, and where the
measured step throughput sits against them.

    python bench/floors.py [--device cuda:0] [--step-json step.json ...] [--json PATH]

Memory floor: the bytes one particle-step must move through device memory, if every
neighbour's data came from cache (the state is sorted by cell), over the measured copy
bandwidth.  Per particle and step, float32, a GRF body (per-particle radius and mass, the
other material constants uniform), z neighbours listed:
    stage 1 reads X, V, radius, mass, nbr_start, z list entries; writes X1, V1, A1
    stage 2 reads X1, V1, X, V, A1, radius, mass, nbr_start, z entries; writes X, V
    = 12 vectors (4 dim bytes each) + 6 scalars + 2 z ints = 48 dim + 24 + 8 z bytes.
Compute floor: the measured rate of the pair evaluation alone (the step's inner loop on
register data: distance, reach test, normal, relative speed, the band chain with its erf
edges, at distances spread over the listed shell as in a body), over the evaluations per
particle-step: E z from both sides of full lists, E z / 2 each pair once, E the force
evaluations a step (RK2 2, velocity Verlet 1).  The FMA peak is measured too, to express a
pair's work in FLOP-equivalents.  ``algorithm_costs`` gives each algorithm's evaluations
and bytes (V a vector, S a scalar, I an index, P a pair force: RK2 two-sided 12 V + 6 S +
2 z I; velocity Verlet two-sided 9 V + 3 S + z I; RK2 once 16 V + 8 S + 3 z (I + P);
velocity Verlet once 11 V + 4 S + 1.5 z (I + P)).
"""


import argparse
import json
import os
import time

import common  # noqa: E402,F401  (grfsim on the path)

import warp as wp  # noqa: E402

from common import commit, device_name  # noqa: E402


def copy_bandwidth(device, nbytes):
    """Bytes moved per second by a device-to-device copy (read + write)."""
    n = nbytes // 4
    a = wp.zeros(n, dtype=wp.float32, device=device)
    b = wp.zeros(n, dtype=wp.float32, device=device)
    wp.copy(b, a)
    wp.synchronize_device(device)
    reps = 10
    t = time.perf_counter()
    for _ in range(reps):
        wp.copy(b, a)
    wp.synchronize_device(device)
    return 2.0 * n * 4 * reps / (time.perf_counter() - t)


@wp.kernel
def fma_chains(reps: int, out: wp.array(dtype=wp.float32)):
    i = wp.tid()
    x = wp.vec4(float(i) * 1e-9, 0.1, 0.2, 0.3)
    y = wp.vec4(0.4, 0.5, 0.6, 0.7)
    a = wp.vec4(0.9999, 0.9998, 0.9997, 0.9996)
    b = wp.vec4(1e-4, 2e-4, 3e-4, 4e-4)
    for _ in range(reps):
        x = wp.cw_mul(x, a) + b  # 4 independent FMA chains x 2
        y = wp.cw_mul(y, a) + b
    out[i] = x[0] + x[1] + x[2] + x[3] + y[0] + y[1] + y[2] + y[3]


def fma_rate(device, threads):
    out = wp.zeros(threads, dtype=wp.float32, device=device)
    reps = 4096
    wp.launch(fma_chains, threads, inputs=[16, out], device=device)
    wp.synchronize_device(device)
    t = time.perf_counter()
    wp.launch(fma_chains, threads, inputs=[reps, out], device=device)
    wp.synchronize_device(device)
    return 2.0 * 8 * reps * threads / (time.perf_counter() - t)  # FMA = 2 FLOP


def pair_kernel(spec):
    """The step's per-pair work on synthetic neighbours held in registers."""
    from grfsim.laws.banded import band_chain, edge_func
    from grfsim.kernels.spec import BAND_TAIL

    s = spec.scalar
    dim = spec.dim
    vec = wp.types.vector(dim, s)
    v4 = wp.types.vector(4, s)
    chain = band_chain(spec, 0)
    top = edge_func(*spec.edges[-1], s)
    tail = s(BAND_TAIL)

    @wp.kernel(enable_backward=False)
    def pairs(Dmin: s, Dmax: s, beta: s, pm: v4, ratio: s, reps: int, out: wp.array(dtype=s)):
        i = wp.tid()
        ang = s(i % 97) * s(0.0647)
        dirn = vec()
        dirn[0] = wp.cos(ang)
        dirn[1] = wp.sin(ang)
        vi = vec()
        vi[0] = s(1e-3)
        acc = vec()
        ph = s(i % 61) * s(0.0163)
        for q in range(reps):
            f = s(q) * s(0.6180339) + ph
            f = f - wp.floor(f)
            D0 = wp.sqrt(Dmin * Dmin + f * (Dmax * Dmax - Dmin * Dmin))  # uniform in the shell's area
            d = D0 * dirn
            D = wp.length(d)
            rs = s(0.9) + s(0.2) * f
            Rs = ratio * rs
            if D < wp.static(top)(rs, Rs) + tail / beta and D > s(0.0):
                n = d / D
                gd = wp.dot(n, vi * f - vi)
                fs = wp.static(chain)(D, beta, rs, Rs, D - rs, gd, pm)
                acc = acc + fs[0] * n
        out[i] = wp.length(acc)

    return pairs, v4, s


def pair_rate(device, dim, threads):
    """Pair evaluations per second of the default banded GRF material (tension, damping)."""
    from grfsim import Simulation
    from grfsim.fill import grf, make_body

    region = {"shape": "disk", "center": [0, 0], "radius": 10.0} if dim == 2 else \
        {"shape": "sphere", "center": [0, 0, 0], "radius": 5.0}
    body = make_body(grf(region, 1.0, 0.999, 0.15, 500, seed=1, device=device), attraction_ratio=1.5)
    sim = Simulation(body, device=device)
    m = sim.state.mat
    kern, v4, s = pair_kernel(sim.spec)
    beta = 0.5 * float(m.beta0)  # the series value of equal betas
    pm = v4(0.5 * float(m.k_c0), 0.5 * float(m.k_t0), 0.5 * float(m.c_c0), 0.5 * float(m.c_t0))
    reach = 1.5 * 1.0 + 6.0 / beta
    Dmin, Dmax = 0.85, reach + sim.skin
    out = wp.zeros(threads, dtype=s, device=device)
    reps = 256
    wp.launch(kern, threads, inputs=[s(Dmin), s(Dmax), s(beta), pm, s(1.5), 8, out], device=device)
    wp.synchronize_device(device)
    t = time.perf_counter()
    wp.launch(kern, threads, inputs=[s(Dmin), s(Dmax), s(beta), pm, s(1.5), reps, out], device=device)
    wp.synchronize_device(device)
    rate = reps * threads / (time.perf_counter() - t)
    return rate


def algorithm_costs(dim: int, z: float, method: str = "rk2", pair_once: bool = False) -> tuple[float, float]:
    """(pair evaluations, bytes) per particle-step, float32 (see the module docstring)."""
    V, S, I, P = 4 * dim, 4, 4, 4 * dim
    evals = (2 if method == "rk2" else 1) * z / (2 if pair_once else 1)
    if method == "rk2":
        nbytes = 16 * V + 8 * S + 3 * z * (I + P) if pair_once else 12 * V + 6 * S + 2 * z * I
    else:
        nbytes = 11 * V + 4 * S + 1.5 * z * (I + P) if pair_once else 9 * V + 3 * S + z * I
    return evals, nbytes


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--step-json", nargs="*", default=[], help="bench/step.py results to place against the floors")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    from grfsim.device import init_warp

    init_warp()
    cuda = a.device.startswith("cuda")
    bw = copy_bandwidth(a.device, (1 << 30) if cuda else (1 << 27))
    threads = (1 << 21) if cuda else (1 << 12)
    fma = fma_rate(a.device, threads)
    rates = {dim: pair_rate(a.device, dim, threads) for dim in (2, 3)}
    out = {"device": a.device, "device_name": device_name(a.device), "commit": commit(),
           "copy_bandwidth_bytes_per_s": bw, "fma_flops_per_s": fma,
           "pair_evaluations_per_s": {str(k): v for k, v in rates.items()},
           "flop_equivalents_per_pair": {str(k): fma / v for k, v in rates.items()}, "results": []}
    print(f"{out['device_name']}: copy {bw / 1e12:.2f} TB/s, FMA {fma / 1e12:.1f} TFLOP/s, pair evaluations "
          f"2D {rates[2]:.3e}/s ({fma / rates[2]:.0f} FLOP-eq), 3D {rates[3]:.3e}/s ({fma / rates[3]:.0f} FLOP-eq)")
    print(f"{'dim':>3} {'n':>10} {'algorithm':>20} {'z':>5} {'B/p-step':>8} {'mem floor':>10} {'cmp floor':>10} "
          f"{'measured':>10} {'step only':>10} {'of floor':>8} {'old floor':>10}")
    for path in a.step_json:
        for r in json.load(open(path))["results"]:
            if r.get("scene") != "banded":
                continue
            dim, z = r["dimension"], r["neighbours_per_particle"]
            method, once = r.get("method", "rk2"), bool(r.get("pair_once", False))
            evals, nbytes = algorithm_costs(dim, z, method, once)
            mem = bw / nbytes
            cmp_ = rates[dim] / evals
            floor = min(mem, cmp_)
            old_evals, old_bytes = algorithm_costs(dim, z)
            old_floor = min(bw / old_bytes, rates[dim] / old_evals)  # RK2, both sides of full lists
            row = {"dimension": dim, "n": r["n"], "method": method, "pair_once": once, "neighbours_per_particle": z,
                   "pair_evaluations_per_particle_step": evals, "bytes_per_particle_step": nbytes,
                   "floor_of_rk2_two_sided": old_floor,
                   "memory_floor": mem, "compute_floor": cmp_, "nearer_floor": "memory" if mem < cmp_ else "compute",
                   "measured": r["particle_steps_per_s"], "step_only": r["step_only_particle_steps_per_s"],
                   "fraction_of_floor": r["particle_steps_per_s"] / floor,
                   "step_only_fraction_of_floor": r["step_only_particle_steps_per_s"] / floor,
                   "graphs": r.get("graphs"), "source": os.path.basename(path)}
            out["results"].append(row)
            alg = f"{method}{' once' if once else ''}"
            print(f"{dim:>3} {r['n']:>10} {alg:>20} {z:>5.1f} {nbytes:>8.0f} {mem:>10.3e} {cmp_:>10.3e} "
                  f"{row['measured']:>10.3e} {row['step_only']:>10.3e} {row['fraction_of_floor']:>8.2f} "
                  f"{old_floor:>10.3e}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
