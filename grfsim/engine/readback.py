"""Small device arrays read back into host buffers made once.

On a GPU ``array.numpy()`` allocates a host array at every call.  A test reads a few small
arrays every sample (the diagnostics, the walls' sums, the strain layers; ~11,000 samples in
the thesis experiment) and the skin rule reads its maxima at every look, so those
allocations cost about as much host time as the copies (bench/RESULTS.md, the thesis
experiment under cProfile).  A ``HostBuffer`` is one pinned host array, filled by a copy and
a wait on the device's stream; on the CPU a read is the array itself, as before.
"""
from __future__ import annotations

import numpy as np
import warp as wp


class HostBuffer:
    """A host twin of a device array of ``shape`` and ``dtype``: ``read(src)`` copies ``src``
    (that shape and dtype, on ``device``) into it and returns it as numpy, valid until the
    next read (callers that keep values copy them)."""

    def __init__(self, shape, dtype, device):
        self.device = wp.get_device(device)
        self.shape = tuple(shape) if isinstance(shape, (tuple, list)) else (int(shape),)
        self.dtype = dtype
        self.host = None if self.device.is_cpu else wp.empty(self.shape, dtype=dtype, device="cpu", pinned=True)

    def fits(self, src: wp.array) -> bool:
        return tuple(src.shape) == self.shape and src.dtype == self.dtype and src.device == self.device

    def read(self, src: wp.array) -> np.ndarray:
        if self.host is None:
            return src.numpy()
        wp.copy(self.host, src)
        wp.synchronize_stream(self.device.stream)
        return self.host.numpy()


def buffer_for(owner, name: str, src: wp.array) -> HostBuffer:
    """The HostBuffer kept on ``owner`` as ``name`` for arrays like ``src`` (made, or made
    again, when ``src``'s shape or device is not the one it has)."""
    buf = getattr(owner, name, None)
    if buf is None or not buf.fits(src):
        buf = HostBuffer(src.shape, src.dtype, src.device)
        setattr(owner, name, buf)
    return buf


def read(owner, name: str, src: wp.array) -> np.ndarray:
    """``src`` read through ``owner``'s HostBuffer ``name`` (see ``buffer_for``)."""
    return buffer_for(owner, name, src).read(src)
