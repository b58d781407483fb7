"""HDF5 results (documented in docs/results.md).  Everything is written to a temporary file
and renamed into place, so a reader never sees half a file.

Layout of a body group (``/particles`` at the root for the latest body, ``/<stage>/particles``
for the body after each stage):
    position (n, dim), velocity (n, dim), radius (n,), attraction_radius (n,), mass (n,)
    material constants k_c, k_t, c_c, c_t, beta: a dataset (n,) when they vary by particle,
    else an attribute of the group (one value for all particles).
Root attributes: scene (JSON), seed, device, D0, m0, omega0 and the provenance
(``grfsim.provenance``: grfsim_version, git_commit, warp/numpy/h5py/python versions, host,
platform, created_utc).  Every dataset carries a ``units`` attribute (``provenance.UNITS``).
"""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from .body import MATERIAL_FIELDS, Body
from .errors import InputError
from .isotropy import angle_key
from .stages import CURVE_FIELDS
from .io import atomic_path
from .provenance import provenance, unit_of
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


def read_body(g: h5py.Group) -> Body:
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
    try:
        with h5py.File(path, "r") as f:
            g = f[group] if group else f["particles"]
            return read_body(g)
    except (OSError, KeyError) as e:
        raise InputError("fill.path", f"cannot read a body from {path}: {e}") from None


def write_root_attrs(f: h5py.File, scene: dict | None, seed: int, device: str, body: Body) -> None:
    for k, v in provenance().items():  # grfsim_version among them
        f.attrs[k] = v
    f.attrs["scene"] = json.dumps(scene or {})
    f.attrs["seed"] = int(seed)
    f.attrs["device"] = device
    u = units_for(body)
    for k, v in u.as_dict().items():
        f.attrs[k] = v


def write_fill_stats(g: h5py.Group, stats, rejections_before=None) -> None:
    """A fill's statistics (``FillStats``) as attributes, its acceptance curve and the
    rejections before each particle as datasets."""
    stats = stats.to_dict() if hasattr(stats, "to_dict") else stats
    for k, v in stats.items():
        if isinstance(v, (int, float, str, np.integer, np.floating)):
            g.attrs[k] = v
        elif k in ("distribution", "lattice"):  # a size distribution's report; a periodic pack's lattice
            g.attrs[k] = json.dumps(v)
    curve = stats.get("acceptance_curve")
    if curve:
        c = g.create_group("acceptance_curve")
        c.create_dataset("rejections", data=np.asarray(curve["rejections"], dtype=np.int64))
        c.create_dataset("accepted", data=np.asarray(curve["accepted"], dtype=np.int64))
    if rejections_before is not None:
        g.create_dataset("rejections_before", data=np.asarray(rejections_before, dtype=np.int64))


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
def _attrs(g: h5py.Group, d: dict) -> None:
    for k, v in d.items():
        if isinstance(v, (bool, int, float, str, np.integer, np.floating)):
            g.attrs[k] = v
        elif v is None:
            continue
        else:
            g.attrs[k] = json.dumps(v, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))


def write_job_result(path, result, xdmf: bool = True) -> None:
    """The job's HDF5 (layout in docs/results.md) and, beside it, ``<path>.xdmf`` for ParaView.
    Both written to temporary files and renamed, so a reader never sees half a result."""
    path = Path(path)
    body = result.body
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            write_root_attrs(f, result.scene.to_dict(), result.scene.seed, result.device, body)
            f.attrs["stages"] = json.dumps(result.scene.stages)
            f.attrs["seconds"] = json.dumps(result.seconds)
            f.attrs["warnings"] = json.dumps(list(getattr(result, "warnings", [])))  # grfsim.quality's
            write_body(f.create_group("particles"), body)
            g = f.create_group("fill")
            write_body(g.create_group("particles"), result.bodies["fill"])
            if result.fill is not None:
                write_fill_stats(g, result.fill, result.fill_rejections_before)
            if result.cure is not None:
                g = f.create_group("cure")
                write_body(g.create_group("particles"), result.bodies["cure"])
                _attrs(g, {k: v for k, v in result.cure.to_dict().items() if k != "history"})
                hg = g.create_group("history")
                for k, v in result.cure.history_arrays().items():
                    hg.create_dataset(k, data=v)
            if result.specimens:
                sg = f.create_group("specimens")
                for s in result.specimens:
                    one = sg.create_group(angle_key(s.meta["angle"]))
                    write_body(one.create_group("particles"), s)
                    one.create_dataset("source_index", data=np.asarray(s.meta["source_index"], dtype=np.int64))
                    one.attrs["angle"] = float(s.meta["angle"])
            if result.test is not None:
                _write_test(f.create_group("test"), result.test)
            if result.isotropy is not None:
                _write_isotropy(f.create_group("isotropy"), result.isotropy)
            if getattr(result, "linear", None) is not None:
                _write_linear(f.create_group("linear"), result.linear)
            stamp_units(f, body.dim)
    if xdmf:
        write_xdmf(path.with_suffix(path.suffix + ".xdmf"), path)


