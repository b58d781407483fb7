"""The device a run uses: Warp's start-up and the choice of ``cpu`` or ``cuda:N``."""
from __future__ import annotations

import ctypes
import os
import sys
import tempfile

import warp as wp

from .errors import InputError

_ready = False
NO_DRIVER = b"Could not find or load the NVIDIA CUDA driver"


def _cuda_driver_loadable() -> bool:
    for name in ("libcuda.so", "libcuda.so.1", "nvcuda.dll"):
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            continue
    return False


def init_warp() -> None:
    """Start Warp once, quietly.  On a machine without a CUDA driver Warp's native start-up
    prints a warning to stderr; the run header already names the device, so that one line
    is dropped (everything else Warp prints still reaches stderr)."""
    global _ready
    if _ready:
        return
    wp.config.log_level = 30
    if _cuda_driver_loadable():
        wp.init()
    else:
        _init_without_driver_warning()
    _ready = True


def _init_without_driver_warning() -> None:
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as err:
        os.dup2(err.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        err.seek(0)
        text = b"".join(line for line in err.read().splitlines(keepends=True) if NO_DRIVER not in line)
    if text:
        os.write(2, text)


def resolve_device(device: str | None = "auto") -> str:
    """``auto`` picks ``cuda:0`` when Warp sees a GPU, else ``cpu``."""
    init_warp()
    if device in (None, "auto"):
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if device == "cuda":
        device = "cuda:0"
    if device != "cpu" and not device.startswith("cuda:"):
        raise InputError("device", f"must be 'auto', 'cpu' or 'cuda:N', got {device!r}")
    if device.startswith("cuda") and not wp.is_cuda_available():
        raise InputError("device", f"{device} requested but Warp sees no CUDA device")
    return device
