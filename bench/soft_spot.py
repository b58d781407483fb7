"""Does a body's tensor measure the body or a few particles in it?  For the size study's GRF
bodies (``grfsim paper``'s scaled thesis fill, the scene's cure, balanced as the linear stage
does): the isotropy index, the soft-spot figures (``grfsim.linear.soft_spot``: the share of
the tensor solves' non-affine displacement on the most non-affine 1% of free particles, its
participation, the spot's centre and radius, the index with the spot held affine where it is
checked) and, with ``--modes K``, the K lowest eigenvalues of the free block of the
stiffness matrix (in the body's k_c) with each mode's participation.

    python bench/soft_spot.py --scales 0.2 1 --seeds 0 1 2 3 4 [--modes 4] [--json PATH]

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
from grfsim.linear.response import BALANCE_TOL, LAYER_MARGIN, linear_response, outer_layer

linear_stage = importlib.import_module("grfsim.stages.linear")  # (grfsim.stages.linear is also a function)


def cured_body(scale: float, seed: int):
    doc = scenes(scale, seeds=[seed], device="cpu")["grf"][0]
    scene = Scene.from_dict({k: v for k, v in doc.items() if k != "test"})
    _, body = stages.fill(scene, device="cpu")
    body, cure = stages.cure(body, scene.cure, device="cpu")
    return linear_stage.balance(body, BALANCE_TOL, device="cpu"), cure


def lowest_modes(body, k: int) -> list[dict]:
    """The k lowest eigenpairs of H_ff (the tensor's free particles), shift-invert about 0."""
    depth = 2.0 * float(np.max(body.radius))
    boundary, _ = outer_layer(body.position, depth, LAYER_MARGIN * 2.0 * float(np.min(body.radius)))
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
    ap.add_argument("--json")
    a = ap.parse_args()
    records = []
    for scale in a.scales:
        for seed in a.seeds:
            t0 = time.perf_counter()
            body, cure = cured_body(scale, seed)
            t = linear_response(body)
            rec = {"scale": scale, "seed": seed, "n": body.n, "cure_steps": cure.steps, "cure_reason": cure.reason,
                   "isotropy_index": t.isotropy_index, "soft_spot": t.soft_spot.to_dict()}
            if a.modes:
                rec["modes"] = lowest_modes(body, a.modes)
            rec["seconds"] = time.perf_counter() - t0
            print(json.dumps(rec), flush=True)
            records.append(rec)
    print(f"{'scale':>5} {'seed':>4} {'n':>6} {'index %':>8} {'share':>6} {'particip.':>9} {'held %':>7} flagged")
    for r in records:
        s = r["soft_spot"]
        held = "" if s["isotropy_index_held"] is None else f"{100 * s['isotropy_index_held']:.2f}"
        print(f"{r['scale']:>5g} {r['seed']:>4} {r['n']:>6} {100 * r['isotropy_index']:>8.2f} {s['share']:>6.3f} "
              f"{s['participation']:>9.3f} {held:>7} {s['flagged']}")
    if a.json:
        write_json(a.json, {**provenance("cpu"), "records": records})


if __name__ == "__main__":
    main()
