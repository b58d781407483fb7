"""The command line's checks that need no work, made before any stage runs: each problem is
an ``InputError`` naming the flag (exit 2), so a run never ends in a traceback after its work
(an output that cannot be written, a plot format matplotlib does not know), and a cut that
cannot fit in the fill's region is refused before the fill (``cut_fits_region``)."""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from .errors import InputError
from .regions import ROUND_SHAPES, spec_bounds


def positive_int(text: str) -> int:
    """argparse type: an integer of at least 1 (``--seeds``, ``--jobs``)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


def plot_formats() -> dict[str, str]:
    """The file formats matplotlib writes here (extension -> name)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return FigureCanvasAgg(Figure()).get_supported_filetypes()


def check_plot(flag: str, path: str | None) -> None:
    if path is None:
        return
    check_file(flag, path)
    ext = Path(path).suffix.lower().lstrip(".")
    formats = plot_formats()
    if ext not in formats:
        got = f"'.{ext}'" if ext else "no extension"
        raise InputError(flag, f"{path} has {got}: the plot's format is its extension, one of "
                               f"{', '.join(sorted(formats))}")
    problem = _cannot_write(ext)
    if problem:
        raise InputError(flag, f"matplotlib cannot write .{ext} files here ({problem}): use .png or .svg")


def _cannot_write(ext: str) -> str | None:
    """Why a tiny figure cannot be saved as ``ext`` here (pgf needs LaTeX, avif a Pillow
    built with it), or None: the same call as the plot's, milliseconds, before the work."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(0.5, 0.5))
    FigureCanvasAgg(fig)
    fig.add_subplot().plot([0, 1])
    try:
        fig.savefig(io.BytesIO(), format=ext)
    except Exception as e:  # noqa: BLE001 - whatever the backend raises, the format is unusable here
        return str(e).splitlines()[0][:160] if str(e) else type(e).__name__
    return None


def check_file(flag: str, path: str | None) -> None:
    """``path`` can be written as a file: not a folder, its folder creatable and writable."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise InputError(flag, f"{path} is a folder: give a file's path")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(flag, f"{path} exists and cannot be written (permissions)")
    _check_folder(flag, p.parent, path)


def check_folder(flag: str, path: str | None) -> None:
    """``path`` can be used as an output folder: a folder or creatable as one, writable."""
    if path is None:
        return
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(flag, f"{path} is a file, not a folder: give a folder for the results")
    _check_folder(flag, p, path)


def _check_folder(flag: str, folder: Path, shown: str) -> None:
    """The first existing folder up from ``folder`` must be a writable folder (the rest is made)."""
    q = folder if str(folder) else Path(".")
    while not q.exists():
        if q.parent == q:
            break
        q = q.parent
    if q.exists() and not q.is_dir():
        raise InputError(flag, f"cannot make {shown}: {q} is a file, not a folder")
    if q.exists() and not os.access(q, os.W_OK | os.X_OK):
        raise InputError(flag, f"cannot write {shown}: the folder {q} is not writable")


def check_body_path(scene) -> None:
    """A ``fill.path`` must be a readable file (a folder is named as one, in one line)."""
    path = getattr(scene.fill, "path", None)
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise InputError("fill.path", f"{path} is a folder: give the HDF5 file of an earlier result")
    if not p.exists():
        raise InputError("fill.path", f"{path} does not exist: give the HDF5 file of an earlier result")


def cut_fits_region(scene) -> None:
    """Refuse a cut that cannot fit in the fill's region at some angle, before the fill.

    Necessary, not sufficient (the cut itself checks the body it gets): a specimen needs a
    particle centre within ``reach`` (two largest diameters, the cut's corner rule) of each
    corner, and every centre lies in the region, so the rotated rectangle must fit in the
    region grown by ``reach``.  A periodic cell is cut from its tiling (the cut checks it)."""
    f, c = scene.fill, scene.cut
    if c is None or f.method == "body" or f.region.shape == "periodic_box":
        return
    r_max = f.r1 if f.method == "grf" else f.radius
    if r_max is None:  # a close pack by count: its radius is the fill's to find; bound it by the region
        return
    reach = 4.0 * float(r_max)
    hw, hh = c.width / 2, c.height / 2
    half_depth = (c.depth if c.depth is not None else c.width) / 2
    reg = f.region
    for ang in c.angles:
        th = math.radians(ang)
        ex = hw * abs(math.cos(th)) + hh * abs(math.sin(th))  # half extents of the rotated box
        ey = hw * abs(math.sin(th)) + hh * abs(math.cos(th))
        if reg.shape in ROUND_SHAPES:
            half_diag = math.hypot(hw, hh) if reg.shape != "sphere" else math.sqrt(hw**2 + hh**2 + half_depth**2)
            room = reg.radius + reach
            if half_diag > room:
                _too_big(ang, f"its corners lie {half_diag:.6g} from the centre, beyond the region's radius "
                              f"{reg.radius:g} (+ {reach:g}, two largest diameters)")
            continue
        lo, hi = spec_bounds(reg)
        room = [(b - a) / 2 + reach for a, b in zip(lo, hi)]
        if ex > room[0] or ey > room[1]:
            _too_big(ang, f"rotated, it spans {2 * ex:.6g} x {2 * ey:.6g}, more than the region's "
                          f"{hi[0] - lo[0]:.6g} x {hi[1] - lo[1]:.6g} (+ {2 * reach:g})")
    if scene.dimension == 3 and reg.shape in ("box", "cylinder"):
        lo, hi = spec_bounds(reg)
        if half_depth > (hi[2] - lo[2]) / 2 + reach:
            raise InputError("cut.depth", f"the specimens' depth {2 * half_depth:g} is more than the region's "
                                          f"{hi[2] - lo[2]:g} (+ {2 * reach:g}): make cut.depth smaller")


def _too_big(ang, why: str):
    raise InputError("cut.width", f"the {ang:g} degree specimen cannot fit in the fill's region: {why}; make "
                                  "cut.width and cut.height smaller or the region larger (refused before the fill)")
