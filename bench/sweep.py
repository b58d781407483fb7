"""A parameter sweep through the job service: N jobs (seeds x O_max) submitted over HTTP to
`grfsim serve` with W workers, wall time against W, and every job's result identical to a
direct single run of the same scene (issue 9; on GPUs set GRFSIM_WORKER_DEVICES).

    python bench/sweep.py [--workers 1 2] [--seeds 8] [--o-max 0.2 0.285] [--json PATH]

Each job is examples/tiny.toml's fill and cure (no cut/test, to keep a CPU sweep short).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import common  # noqa: E402,F401  (grfsim on the path)
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

import h5py  # noqa: E402
import numpy as np  # noqa: E402

import grfsim  # noqa: E402
from grfsim.client import Client  # noqa: E402
from servers import Server  # noqa: E402
from common import commit, device_name  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")


def docs(seeds, o_maxes):
    base = grfsim.Scene.from_file(os.path.join(ROOT, "examples", "tiny.toml")).to_dict()
    base = {k: v for k, v in base.items() if k not in ("cut", "test")}
    return [{**base, "seed": s, "fill": {**base["fill"], "o_max": o}} for s in range(seeds) for o in o_maxes]


def sweep(workers, scenes, tmp):
    srv = Server(os.path.join(tmp, f"w{workers}"), workers=workers)
    try:
        c = Client(srv.url)
        t0 = time.perf_counter()
        ids = [c.submit(d)["id"] for d in scenes]
        for i in ids:
            c.wait(i, timeout=900, progress=False)
        wall = time.perf_counter() - t0
        out = []
        for i in ids:
            path = c.result(i, os.path.join(tmp, f"{i}.h5"))
            with h5py.File(path) as f:
                out.append(f["cure/particles/position"][()])
        return wall, out
    finally:
        srv.stop()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--o-max", type=float, nargs="+", default=[0.2, 0.285])
    ap.add_argument("--json")
    a = ap.parse_args()
    scenes = docs(a.seeds, a.o_max)
    direct = [grfsim.run(d, device="cpu").bodies["cure"].position for d in scenes]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for w in a.workers:
            wall, res = sweep(w, scenes, tmp)
            same = all(np.array_equal(x, y) for x, y in zip(res, direct))
            rows.append({"workers": w, "jobs": len(scenes), "wall_s": wall, "identical_to_direct_runs": same})
            print(f"{w} workers: {len(scenes)} jobs in {wall:.1f} s; results identical to direct runs: {same}",
                  flush=True)
    base = rows[0]["wall_s"]
    for r in rows:
        r["speedup"] = base / r["wall_s"]
    print("speed-up against", a.workers[0], "worker(s):", ", ".join(f"{r['workers']}: {r['speedup']:.2f}x" for r in rows))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"device": device_name("cpu"), "commit": commit(), "results": rows}, f, indent=1)


if __name__ == "__main__":
    main()