def _write_test(tg: h5py.Group, test) -> None:
    _attrs(tg, {k: v for k, v in test.to_dict().items() if k not in ("specimens", "relax")})
    for c in test.specimens:
        one = tg.create_group(angle_key(c.angle))
        one.attrs["angle"] = float(c.angle)
        one.attrs["n"] = int(c.n)
        for k in CURVE_FIELDS:
            one.create_dataset(k, data=np.asarray(getattr(c, k), dtype=np.float64))


def _write_isotropy(ig: h5py.Group, iso) -> None:
    ig.create_dataset("angle", data=np.asarray(iso.angles, dtype=np.float64))
    # one value per angle always (NaN without a test: no curve, no delta), so the table's shape is fixed
    delta = iso.isotropic_deviation or {}
    ig.create_dataset("isotropic_deviation", data=np.asarray([delta.get(angle_key(a), np.nan) for a in iso.angles],
                                                             dtype=np.float64))
    ig.create_dataset("fabric_anisotropy",
                      data=np.asarray([iso.specimen_fabric[angle_key(a)].anisotropy for a in iso.angles]))
    ig.attrs["body_fabric_anisotropy"] = iso.body_fabric.anisotropy
    ig.attrs["report"] = json.dumps(iso.to_dict())


def _write_linear(lg: h5py.Group, lin) -> None:
    """/linear: per specimen (angle, stiffness, poisson_ratio, isotropic_deviation), the
    tensor (C, and E, nu by direction) and the whole report as JSON."""
    lg.attrs["platen"] = lin.platen
    if lin.specimens:
        lg.create_dataset("angle", data=np.asarray([s.angle for s in lin.specimens], dtype=np.float64))
        lg.create_dataset("stiffness", data=np.asarray([s.stiffness for s in lin.specimens]))
        lg.create_dataset("poisson_ratio", data=np.asarray([s.poisson_ratio for s in lin.specimens]))
        lg.create_dataset("isotropic_deviation",
                          data=np.asarray([lin.isotropic_deviation[angle_key(s.angle)] for s in lin.specimens]))
    if lin.tensor is not None:
        t = lin.tensor
        tg = lg.create_group("tensor")
        tg.create_dataset("C", data=np.asarray(t.C))
        tg.create_dataset("E", data=np.asarray(t.E))
        tg.create_dataset("nu", data=np.asarray(t.nu))
        tg.create_dataset("direction", data=np.asarray(t.directions))
        for k in ("isotropy_index", "distance_to_isotropic", "bulk", "shear", "volume", "layer", "balance"):
            tg.attrs[k] = float(getattr(t, k))
    lg.attrs["report"] = json.dumps(lin.to_dict())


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
    """A job's HDF5 read back as plain data: bodies by group, curves by angle, the isotropy
    report and the root attributes."""
    out = {"bodies": {}, "test": {}, "isotropy": None, "linear": None}
    with h5py.File(path, "r") as f:
        out["attrs"] = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
        out["scene"] = json.loads(f.attrs["scene"])
        out["bodies"]["latest"] = read_body(f["particles"])
        for st in ("fill", "cure"):
            if st in f and "particles" in f[st]:
                out["bodies"][st] = read_body(f[st]["particles"])
        for k in f.get("specimens", {}):
            out["bodies"][f"specimen/{k}"] = read_body(f["specimens"][k]["particles"])
        for k in f.get("test", {}):
            out["test"][k] = {d: f["test"][k][d][()] for d in f["test"][k]}
        if "isotropy" in f:
            out["isotropy"] = json.loads(f["isotropy"].attrs["report"])
        if "linear" in f:
            out["linear"] = json.loads(f["linear"].attrs["report"])
    return out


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
