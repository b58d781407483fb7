"""The pair network's operator on the device: the step rule's stability and damping bounds
(``engine.network``) by power iteration over the neighbour lists instead of a host pair
search (``engine.timestep``: at 100x the thesis's body the host's bound took 1.4-5.5 s of a
4-10 s FIRE cure).

``network_apply`` is y = M^-1/2 W M^-1/2 w, W = sum over pairs of w_ij n n^T (e_i - e_j)
(e_i - e_j)^T for the pairs with D < R_i + R_j + reach_tail (the attraction radii and twice
the band's tail: ``timestep._network_pairs``'s reach), w_ij the pair's weight:
- stiffness: max(k_c, k_t) + 0.242 |k_c - k_t| (series values, ``timestep.network_frequency``);
- damping: max(c_c, c_t) (series, ``timestep.network_damping_rate``).
Full lists: each particle sums its own row, so no atomics.
"""
import warp as wp

from .spec import KernelSpec, lists_struct, material_struct

STIFFNESS, DAMPING = 0, 1  # network_apply's weight


def network_kernels(spec: KernelSpec, law, kernel) -> dict:
    s, vec = spec.scalar, spec.vec
    Material = material_struct(spec.dtype)
    Lists = lists_struct()

    @kernel
    def network_apply(X: wp.array(dtype=vec), lists: Lists, m: Material, W: wp.array(dtype=vec), scale: s,
                      reach_tail: s, weight: int, Y: wp.array(dtype=vec)):
        """Y = M^-1/2 W M^-1/2 (scale W), non-dimensional (m0, D0, the units' k or c)."""
        i = wp.tid()
        xi = X[i]
        ri = m.radius[i]
        near = wp.static(law.seam)(m, xi)
        ui = scale * W[i] / wp.sqrt(wp.static(law.own_mass)(m.mass, m.mass0, i))
        y = vec()
        q0 = lists.start[i]
        for q in range(q0, q0 + lists.count[i]):
            j = lists.nbr[q]
            d = wp.static(law.separation)(m, near, xi, X[j])
            D = wp.length(d)
            if D > s(0.0) and D < wp.static(law.attraction_sum)(m, i, j, ri + m.radius[j]) + reach_tail:
                n = d / D
                pm = wp.static(law.material)(m, i, j)
                w = s(0.0)
                if weight == STIFFNESS:
                    w = wp.max(pm[0], pm[1]) + s(0.242) * wp.abs(pm[0] - pm[1])
                else:
                    w = wp.max(pm[2], pm[3])
                uj = scale * W[j] / wp.sqrt(wp.static(law.own_mass)(m.mass, m.mass0, j))
                y = y + w * wp.dot(n, ui - uj) * n
        Y[i] = y / wp.sqrt(wp.static(law.own_mass)(m.mass, m.mass0, i))

    return {"network_apply": network_apply}
