"""HDF5 results (documented in docs/results.md).  Everything is written to a temporary file
and renamed into place, so a reader never sees half a file.

A body group (``/particles`` at the root for the latest body, ``/<stage>/particles`` for the
body after each stage) is ``grfsim.h5body``'s; each stage's group is its own writer's
(``grfsim.stages.STAGES``).
Root attributes: scene (JSON), seed, device, D0, m0, omega0 and the provenance
(``grfsim.provenance``: grfsim_version, git_commit, warp/numpy/h5py/python versions, host,
platform, created_utc).  Every dataset carries a ``units`` attribute (``provenance.UNITS``).
"""
from __future__ import annotations

import json
from pathlib import Path

import h5py

from .body import Body
from .h5body import load_body, read_body, write_body  # noqa: F401  (load_body: read a result's body)
from .io import atomic_path
from .provenance import provenance, unit_of
from .stages import STAGES
from .stages.fill import write_fill_stats
from .units import units_for


def write_root_attrs(f: h5py.File, scene: dict | None, seed: int, device: str, body: Body) -> None:
    for k, v in provenance().items():  # grfsim_version among them
        f.attrs[k] = v
    f.attrs["scene"] = json.dumps(scene or {})
    f.attrs["seed"] = int(seed)
    f.attrs["device"] = device
    u = units_for(body)
    for k, v in u.as_dict().items():
        f.attrs[k] = v


def write_fill_result(path, body: Body, stats, rejections_before, scene: dict | None, seed: int,
                      device: str, warnings: list[str] = ()) -> None:
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            write_root_attrs(f, scene, seed, device, body)
            f.attrs["warnings"] = json.dumps(list(warnings))  # grfsim.quality's
            write_body(f.create_group("particles"), body)
            write_fill_stats(f.create_group("fill"), stats, rejections_before)
            stamp_units(f, body.dim)


def stamp_units(f: h5py.File, dim: int) -> None:
    """A ``units`` attribute on every dataset, by its name (``provenance.unit_of``); a dataset
    new to that table says 'unknown' (the tests refuse that; a finished run's file is not lost)."""
    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and "units" not in obj.attrs:
            obj.attrs["units"] = unit_of(name.rsplit("/", 1)[-1], dim) or "unknown"

    f.visititems(visit)


# ---- one HDF5 file per job --------------------------------------------------------------------
def write_job_result(path, result, xdmf: bool = True) -> None:
    """The job's HDF5 (layout in docs/results.md) and, beside it, ``<path>.xdmf`` for ParaView:
    the root's attributes and latest body, then each stage's group (``Stage.write``) where it
    ran.  Both written to temporary files and renamed, so a reader never sees half a result."""
    path = Path(path)
    body = result.body
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            write_root_attrs(f, result.scene.to_dict(), result.scene.seed, result.device, body)
            f.attrs["stages"] = json.dumps(result.scene.stages)
            f.attrs["seconds"] = json.dumps(result.seconds)
            f.attrs["breakdown"] = json.dumps(getattr(result, "breakdown", {}))  # docs/results.md
            f.attrs["warnings"] = json.dumps(list(getattr(result, "warnings", [])))  # grfsim.quality's
            write_body(f.create_group("particles"), body)
            for stage in STAGES:
                if stage.write is not None and stage.ran(result):
                    stage.write(f, result)
            stamp_units(f, body.dim)
    if xdmf:
        write_xdmf(path.with_suffix(path.suffix + ".xdmf"), path)


