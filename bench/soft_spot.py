"""Does a body's tensor measure the body or a few particles in it?  For the size study's GRF
bodies (``grfsim paper``'s scaled thesis fill, the scene's cure, balanced as the linear stage
does): the isotropy index, the soft-spot figures (``grfsim.linear.soft_spot``: the share of
the tensor solves' non-affine displacement on the most non-affine 1% of free particles, its
participation, the spot's centre and radius, the index with the spot held affine where it is
checked) and, with ``--modes K``, the K lowest eigenvalues of the free block of the
stiffness matrix (in the body's k_c) with each mode's participation.  For a flagged body,
also the index with the stiffness of the spot's least-stiff pair (least n . K n) taken out.
``--cure-steps N ...``: the cure stopped at N steps instead (then balanced by FIRE, as the
linear stage does), one record per N: which equilibrium the body comes to.

    python bench/soft_spot.py --scales 0.2 1 --seeds 0 1 2 3 4 [--modes 4] [--cure-steps N ...]
        [--json PATH]

Prints one JSON line per body and a table; --json writes them all (with provenance).
"""
from __future__ import annotations

import argparse
import importlib
import json
import time

import common  # noqa: F401  (grfsim on the path)
from common import provenance, write_json

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from grfsim import Scene, stages
from grfsim.experiments.paper import scenes
from grfsim.linear.hessian import assemble_triplets, banded_system
from grfsim.linear.response import BALANCE_TOL, LAYER_MARGIN, elastic_tensor, linear_response, outer_layer
from grfsim.linear.soft_spot import spot_particles
from grfsim.linear.tensor import isotropy

linear_stage = importlib.import_module("grfsim.stages.linear")  # (grfsim.stages.linear is also a function)


def cured_bodies(scale: float, seed: int, cure_steps: list[int] | None):
    """(balanced body, cure result) for the scene's cure, or for each of ``cure_steps``."""
    doc = scenes(scale, seeds=[seed], device="cpu")["grf"][0]
    scene = Scene.from_dict({k: v for k, v in doc.items() if k != "test"})
    _, fill = stages.fill(scene, device="cpu")
    for steps in cure_steps or [None]:
        spec = scene.cure if steps is None else scene.cure.model_copy(update={"max_steps": steps})
        body, cure = stages.cure(fill, spec, device="cpu")
        yield linear_stage.balance(body, BALANCE_TOL, device="cpu"), cure


def without_least_pair(body, spot_particles_: np.ndarray) -> float:
    """The isotropy index with the stiffness of the least-stiff pair touching the spot taken out."""
    import warp as wp
    system = banded_system(body)
    pi, pj, K = system.pi.numpy(), system.pj.numpy(), system.blocks.numpy()
    touch = np.flatnonzero(np.isin(pi, spot_particles_) | np.isin(pj, spot_particles_))
    d = body.position[pj[touch]] - body.position[pi[touch]]
    n = d / np.linalg.norm(d, axis=1)[:, None]
    K[touch[np.argmin(np.einsum("mi,mij,mj->m", n, K[touch], n))]] = 0.0
    system.blocks = wp.array(K, dtype=system.blocks.dtype, device=system.device)
    boundary, volume = _layer(body)
    C = elastic_tensor(system, boundary, volume).C
    return isotropy(0.5 * (C + C.T))["spread"]


def _layer(body):
    depth = 2.0 * float(np.max(body.radius))
    return outer_layer(body.position, depth, LAYER_MARGIN * 2.0 * float(np.min(body.radius)))


def lowest_modes(body, k: int) -> list[dict]:
    """The k lowest eigenpairs of H_ff (the tensor's free particles), shift-invert about 0."""
    boundary, _ = _layer(body)
    rows, cols, vals = (a.numpy() for a in assemble_triplets(banded_system(body)))
    d = body.dim
    R = np.repeat((rows[:, None] * d + np.arange(d))[:, :, None], d, axis=2)
    C = np.repeat((cols[:, None] * d + np.arange(d))[:, None, :], d, axis=1)
    H = sp.coo_matrix((vals.ravel(), (R.ravel(), C.ravel())), shape=(body.n * d,) * 2).tocsr()
    free = np.repeat(~boundary, d)
    w, V = sla.eigsh(H[free][:, free], k=k, sigma=-1e-9, which="LM")
    kc = float(np.max(body.k_c))
    out = []
    for m in np.argsort(w):
        a = np.sum(V[:, m].reshape(-1, d) ** 2, axis=1)
        out.append({"eigenvalue_kc": float(w[m] / kc), "participation": float(a.sum() ** 2 / (len(a) * np.sum(a**2)))})
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--modes", type=int, default=0)
    ap.add_argument("--cure-steps", type=int, nargs="+")
    ap.add_argument("--json")
    a = ap.parse_args()
    records = []
    for scale in a.scales:
        for seed in a.seeds:
            t0 = time.perf_counter()
            for body, cure in cured_bodies(scale, seed, a.cure_steps):
                t = linear_response(body)
                rec = {"scale": scale, "seed": seed, "n": body.n, "cure_steps": cure.steps, "cure_reason": cure.reason,
                       "cure_residual": cure.max_force, "isotropy_index": t.isotropy_index,
                       "soft_spot": t.soft_spot.to_dict()}
                if t.soft_spot.flagged:
                    solves = elastic_tensor(banded_system(body), *_layer(body))
                    rec["isotropy_index_without_least_pair"] = without_least_pair(
                        body, spot_particles(solves.non_affine, ~_layer(body)[0]))
                if a.modes:
                    rec["modes"] = lowest_modes(body, a.modes)
                rec["seconds"] = time.perf_counter() - t0
                print(json.dumps(rec), flush=True)
                records.append(rec)
    print(f"{'scale':>5} {'seed':>4} {'n':>6} {'cure':>6} {'index %':>8} {'share':>6} {'particip.':>9} "
          f"{'held %':>7} {'least k_n':>9} flagged")
    for r in records:
        s = r["soft_spot"]
        held = "" if s["isotropy_index_held"] is None else f"{100 * s['isotropy_index_held']:.2f}"
        kn = "" if s["least_normal_stiffness"] is None else f"{s['least_normal_stiffness']:.3f}"
        print(f"{r['scale']:>5g} {r['seed']:>4} {r['n']:>6} {r['cure_steps']:>6} {100 * r['isotropy_index']:>8.2f} "
              f"{s['share']:>6.3f} {s['participation']:>9.3f} {held:>7} {kn:>9} {s['flagged']}")
    if a.json:
        write_json(a.json, {**provenance("cpu"), "records": records})


if __name__ == "__main__":
    main()
