"""Means of one coordinate over fixed sets of a simulation's particles, summed on the device
(``kernels/layers.py``): a compression test's strain layers, read each sample without
bringing every position back to the host (at 10x the thesis's body that copy and its host
arithmetic took longer than the steps between two samples)."""
from __future__ import annotations

import numpy as np
import warp as wp

from ..kernels import fire as blocks
from . import readback

# members a block sums on a GPU: one block a layer left most of the GPU idle (4 blocks a
# specimen; 0.11 ms at 2e5 particles, bench/RESULTS.md "the device's own work in a sample")
MEMBERS_A_BLOCK = 1024


def members_a_block(device, size: int) -> int:
    """On the CPU a set is one block, summed in its members' order (bit for bit as ever);
    on a GPU, blocks of MEMBERS_A_BLOCK, their sums added on the host in a fixed order."""
    return max(1, size) if str(device).startswith("cpu") else MEMBERS_A_BLOCK


class LayerMeans:
    """``sets``: [(indices (the simulation's particle order), axis)], ``scale``: (n_sets,)
    the length unit of each set's particles (an ensemble's bodies each have their own D0).
    ``means()``: (n_sets,) the mean coordinate of each set, in the user's length unit."""

    def __init__(self, sim, sets: list, scale):
        state = sim.state
        self.state, self.device = state, state.device
        sizes = np.array([len(ix) for ix, _ in sets], dtype=np.int64)
        if np.any(sizes == 0):
            raise ValueError("a layer has no particles")
        members = np.concatenate([np.asarray(ix, dtype=np.int32) for ix, _ in sets])
        # blocks: each set cut into runs of members_a_block members, each run a block
        starts, axes, self.first_block = [], [], []
        at = 0
        for (ix, axis), size in zip(sets, sizes):
            step = members_a_block(self.device, int(size))
            self.first_block.append(len(starts))
            for a in range(0, int(size), step):
                starts.append(at + a)
                axes.append(axis)
            at += int(size)
        starts.append(at)
        dev = self.device
        self.members = wp.array(members, dtype=wp.int32, device=dev)
        self.starts = wp.array(np.array(starts, dtype=np.int32), dtype=wp.int32, device=dev)
        self.axes = wp.array(np.array(axes, dtype=np.int32), dtype=wp.int32, device=dev)
        self.slot = wp.zeros(state.n, dtype=wp.int32, device=dev)
        self.sums = wp.zeros(len(axes), dtype=wp.float64, device=dev)
        self.factor = np.asarray(scale, dtype=np.float64) / sizes

    def means(self) -> np.ndarray:
        st, k, dev = self.state, self.state.k, self.device
        wp.launch(k.slot_of, st.n, inputs=[st.ids, self.slot], device=dev)  # (the lists' builds re-sort the state)
        tb = blocks.block_size(dev)
        wp.launch(k.layer_sums, (self.sums.shape[0], tb), inputs=[st.x, self.slot, self.members, self.starts,
                                                                   self.axes, tb, self.sums], block_dim=tb, device=dev)
        return np.add.reduceat(readback.read(self, "_host", self.sums), self.first_block) * self.factor
