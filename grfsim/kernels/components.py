"""The pieces of a bond graph on the device: union by hooking roots, then pointer jumping.

The bonds are the list entries ``bond_flags`` marks (``flags[q] = i + 1`` for a bond (i,
nbr[q]), else 0).  Every particle starts as its own root (``parent[i] = i``).  A round hooks,
for each bond whose ends have different roots, the larger root under the smaller
(``atomic_min``), then points every particle at its root.  ``parent`` only ever falls and
``parent[i] <= i``, so the rounds end; they end when no bond joins two roots, and a tree holds
only particles joined by bonds, so the trees are the graph's connected components.  The
partition is unique, so the counts are the same whatever order the threads ran in.

The host reads one flag a round and three counts at the end; nothing over the particles or
the bonds comes back (``grfsim.integrity`` counts the same pieces on the host with scipy).
"""
import warp as wp

# the counts ``tally`` writes (int32 slots)
C_PIECES, C_LARGEST, C_ISOLATED = range(3)


@wp.func
def _root(parent: wp.array(dtype=wp.int32), i: int):
    p = parent[i]
    while parent[p] != p:
        p = parent[p]
    return p


@wp.kernel(enable_backward=False)
def own_roots(parent: wp.array(dtype=wp.int32)):
    i = wp.tid()
    parent[i] = i


@wp.kernel(enable_backward=False)
def hook(flags: wp.array(dtype=wp.int32), nbr: wp.array(dtype=wp.int32), parent: wp.array(dtype=wp.int32),
         changed: wp.array(dtype=wp.int32)):
    q = wp.tid()
    owner = flags[q]
    if owner > 0:
        a = _root(parent, owner - 1)
        b = _root(parent, nbr[q])
        if a != b:
            wp.atomic_min(parent, wp.max(a, b), wp.min(a, b))
            changed[0] = 1


@wp.kernel(enable_backward=False)
def jump(parent: wp.array(dtype=wp.int32)):
    i = wp.tid()
    parent[i] = _root(parent, i)


@wp.kernel(enable_backward=False)
def piece_sizes(parent: wp.array(dtype=wp.int32), size: wp.array(dtype=wp.int32)):
    i = wp.tid()
    wp.atomic_add(size, parent[i], 1)


@wp.kernel(enable_backward=False)
def tally(parent: wp.array(dtype=wp.int32), size: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32)):
    i = wp.tid()
    if parent[i] == i:
        wp.atomic_add(counts, C_PIECES, 1)
        wp.atomic_max(counts, C_LARGEST, size[i])
        if size[i] == 1:
            wp.atomic_add(counts, C_ISOLATED, 1)


def bond_pieces(flags: wp.array, nbr: wp.array, n: int, device, max_rounds: int = 10_000) -> tuple[int, int, int]:
    """(pieces, the largest piece's particles, particles on their own) of the bond graph
    whose bonds are ``flags``' marked entries of ``nbr`` (both int32 arrays of one length,
    on ``device``) over ``n`` particles."""
    if n == 0:
        return 0, 0, 0
    parent = wp.empty(n, dtype=wp.int32, device=device)
    changed = wp.zeros(1, dtype=wp.int32, device=device)
    wp.launch(own_roots, n, inputs=[parent], device=device)
    for _ in range(max_rounds):
        changed.zero_()
        wp.launch(hook, flags.shape[0], inputs=[flags, nbr, parent, changed], device=device)
        wp.launch(jump, n, inputs=[parent], device=device)
        if int(changed.numpy()[0]) == 0:
            break
    else:  # (parent falls every round with a hook, so this bound is never reached)
        raise RuntimeError(f"the bond graph's pieces did not settle in {max_rounds} rounds")
    size = wp.zeros(n, dtype=wp.int32, device=device)
    counts = wp.zeros(3, dtype=wp.int32, device=device)
    wp.launch(piece_sizes, n, inputs=[parent, size], device=device)
    wp.launch(tally, n, inputs=[parent, size, counts], device=device)
    c = counts.numpy()
    return int(c[C_PIECES]), int(c[C_LARGEST]), int(c[C_ISOLATED])
