"""The cut (SPEC section 5): specimens rotated out of a body."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..body import Body, tile_body
from ..errors import InputError
from ..h5body import read_body, write_body
from ..isotropy import angle_key
from ..scene import Cut


def cut(body: Body, spec: Cut) -> list[Body]:
    """Specimens: rotate the body by each angle about its (mass) centroid and keep the
    particles whose centres lie in a width x height rectangle (3D: x depth box) centred there.
    Specimen coordinates are the rotated ones, centred at the origin (load along y); each
    specimen's ``meta`` holds its ``angle`` and the body indices it came from (``source_index``).
    A periodic body is cut from its tiling about the cell's centre (``grfsim.body.tile_body``):
    a specimen may cross the seams, and must not hold a particle twice."""
    hw, hh = spec.width / 2, spec.height / 2
    reach = 4.0 * float(np.max(body.radius))  # the corner check's: a centre within two diameters
    # every angle's box and corner checks lie inside this circle about the centroid: the
    # rows outside it are left out once, not at every angle
    lim = math.hypot(hw, hh) + 2.0 * reach
    src = None
    if body.cell is not None:
        body, src, c = tile_body(body, lim)
    else:
        m = body.masses()
        c = (body.position * m[:, None]).sum(axis=0) / m.sum()
    p = body.position - c
    near = np.nonzero(p[:, 0] ** 2 + p[:, 1] ** 2 <= lim * lim)[0]
    specimens = [_specimen(body, p, near, ang, spec, reach) for ang in spec.angles]
    return specimens if src is None else [_from_tiling(s, src) for s in specimens]


def _from_tiling(specimen: Body, src: np.ndarray) -> Body:
    """A specimen cut from a periodic body's tiling: its source indices those of the body's
    own particles, each at most once."""
    idx = src[specimen.meta["source_index"]]
    if len(np.unique(idx)) < len(idx):
        raise InputError("cut.width", f"the {specimen.meta['angle']:g} degree specimen is larger than the periodic "
                                      "cell: it would hold a particle and its image; make cut.width and cut.height "
                                      "smaller or the cell larger")
    specimen.meta["source_index"] = idx
    return specimen


def _specimen(body: Body, p: np.ndarray, near: np.ndarray, ang, spec: Cut, reach: float) -> Body:
    hw, hh = spec.width / 2, spec.height / 2
    pn = p[near]
    th = math.radians(ang)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    # a cheap elementwise rotation picks the rows that can matter (in the box, or near a
    # corner, with a margin far above rounding); only those are rotated exactly (1e8-
    # particle bodies: the full rotation and corner distances took most of the cut)
    ax = np.abs(rot[0, 0] * pn[:, 0] + rot[0, 1] * pn[:, 1])
    ay = np.abs(rot[1, 0] * pn[:, 0] + rot[1, 1] * pn[:, 1])
    tol = 1e-9 * (1.0 + hw + hh + reach)
    box = (ax <= hw + tol) & (ay <= hh + tol)
    corner = (np.abs(ax - hw) <= reach + tol) & (np.abs(ay - hh) <= reach + tol)
    del ax, ay
    rows = near[box | corner]
    q = p[rows].copy()
    q[:, :2] = p[rows, :2] @ rot.T
    keep = (np.abs(q[:, 0]) <= hw) & (np.abs(q[:, 1]) <= hh)
    if body.dim == 3:
        depth = spec.depth if spec.depth is not None else spec.width
        keep &= np.abs(q[:, 2]) <= depth / 2
    _check_fits(q, reach, spec, ang, p)
    idx = rows[keep]
    if idx.size < 2:
        raise InputError("cut.width", f"the {ang} degree specimen holds {int(idx.size)} particles: "
                                      "cut.width and cut.height must fit inside the body")
    v = body.velocity[idx].copy()
    v[:, :2] = body.velocity[idx, :2] @ rot.T
    sel = np.zeros(body.n, dtype=bool)
    sel[idx] = True
    return subset(body, sel, q[keep], v, {"angle": float(ang), "source_index": idx})


def _check_fits(q: np.ndarray, reach: float, spec: Cut, ang: float, p: np.ndarray) -> None:
    """A specimen is a full rectangle only if the body covers its corners: each corner needs
    a particle centre within two largest diameters (``q``: at least every rotated centre that
    near; ``p``: the body's centred positions, for the message)."""
    hw, hh = spec.width / 2, spec.height / 2
    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        d = np.hypot(q[:, 0] - sx * hw, q[:, 1] - sy * hh)
        if d.size == 0 or float(d.min()) > reach:
            extent = np.ptp(p[:, :2], axis=0)
            raise InputError("cut.width", f"the {ang:g} degree specimen's corner ({sx * hw:g}, {sy * hh:g}) lies "
                                          f"outside the body (it spans about {extent[0]:.4g} x {extent[1]:.4g}): "
                                          "make cut.width and cut.height smaller")


def subset(body: Body, keep: np.ndarray, position: np.ndarray, velocity: np.ndarray, meta: dict) -> Body:
    """The particles ``keep`` (a mask) of ``body``, at the given positions and velocities."""
    return replace(body.take(keep), position=position, velocity=velocity, meta=meta)


# ---- the cut as a pipeline stage (grfsim.stages.STAGES) -------------------------------------------
def run_cut(job) -> None:
    job.result.specimens = cut(job.result.body, job.scene.cut)


def write_cut(f, res) -> None:
    """/specimens/<angle>: each specimen's body, the body indices it came from, its angle."""
    sg = f.create_group("specimens")
    for s in res.specimens:
        one = sg.create_group(angle_key(s.meta["angle"]))
        write_body(one.create_group("particles"), s)
        one.create_dataset("source_index", data=np.asarray(s.meta["source_index"], dtype=np.int64))
        one.attrs["angle"] = float(s.meta["angle"])


def read_cut(f, name: str, out: dict) -> None:
    """/specimens back: each specimen's body, as ``out['bodies']['specimen/<angle>']``."""
    for k in f.get("specimens", {}):
        out["bodies"][f"specimen/{k}"] = read_body(f["specimens"][k]["particles"])


def cut_line(res) -> str:
    return "specimens: " + ", ".join(f"{s.meta['angle']:g} deg {s.n}" for s in res.specimens)
