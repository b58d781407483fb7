"""A body in an HDF5 group, written and read, and a record's plain fields as a group's
attributes: what every stage's HDF5 writer (``grfsim.stages``) and ``grfsim.results``
share.  No stage imports h5py: a writer is handed its group.

A body group: position (n, dim), velocity (n, dim), radius (n,), attraction_radius (n,),
mass (n,); the material constants k_c, k_t, c_c, c_t, beta a dataset (n,) where they vary by
particle, else an attribute (one value for all particles); a periodic body's cell as
attributes (cell_min, cell_max, cell_periodic); a body of another contact law than the
banded one, its law's fields (``law``, ``youngs_modulus``, ...: grfsim.laws)."""
from __future__ import annotations

import json

import numpy as np

from .body import MATERIAL_FIELDS, Body
from .errors import InputError


def write_body(g, body: Body) -> None:
    g.create_dataset("position", data=body.position)
    g.create_dataset("velocity", data=body.velocity)
    g.create_dataset("radius", data=body.radius)
    g.create_dataset("attraction_radius", data=body.attraction_radii())
    g.create_dataset("mass", data=body.masses())
    if body.attraction_ratio is not None:
        g.attrs["attraction_ratio"] = body.attraction_ratio
    for f in MATERIAL_FIELDS:
        v = body.material(f)
        if np.ndim(v) == 0:
            g.attrs[f] = float(v)
        else:
            g.create_dataset(f, data=v)
    if body.law != "banded":  # the contact law's own fields (grfsim.laws)
        for f, v in body.law_fields().items():
            if np.ndim(v) == 0:
                g.attrs[f] = v if isinstance(v, str) else float(v)
            else:
                g.create_dataset(f, data=v)
    if body.cell is not None:  # a periodic body: its cell (grfsim.cell)
        g.attrs["cell_min"] = np.asarray(body.cell.lo)
        g.attrs["cell_max"] = np.asarray(body.cell.hi)
        g.attrs["cell_periodic"] = np.asarray(body.cell.periodic, dtype=np.int8)


def read_body(g) -> Body:
    mat = {}
    for f in MATERIAL_FIELDS:
        mat[f] = g[f][()] if f in g else float(g.attrs[f])
    ratio = g.attrs.get("attraction_ratio")
    mass = g["mass"][()]
    cell = None
    if "cell_min" in g.attrs:
        from .cell import Cell

        cell = Cell(tuple(g.attrs["cell_min"]), tuple(g.attrs["cell_max"]),
                    tuple(bool(p) for p in g.attrs["cell_periodic"]))
    if "law" in g.attrs:
        for f in ("law", "youngs_modulus", "poisson_ratio", "restitution", "overlap"):
            v = g[f][()] if f in g else g.attrs[f]
            mat[f] = str(v) if f == "law" else v if np.ndim(v) else float(v)
    return Body(position=g["position"][()], velocity=g["velocity"][()], radius=g["radius"][()],
                mass=mass, attraction_ratio=None if ratio is None else float(ratio),
                attraction_radius=None if ratio is not None else g["attraction_radius"][()], cell=cell, **mat)


def load_body(path, group: str | None = None) -> Body:
    """The body of an HDF5 result: ``group`` (e.g. 'cure/particles'), else the latest
    (``/particles``)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            g = f[group] if group else f["particles"]
            return read_body(g)
    except (OSError, KeyError) as e:
        raise InputError("fill.path", f"cannot read a body from {path}: {e}") from None


def write_attrs(g, d: dict) -> None:
    """``d``'s values as attributes of ``g``: numbers, text and flags as they are, None left
    out, anything else as JSON (arrays as lists)."""
    for k, v in d.items():
        if isinstance(v, (bool, int, float, str, np.integer, np.floating)):
            g.attrs[k] = v
        elif v is None:
            continue
        else:
            g.attrs[k] = json.dumps(v, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
