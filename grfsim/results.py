"""HDF5 results (documented in the README).  Everything is written to a temporary file
and renamed into place, so a reader never sees half a file.

Layout of a body group (``/particles`` at the root for the latest body, ``/<stage>/particles``
for the body after each stage):
    position (n, dim), velocity (n, dim), radius (n,), attraction_radius (n,), mass (n,)
    material constants k_c, k_t, c_c, c_t, beta: a dataset (n,) when they vary by particle,
    else an attribute of the group (one value for all particles).
Root attributes: scene (JSON), seed, grfsim_version, device, D0, m0, omega0.
"""
from __future__ import annotations

import json

import h5py
import numpy as np

from . import __version__
from .body import MATERIAL_FIELDS, Body
from .errors import InputError
from .io import atomic_path
from .units import units_for


def write_body(g: h5py.Group, body: Body) -> None:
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


def read_body(g: h5py.Group) -> Body:
    mat = {}
    for f in MATERIAL_FIELDS:
        mat[f] = g[f][()] if f in g else float(g.attrs[f])
    ratio = g.attrs.get("attraction_ratio")
    mass = g["mass"][()]
    return Body(position=g["position"][()], velocity=g["velocity"][()], radius=g["radius"][()],
                mass=mass, attraction_ratio=None if ratio is None else float(ratio),
                attraction_radius=None if ratio is not None else g["attraction_radius"][()], **mat)


def load_body(path, group: str | None = None) -> Body:
    """The body of an HDF5 result: ``group`` (e.g. 'cure/particles'), else the latest
    (``/particles``)."""
    try:
        with h5py.File(path, "r") as f:
            g = f[group] if group else f["particles"]
            return read_body(g)
    except (OSError, KeyError) as e:
        raise InputError("fill.path", f"cannot read a body from {path}: {e}") from None


def write_root_attrs(f: h5py.File, scene: dict | None, seed: int, device: str, body: Body) -> None:
    f.attrs["grfsim_version"] = __version__
    f.attrs["scene"] = json.dumps(scene or {})
    f.attrs["seed"] = int(seed)
    f.attrs["device"] = device
    u = units_for(body)
    for k, v in u.as_dict().items():
        f.attrs[k] = v


def write_fill_stats(g: h5py.Group, stats: dict, rejections_before=None) -> None:
    for k, v in stats.items():
        if isinstance(v, (int, float, str, np.integer, np.floating)):
            g.attrs[k] = v
    curve = stats.get("acceptance_curve")
    if curve:
        c = g.create_group("acceptance_curve")
        c.create_dataset("rejections", data=np.asarray(curve["rejections"], dtype=np.int64))
        c.create_dataset("accepted", data=np.asarray(curve["accepted"], dtype=np.int64))
    if rejections_before is not None:
        g.create_dataset("rejections_before", data=np.asarray(rejections_before, dtype=np.int64))


def write_fill_result(path, body: Body, stats: dict, rejections_before, scene: dict | None, seed: int,
                      device: str) -> None:
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            write_root_attrs(f, scene, seed, device, body)
            write_body(f.create_group("particles"), body)
            write_fill_stats(f.create_group("fill"), stats, rejections_before)
