"""Periodic cells beside finite bodies: the bulk elastic tensor of a periodic GRF (CP) cell
against the finite body's tensor (its interior relaxed under affine boundary displacements),
per size, from bench/isotropy_size.py's records (finite: ``<scale>_<name>``; periodic:
``--periodic``'s ``<scale>_periodic_<name>``).

    python bench/periodic_compare.py [DIR ...] [--json PATH]

Per scale and body kind (GRF: mean ± sd over seeds; CP: its one body): n, the packing
(finite: the interior's; periodic: the cell's), contacts per particle, the tensor's bulk
and shear moduli, mean E and nu, its isotropy index (max E - min E) / mean E, the linear
isotropic deviation of the four specimens, and the periodic cell's pressure after the cure
(-tr(sigma0) / dim, user units; a free body has none).  Moduli in the records' units (k_c).
"""
from __future__ import annotations

import argparse
import glob
import json
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
FIELDS = ("n", "packing", "contacts", "bulk", "shear", "E_mean", "nu_mean", "isotropy_index", "linear_delta",
          "pressure")


def figures(r: dict) -> dict:
    t, f = r["linear"]["tensor"], r["figures"]
    stress = t.get("stress")
    dim = len(stress) if stress else None
    return {"n": r["n"], "packing": f.get("packing_cell", f.get("packing_interior")),
            "contacts": f["contacts_per_particle"], "bulk": t["bulk"], "shear": t["shear"], "E_mean": t["E_mean"],
            "nu_mean": t["nu_mean"], "isotropy_index": t["isotropy_index"], "linear_delta": r["linear"]["mean"],
            "pressure": -float(np.trace(np.asarray(stress))) / dim if stress else None}


def read(paths) -> dict:
    """{(scale, kind, periodic): [figures per body]}"""
    out = {}
    for p in paths:
        for path in sorted(glob.glob(os.path.join(p, "*.json"))):
            with open(path) as fh:
                r = json.load(fh)
            if r.get("schema") != "grfsim-size-body/1" or not r.get("cure", {}).get("cured"):
                continue
            key = (r["scale"], r["body"], bool(r.get("periodic")))
            out.setdefault(key, []).append(figures(r))
    return out


def stats(rows: list[dict]) -> dict:
    out = {"bodies": len(rows)}
    for k in FIELDS:
        v = [x[k] for x in rows if x[k] is not None and math.isfinite(x[k])]
        out[k] = {"mean": float(np.mean(v)), "sd": float(np.std(v, ddof=1)) if len(v) > 1 else None} if v else None
    return out


def compare(groups: dict) -> list[dict]:
    """Rows per scale and kind with a periodic cell: finite and periodic figures, and the
    ratio periodic / finite of the means."""
    rows = []
    for scale, kind in sorted({(s, k) for s, k, per in groups if per}):
        fin, per = groups.get((scale, kind, False)), groups[(scale, kind, True)]
        row = {"scale": scale, "body": kind, "periodic": stats(per), "finite": stats(fin) if fin else None}
        if fin:
            row["ratio"] = {k: row["periodic"][k]["mean"] / row["finite"][k]["mean"]
                            for k in FIELDS if row["periodic"][k] and row["finite"][k] and row["finite"][k]["mean"]}
        rows.append(row)
    return rows


def _fmt(s, k):
    if s is None or s[k] is None:
        return "-"
    m, sd = s[k]["mean"], s[k]["sd"]
    return f"{m:.4g}" + ("" if sd is None else f" ± {sd:.2g}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="*", default=[os.path.join(HERE, "data", "size_cpu"),
                                                   os.path.join(HERE, "data", "periodic_cpu")])
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    rows = compare(read(a.paths))
    for r in rows:
        print(f"\nscale {r['scale']:g}, {r['body']} ({r['periodic']['bodies']} periodic, "
              f"{r['finite']['bodies'] if r['finite'] else 0} finite)")
        print(f"  {'':>15} {'finite':>20} {'periodic':>20} {'ratio':>7}")
        for k in FIELDS:
            ratio = r.get("ratio", {}).get(k)
            print(f"  {k:>15} {_fmt(r['finite'], k):>20} {_fmt(r['periodic'], k):>20} "
                  f"{'-' if ratio is None else f'{ratio:.3f}':>7}")
    if a.json:
        tmp = a.json + ".tmp"
        with open(tmp, "w") as f:
            json.dump({"rows": rows}, f, indent=1)
        os.replace(tmp, a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
