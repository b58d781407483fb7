"""Sums of one coordinate over fixed sets of particles (a test's strain layers), read off
the sorted state on the device: a sample reads back one value a set instead of every
position.  Each set is one block (``fire.TILE`` threads on CUDA; on the CPU one thread, so
a set is summed serially in its members' order): a fixed order on either, so the sums are
reproducible run to run."""
import warp as wp

from .spec import KernelSpec


def layer_kernels(spec: KernelSpec, kernel) -> dict:
    """``slot_of(ids, slot)``: slot[ids[i]] = i (where each particle of the body's order sits
    in the sorted state); ``layer_sums(X, slot, members, starts, axes, tb, out)``: out[g] =
    the sum over members[starts[g]:starts[g + 1]] (the body's order) of X[.][axes[g]], float64."""
    vec = spec.vec
    d = wp.float64

    @kernel
    def slot_of(ids: wp.array(dtype=wp.int32), slot: wp.array(dtype=wp.int32)):
        i = wp.tid()
        slot[ids[i]] = i

    @kernel
    def layer_sums(X: wp.array(dtype=vec), slot: wp.array(dtype=wp.int32), members: wp.array(dtype=wp.int32),
                   starts: wp.array(dtype=wp.int32), axes: wp.array(dtype=wp.int32), tb: int,
                   out: wp.array(dtype=d)):
        g, lane = wp.tid()
        a = axes[g]
        acc = d(0.0)
        for q in range(starts[g] + lane, starts[g + 1], tb):
            acc += d(X[slot[members[q]]][a])
        total = wp.tile_sum(wp.tile(acc))
        if lane == 0:
            out[g] = total[0]

    return {"slot_of": slot_of, "layer_sums": layer_sums}
