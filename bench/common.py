"""What every benchmark shares: grfsim on the path, the device's name, the commit measured,
a record's provenance, and JSON written atomically.

    from common import commit, device_name, provenance, write_json
"""
from __future__ import annotations

import datetime
import os
import platform
import shlex
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import warp as wp  # noqa: E402

from grfsim.io import write_json as _write_json  # noqa: E402


def device_name(device: str) -> str:
    """The GPU's name, or the CPU's model name."""
    if device.startswith("cuda"):
        return wp.get_device(device).name
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "cpu"


def commit() -> str:
    """The commit measured: $GRFSIM_COMMIT (set it where there is no git history, e.g. the GPU
    machine), else git's."""
    if os.environ.get("GRFSIM_COMMIT"):
        return os.environ["GRFSIM_COMMIT"]
    try:
        return subprocess.check_output(["git", "rev-parse", "--short", "HEAD"], text=True, cwd=HERE,
                                       stderr=subprocess.DEVNULL).strip()
    except Exception:
        return "unknown"


def provenance(device: str) -> dict:
    """Date, device, commit and command of a measurement (what bench/RESULTS.md records)."""
    return {"date": datetime.date.today().isoformat(), "device": device_name(device), "commit": commit(),
            "command": "python " + " ".join(shlex.quote(a) for a in sys.argv)}


def write_json(path: str, doc: dict) -> None:
    """``doc`` to ``path`` (temporary file, then rename)."""
    _write_json(path, doc)
