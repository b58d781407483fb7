"""Where a result came from: the grfsim version and git commit, the versions of Warp, numpy,
h5py and Python, the host and a UTC timestamp (the HDF5 root attributes and the
stress-strain JSON carry them); and the unit of every dataset a job's HDF5 holds."""
from __future__ import annotations

import os
import platform
import socket
import subprocess
import sys
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path

from .version import __version__


@lru_cache(maxsize=1)
def git_commit() -> str:
    """The commit of the checkout grfsim runs from ('+dirty' with uncommitted changes); outside
    a checkout, $GRFSIM_GIT_COMMIT (the image is built with it) or 'unknown'."""
    here = Path(__file__).resolve().parent
    outside = os.environ.get("GRFSIM_GIT_COMMIT") or "unknown"
    try:
        head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=5)
        if head.returncode != 0 or not head.stdout.strip():
            return outside
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no", "--", "."],
                               capture_output=True, text=True, timeout=5)
        return head.stdout.strip() + ("+dirty" if dirty.returncode == 0 and dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return outside


def _version(module: str) -> str:
    try:
        return str(__import__(module).__version__)
    except Exception:  # noqa: BLE001 - an optional or broken package: say so, never fail a write
        return "unknown"


def provenance() -> dict[str, str]:
    """The run's provenance, every value a string."""
    return {"grfsim_version": __version__, "git_commit": git_commit(), "warp_version": _version("warp"),
            "numpy_version": _version("numpy"), "h5py_version": _version("h5py"),
            "python_version": platform.python_version(), "host": socket.gethostname(),
            "platform": f"{sys.platform}-{platform.machine()}",
            "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}


# ---- units ---------------------------------------------------------------------------------------
# in the scene's own consistent units (docs/scene.md, "Units"): L length, M mass, T time; "1" a pure number.
UNITS = {
    "position": "L", "velocity": "L / T", "radius": "L", "attraction_radius": "L", "mass": "M",
    "k_c": "M / T^2", "k_t": "M / T^2", "c_c": "M / T", "c_t": "M / T", "beta": "1 / D0",
    "youngs_modulus": "M / (L T^2)", "poisson_ratio": "1",
    "source_index": "1 (index)", "rejections": "1 (count)", "accepted": "1 (count)",
    "rejections_before": "1 (count)", "step": "1 (count)",
    "kinetic_per_particle": "m0 (D0 omega0)^2", "max_speed": "D0 omega0", "elastic": "M L^2 / T^2",
    "max_force": "k_c D0", "strain": "1", "strain_raw": "1", "strain_wall": "1", "lateral_strain": "1",
    "poisson_ratio": "1", "time": "T", "angle": "degree", "isotropic_deviation": "percent",
    "fabric_anisotropy": "1", "nu": "1", "direction": "1 (unit vector)",
}
STRESS = ("stress", "stiffness", "C", "E")  # stress, and stress per unit strain


def unit_of(name: str, dim: int) -> str | None:
    """The unit of a dataset called ``name`` in a ``dim``-D result (None: not known).  Stress
    is force per length in 2D (per unit depth), per area in 3D."""
    if name in STRESS:
        return "M / T^2 (force per length)" if dim == 2 else "M / (L T^2) (force per area)"
    return UNITS.get(name)