def write_xdmf(xdmf_path, h5_path) -> None:
    """An XDMF 3 sidecar: one polyvertex grid per body in the HDF5 (the latest, after each
    stage, each specimen), with radius, mass, attraction radius and velocity as point data.
    ParaView opens it with File > Open (choose the Xdmf3 reader); show points as spheres
    scaled by 'radius' (Point Gaussian representation)."""
    from pathlib import Path

    h5_path = Path(h5_path)
    name = h5_path.name
    grids = []
    with h5py.File(h5_path, "r") as f:
        groups = ["particles"] + [g for g in ("fill/particles", "cure/particles") if g in f]
        groups += [f"specimens/{k}/particles" for k in f.get("specimens", {})]
        for gname in groups:
            g = f[gname]
            n, dim = g["position"].shape
            geo = "XY" if dim == 2 else "XYZ"
            attrs = []
            for a in ("radius", "attraction_radius", "mass"):
                attrs.append(f'<Attribute Name="{a}" AttributeType="Scalar" Center="Node"><DataItem Dimensions="{n}" '
                             f'NumberType="Float" Precision="8" Format="HDF">{name}:/{gname}/{a}</DataItem></Attribute>')
            attrs.append(f'<Attribute Name="velocity" AttributeType="Vector" Center="Node"><DataItem '
                         f'Dimensions="{n} {dim}" NumberType="Float" Precision="8" Format="HDF">'
                         f'{name}:/{gname}/velocity</DataItem></Attribute>')
            label = "latest" if gname == "particles" else gname.replace("/particles", "").replace("/", "_")
            grids.append(f'<Grid Name="{label}" GridType="Uniform"><Topology TopologyType="Polyvertex" '
                         f'NumberOfElements="{n}"/><Geometry GeometryType="{geo}"><DataItem Dimensions="{n} {dim}" '
                         f'NumberType="Float" Precision="8" Format="HDF">{name}:/{gname}/position</DataItem>'
                         f'</Geometry>{"".join(attrs)}</Grid>')
    text = ('<?xml version="1.0" ?>\n<Xdmf Version="3.0"><Domain><Grid Name="bodies" GridType="Collection" '
            'CollectionType="Spatial">\n' + "\n".join(grids) + "\n</Grid></Domain></Xdmf>\n")
    with atomic_path(xdmf_path) as tmp:
        tmp.write_text(text)


def read_job_result(path) -> dict:
    """A job's HDF5 read back as plain data: the root attributes, the scene, the latest body,
    then each stage's group by its reader (``Stage.read``, else ``read_group``): bodies by
    group, specimens, curves by angle, the isotropy and linear reports."""
    out = {"bodies": {}, "test": {}, "isotropy": None, "linear": None}
    with h5py.File(path, "r") as f:
        out["attrs"] = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
        out["scene"] = json.loads(f.attrs["scene"])
        out["bodies"]["latest"] = read_body(f["particles"])
        for stage in STAGES:
            (stage.read or read_group)(f, stage.name, out)
    return out


def read_group(f: h5py.File, name: str, out: dict) -> None:
    """A stage's group read the common way: its body (``/<name>/particles``) into
    ``out['bodies'][name]``, its JSON ``report`` attribute into ``out[name]``."""
    g = f.get(name)
    if g is None:
        return
    if "particles" in g:
        out["bodies"][name] = read_body(g["particles"])
    if "report" in g.attrs:
        out[name] = json.loads(g.attrs["report"])


def read_trajectory(path, stage: str | None = None) -> dict:
    """A run folder's trajectory (``trajectory.h5``, docs/trajectories.md) as plain data:
    {stage key: {dataset: array}}, or one stage's {dataset: array} with ``stage``: ``step``
    and ``time`` (F,), ``position``, ``velocity``, ``force`` (F, n, dim), ``radius`` (n,),
    and where the stage has them ``wall_point``, ``wall_force`` (F, walls, dim) and
    ``stress`` (F, specimens).  ``path``: the file or its run folder."""
    from pathlib import Path

    path = Path(path)
    if path.is_dir():
        path = path / "trajectory.h5"
    with h5py.File(path, "r") as f:
        keys = [stage] if stage is not None else list(f)
        out = {k: {d: f[k][d][()] for d in f[k]} for k in keys}
    return out[stage] if stage is not None else out


def read_checkpoint_summary(path) -> dict:
    """What a stage's checkpoint (``checkpoints/<key>.h5``) holds, without the arrays: the
    steps done and planned, the simulation's clocks and step, and the stage's history."""
    from .runfiles import read_checkpoint

    arrays, scalars, host = read_checkpoint(path)
    return {"done": host["done"], "total": host["total"], "step_count": scalars["step_count"],
            "time": scalars["t"], "dt": scalars["dt"], "stage": host["stage"], "arrays": sorted(arrays)}
