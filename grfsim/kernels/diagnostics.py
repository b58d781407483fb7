"""Diagnostics of a state: energies, momentum, the largest speed, contacts and the closest
pair, summed in float64."""
import warp as wp

from .pair import PairLaw
from .spec import (CONTACT_WIDTHS, N_SUMS, SUM_CONTACTS, SUM_ELASTIC_PAIRS, SUM_ELASTIC_WALLS, SUM_KINETIC, KernelSpec, lists_struct,
                   material_struct, walls_struct)
from .walls import WallLaw


def diagnostics_kernel(spec: KernelSpec, law: PairLaw, walls_law: WallLaw, kernel):
    s, vec, dim = spec.scalar, spec.vec, spec.dim
    Material = material_struct(spec.dtype)
    Walls = walls_struct(spec.dim, spec.dtype)
    Lists = lists_struct()
    NW = spec.n_walls
    NWL = walls_law.per_particle
    d = wp.float64
    d4 = wp.types.vector(4, d)
    width = s(CONTACT_WIDTHS)

    @wp.func
    def pair_sums(i: int, lane: int, lanes: int, xi: vec, ri: s, X: wp.array(dtype=vec), lists: Lists,
                  m: Material) -> wp.vec3d:
        """Over i's list entries lane, lane + lanes, ...: (elastic energy of the pairs,
        contacts: gap under CONTACT_WIDTHS band widths, the closest D / (r_i + r_j): 1e300
        with none)."""
        e = d(0.0)
        contacts = int(0)
        closest = d(1e300)
        near = wp.static(law.seam)(m, xi)
        q0 = lists.start[i]
        for q in range(q0 + lane, q0 + lists.count[i], lanes):
            j = lists.nbr[q]
            D = wp.length(wp.static(law.separation)(m, near, xi, X[j]))
            rs = ri + m.radius[j]
            Rs = wp.static(law.attraction_sum)(m, i, j, rs)
            beta = wp.static(law.beta)(m.beta, m.beta0, i, j)
            Dc = wp.static(law.range)(rs, Rs, beta)
            if D < rs + width / beta:
                contacts += 1
            closest = wp.min(closest, d(D / rs))
            if D < Dc:
                pm = wp.static(law.material)(m, i, j)
                pmd = d4(d(pm[0]), d(pm[1]), d(pm[2]), d(pm[3]))
                e += wp.static(law.energy)(d(D), d(Dc), d(beta), d(rs), d(Rs), pmd)
        return wp.vec3d(e, d(contacts), closest)

    @kernel
    def diagnostics(X: wp.array(dtype=vec), V: wp.array(dtype=vec), lists: Lists, m: Material, walls: Walls,
                    clock: wp.array(dtype=d), n_rows: int, slots: int, lanes: int, out: wp.array(dtype=d, ndim=2)):
        """Into column (i lanes + lane) % slots of ``out`` (columns spread the atomics: one
        address for every particle's sum serialised them on a GPU), per body (an ensemble's: row b = m.body[i],
        else 0): rows b N_SUMS + k the sums, N_SUMS n_rows + 3 b + c the momentum, (N_SUMS + 3)
        n_rows + b the largest squared speed, (N_SUMS + 4) n_rows + b the closest pair.  Thread
        (i, lane) takes particle i's list entries lane, lane + lanes, ... (the pair energies'
        float64 erf and exp are a long chain a particle: split, they overlap), lane 0 its
        own terms too."""
        i, lane = wp.tid()
        col = (i * lanes + lane) % slots
        b = int(0)
        if wp.static(spec.bodies):
            b = m.body[i]
        t = s(clock[b])
        row = b * wp.static(N_SUMS)
        xi = X[i]
        vi = V[i]
        ri = m.radius[i]
        if lane == 0:
            mi = d(wp.static(law.own_mass)(m.mass, m.mass0, i))
            v2 = d(wp.length_sq(vi))
            wp.atomic_add(out, row + wp.static(SUM_KINETIC), col, d(0.5) * mi * v2)
            wp.atomic_max(out, wp.static(N_SUMS + 3) * n_rows + b, col, v2)
            for c in range(wp.static(dim)):
                wp.atomic_add(out, wp.static(N_SUMS) * n_rows + 3 * b + c, col, mi * d(vi[c]))
        ec = pair_sums(i, lane, lanes, xi, ri, X, lists, m)
        wp.atomic_add(out, row + wp.static(SUM_ELASTIC_PAIRS), col, d(0.5) * ec[0])  # each pair is seen from both sides
        wp.atomic_add(out, row + wp.static(SUM_CONTACTS), col, d(0.5) * ec[1])
        wp.atomic_min(out, wp.static(N_SUMS + 4) * n_rows + b, col, ec[2])
        if wp.static(NW > 0):
            if lane == 0:
                kc = wp.static(law.own_k_c)(m.k_c, m.k_c0, i)
                w0 = wp.static(walls_law.first)(m, i)
                for wl in range(wp.static(NWL)):
                    sk = wp.static(walls_law.spring)(xi, ri, kc, w0 + wl, walls, t)
                    if sk[0] > s(0.0):
                        wp.atomic_add(out, row + wp.static(SUM_ELASTIC_WALLS), col,
                                      d(0.5) * d(sk[1]) * d(sk[0]) * d(sk[0]))

    return diagnostics
