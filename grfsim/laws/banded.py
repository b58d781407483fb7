"""The banded (Boscovich) contact law, SPEC sections 1 and 8: a patchwork of bands
``f = sum_r (k_r g + c_r g') band(D; e_r, e_r+1)`` (eq. 5-9), its energy, its Hessian, its
largest slope for the step rule and its stiffest pair for the units.  Pair constants mix in
series (eq. 12, ``grfsim.laws.mixing``).

The engine side (``kernel_funcs``) is Warp code generated per ``KernelSpec``; the Hessian
side (``hessian_pair``) is a float64 Warp function of the same force with the full erf; the
step and unit bounds are numpy on the host.
"""
import functools
import math

import numpy as np
import warp as wp

from ..kernels.spec import BAND_TAIL, KernelSpec
from .mixing import largest_pair_constant, series as np_series, series_func

# the dashpot network of c_c, c_t bounds the step (timestep.network_damping_rate)
NETWORK_DAMPING = True
NAME = "banded"
SQRT_PI = 1.7724538509055159
LAW_FIELDS = ("k_c", "k_t", "c_c", "c_t")  # a band's k may name any of these (bands.py)
CONSTANT = 4  # Hessian law kind: a pair constant (user stiffness)
EDGE_CODES = {"zero": 0, "contact": 1, "attraction": 2}


def default_force(body):
    """Banded bilinear (eq. 8-9), with the tensile band when the body has one, and dashpots
    when it has damping."""
    from ..bands import BandedForce

    force = BandedForce.bilinear(tension=body.has_tension)
    damped = any(np.any(np.asarray(body.material(c)) > 0) for c in ("c_c", "c_t"))
    return force if damped else force.without_damping()


# ---- the engine's Warp functions -----------------------------------------------------------

def edge_func(base: str, scale: float, s):
    """Edge distance of a pair from its contact (r_i + r_j) and attraction (R_i + R_j) sums."""
    c = s(scale)
    if base == "zero":
        @wp.func
        def edge(rs: s, Rs: s) -> s:
            return s(0.0)
    elif base == "contact":
        @wp.func
        def edge(rs: s, Rs: s) -> s:
            return wp.static(c) * rs
    else:
        @wp.func
        def edge(rs: s, Rs: s) -> s:
            return wp.static(c) * Rs
    return edge


def coef_func(ref, s, v4):
    """A law coefficient: a pair material value (component of pm) or a constant."""
    comp = {"k_c": 0, "k_t": 1, "c_c": 2, "c_t": 3}
    if ref is None:
        @wp.func
        def coef(pm: v4) -> s:
            return s(0.0)
    elif ref[0] == "f":
        idx = comp[ref[1]]

        @wp.func
        def coef(pm: v4) -> s:
            return pm[wp.static(idx)]
    else:
        val = s(ref[1])

        @wp.func
        def coef(pm: v4) -> s:
            return wp.static(val)
    return coef


@functools.lru_cache(maxsize=None)
def erf_func(dtype: str, tails: bool):
    """erf, or erf with its tails cut where it rounds to +-1 in this precision:
    erfc(6) = 2e-17 is under half a float64 ulp of 1, erfc(4) = 1.5e-8 under half a float32
    ulp, so the cut changes no result; most pairs sit far from a band edge."""
    s = wp.float64 if dtype == "float64" else wp.float32
    T = 6.0 if dtype == "float64" else 4.0
    if not tails:
        @wp.func
        def erf_full(x: s) -> s:
            return wp.erf(x)
        return erf_full

    @wp.func
    def erf_cut(x: s) -> s:
        if x >= s(T):
            return s(1.0)
        if x <= s(-T):
            return s(-1.0)
        return wp.erf(x)
    return erf_cut


def band_chain(spec: KernelSpec, r: int):
    """f-sum of bands r..p-1 and erf at edge r, as a vec2 (recursion unrolls the patchwork)."""
    s = spec.scalar
    erf = erf_func(spec.dtype, spec.erf_tails == "all" or (spec.erf_tails == "zero" and spec.edges[r][0] == "zero"))
    v2 = wp.types.vector(2, s)
    v4 = wp.types.vector(4, s)
    edge = edge_func(*spec.edges[r], s)
    p = len(spec.laws)
    if r == p:
        @wp.func
        def link(D: s, beta: s, rs: s, Rs: s, g: s, gd: s, pm: v4) -> v2:
            e = wp.static(erf)(beta * (D - wp.static(edge)(rs, Rs)))
            return v2(s(0.0), e)
        return link
    nxt = band_chain(spec, r + 1)
    kf = coef_func(spec.laws[r][0], s, v4)
    cf = coef_func(spec.laws[r][1], s, v4)
    damped = spec.laws[r][1] is not None

    @wp.func
    def link(D: s, beta: s, rs: s, Rs: s, g: s, gd: s, pm: v4) -> v2:
        e = wp.static(erf)(beta * (D - wp.static(edge)(rs, Rs)))
        rest = wp.static(nxt)(D, beta, rs, Rs, g, gd, pm)
        law = wp.static(kf)(pm) * g
        if wp.static(damped):
            law = law + wp.static(cf)(pm) * gd
        return v2(law * s(0.5) * (e - rest[1]) + rest[0], e)
    return link


def energy_chain(spec: KernelSpec, r: int):
    """Elastic energy of bands r..p-1 for one pair (float64), exact for erf bands.

    U(D) = int_{Dc}^{D} f_el(s) ds with f_el = sum_r k_r (s - rs) band_r(s) and Dc the end of
    the pair's range, so that dU/dD = f (positive f attracts) and U(Dc) = 0.  Uses
    H(s; e) = int (s - rs) erf(beta (s - e)) ds
            = (u^2/2 - 1/(4 beta^2)) erf(beta u) + u exp(-beta^2 u^2)/(2 beta sqrt(pi))
              + (e - rs) (u erf(beta u) + exp(-beta^2 u^2)/(beta sqrt(pi))),   u = s - e.
    """
    d = wp.float64
    v4 = wp.types.vector(4, d)
    p = len(spec.laws)
    if r == p:
        @wp.func
        def link(D: d, Dc: d, beta: d, rs: d, Rs: d, pm: v4) -> d:
            return d(0.0)
        return link
    a_edge = edge_func(*spec.edges[r], d)
    b_edge = edge_func(*spec.edges[r + 1], d)
    kf = coef_func(spec.laws[r][0], d, v4)
    nxt = energy_chain(spec, r + 1)

    @wp.func
    def link(D: d, Dc: d, beta: d, rs: d, Rs: d, pm: v4) -> d:
        a = wp.static(a_edge)(rs, Rs)
        b = wp.static(b_edge)(rs, Rs)
        k = wp.static(kf)(pm)
        du = (H(D, a, rs, beta) - H(D, b, rs, beta)) - (H(Dc, a, rs, beta) - H(Dc, b, rs, beta))
        return d(0.5) * k * du + wp.static(nxt)(D, Dc, beta, rs, Rs, pm)
    return link


@wp.func
def H(x: wp.float64, e: wp.float64, rs: wp.float64, beta: wp.float64) -> wp.float64:
    u = x - e
    ef = wp.erf(beta * u)
    ex = wp.exp(-beta * beta * u * u)
    sp = wp.float64(1.7724538509055159)  # sqrt(pi)
    t1 = (wp.float64(0.5) * u * u - wp.float64(0.25) / (beta * beta)) * ef + u * ex / (wp.float64(2.0) * beta * sp)
    t2 = (e - rs) * (u * ef + ex / (beta * sp))
    return t1 + t2


def used_fields(spec: KernelSpec) -> set:
    """The material fields the scene's bands read."""
    return {ref[1] for law in spec.laws for ref in law if ref is not None and ref[0] == "f"}


def kernel_funcs(spec: KernelSpec, use: dict, Material) -> dict:
    """The law's per-pair Warp functions (``kernels.pair.PairLaw`` documents them):
    material(m, i, j) -> vec4 (k_c, k_t, c_c, c_t) in series; beta(arr, v0, i, j) -> the
    pair's beta; range(rs, Rs, beta) -> the last edge + BAND_TAIL / beta; chain(D, beta, rs,
    Rs, g, g', pm) -> vec2 (f, erf at edge 0); energy(D, Dc, beta, rs, Rs, pm) (float64).
    ``use``: which material fields are read (walls included)."""
    s = spec.scalar
    v4 = wp.types.vector(4, s)
    U = spec.uniform
    pair_k_c = series_func("k_c" in U, s)
    pair_k_t = series_func("k_t" in U, s)
    pair_c_c = series_func("c_c" in U, s)
    pair_c_t = series_func("c_t" in U, s)
    top = edge_func(*spec.edges[-1], s)
    tail = s(BAND_TAIL)

    @wp.func
    def pair_material(m: Material, i: int, j: int) -> v4:
        pm = v4()
        if wp.static(use["k_c"]):
            pm[0] = wp.static(pair_k_c)(m.k_c, m.k_c0, i, j)
        if wp.static(use["k_t"]):
            pm[1] = wp.static(pair_k_t)(m.k_t, m.k_t0, i, j)
        if wp.static(use["c_c"]):
            pm[2] = wp.static(pair_c_c)(m.c_c, m.c_c0, i, j)
        if wp.static(use["c_t"]):
            pm[3] = wp.static(pair_c_t)(m.c_t, m.c_t0, i, j)
        return pm

    @wp.func
    def pair_range(rs: s, Rs: s, beta: s) -> s:
        return wp.static(top)(rs, Rs) + tail / beta

    return {"material": pair_material, "beta": series_func("beta" in U, s), "range": pair_range,
            "chain": band_chain(spec, 0), "energy": energy_chain(spec, 0)}


def spec_parts(body, force, units) -> dict:
    """The KernelSpec's law part: band edges, and each band's (k, c) as a material field or
    a non-dimensional constant."""
    def ref(x, kind):
        if x is None:
            return None
        if isinstance(x, str):
            return ("f", x)
        return ("v", float(x) / (units.stiffness if kind == "k" else units.damping))

    return {"edges": tuple((e.base, e.scale) for e in force.edges),
            "laws": tuple((ref(b.k, "k"), ref(b.c, "c")) for b in force.bands)}


# ---- the Hessian's f(D) and df/dD (float64, full erf) --------------------------------------

@wp.func
def edge_at(base: int, scale: wp.float64, rs: wp.float64, Rs: wp.float64) -> wp.float64:
    """An edge's distance from a pair's contact (r_i + r_j) and attraction (R_i + R_j) sums."""
    if base == 1:
        return scale * rs
    if base == 2:
        return scale * Rs
    return wp.float64(0.0)


@wp.func
def series(a: wp.float64, b: wp.float64) -> wp.float64:
    """1/k = 1/a + 1/b (eq. 12); 0 when either is 0, as the engine does."""
    out = wp.float64(0.0)
    if a + b > wp.float64(0.0):
        out = a * b / (a + b)
    return out


@wp.func
def hessian_pair(D: wp.float64, rs: wp.float64, Rs: wp.float64, b: wp.float64, i: int, j: int,
                 fields: wp.array(dtype=wp.float64, ndim=2), edge_base: wp.array(dtype=int),
                 edge_scale: wp.array(dtype=wp.float64), law_kind: wp.array(dtype=int),
                 law_value: wp.array(dtype=wp.float64)) -> wp.vec2d:
    """(f, df/dD) of the elastic banded force of one pair (D, rs, Rs in D0; k's in the user's
    stiffness): f = sum_r k_r g B_r, df/dD = sum_r k_r (B_r + g B_r'), B_r' = (beta /
    sqrt(pi)) [exp(-beta^2 (D - e_r)^2) - exp(-beta^2 (D - e_r+1)^2)] (SPEC section 8)."""
    g = D - rs
    u = D - edge_at(edge_base[0], edge_scale[0], rs, Rs)
    Ea = wp.erf(b * u)
    Ga = wp.exp(-b * b * u * u)
    f = wp.float64(0.0)
    dfdD = wp.float64(0.0)
    for r in range(law_kind.shape[0]):
        u = D - edge_at(edge_base[r + 1], edge_scale[r + 1], rs, Rs)
        Eb = wp.erf(b * u)
        Gb = wp.exp(-b * b * u * u)
        kind = law_kind[r]
        k = law_value[r]
        if kind < wp.static(CONSTANT):
            k = series(fields[kind, i], fields[kind, j])
        band = wp.float64(0.5) * (Ea - Eb)
        dband = (b / wp.float64(SQRT_PI)) * (Ga - Gb)
        f += k * g * band
        dfdD += k * (band + g * dband)
        Ea = Eb
        Ga = Gb
    return wp.vec2d(f, dfdD)


def law_arrays(force):
    """A force's bands as the Hessian kernel's arrays: (kinds, values, edge bases, scales)."""
    kinds, values = [], []
    for b in force.bands:
        if isinstance(b.k, str):
            kinds.append(LAW_FIELDS.index(b.k))
            values.append(0.0)
        else:
            kinds.append(CONSTANT)
            values.append(float(b.k))
    bases = [EDGE_CODES[e.base] for e in force.edges]
    scales = [float(e.scale) for e in force.edges]
    return kinds, values, bases, scales


# ---- the step rule and the units (host, numpy) ---------------------------------------------

def stiffest_pair(body, wall_stiffness=(), uses_tension: bool = True) -> float:
    """max k_ij over particle pairs (k_c, k_t) and particle-wall contacts (user units)."""
    k = largest_pair_constant(body.k_c)
    if uses_tension:
        k = max(k, largest_pair_constant(body.k_t))
    kc_max = float(np.max(body.k_c))
    for kw in wall_stiffness:
        k = max(k, kc_max if kw is None else float(np_series(kc_max, kw)))
    return k


def _pair_value(body, value, scale: float) -> float:
    """Largest pair value of a band law's k (a material field in series, or a constant)."""
    if isinstance(value, str):
        return largest_pair_constant(body.material(value)) / scale
    return float(value) / scale


def slope_ratio(body, force, units) -> float:
    """How much stiffer the banded force can be than the thesis's step rule assumes:
    band_slope_bound(sharp=True) over the same bound with the beta-growing terms left out and
    the largest k taken as the material's (what omega0 is built on: 1/2, non-dimensional).
    1 for the bilinear model at any beta; above 1 for a stiffening edge away from contact or
    a band constant stiffer than the material."""
    return max(1.0, band_slope_bound(body, force, units) / band_slope_bound(body, force, units, sharp=False))


def band_slope_bound(body, force, units, sharp: bool = True) -> float:
    """Upper bound of the slope df/dD of the banded pair force (non-dimensional stiffness).

    f = sum_r k_r g B_r(D), g = D - (r_i + r_j), B_r = (E_r - E_r+1) / 2, E_e = erf(beta (D - e)):
        df/dD = sum_r k_r B_r + g sum_e dk_e (beta / sqrt(pi)) exp(-beta^2 (D - e)^2),
    dk_e = k(band starting at e) - k(band ending at e).  The first sum is at most max_r k_r.
    Near edge e, g = g_e + u and the edge's term is at most
        max(0, g_e dk_e) beta / sqrt(pi) + 0.242 |dk_e|     (max |u| beta exp(-beta^2 u^2) = e^-1/2 / sqrt 2).
    Only an edge away from contact where the force steps up in the restoring sense
    (g_e dk_e > 0) grows with beta.  The bilinear model has none: at contact g_e = 0 (a
    bounded 0.242 |k_c - k_t|), at the attraction edge the tension ends (g_e > 0, dk < 0:
    softening, and a pair just inside is pulled away from the edge, so none rests there).
    Summed over edges (an upper bound when edges are close).  ``sharp=False``: without the
    beta-growing terms, with the material's stiffest pair (1/2) as the largest k."""
    u = units
    ks = [_pair_value(body, b.k, u.stiffness) for b in force.bands]
    r = np.asarray(body.radius, np.float64) / u.D0
    R = np.broadcast_to(np.asarray(body.attraction_radii(), np.float64) / u.D0, r.shape)
    beta = largest_pair_constant(body.beta)  # the kernels' pair beta: the series value, largest over pairs
    bound = max(ks) if sharp else 0.5
    for e_idx, edge in enumerate(force.edges):
        k_in = ks[e_idx - 1] if e_idx > 0 else 0.0
        k_out = ks[e_idx] if e_idx < len(ks) else 0.0
        dk = k_out - k_in
        if edge.base == "zero":
            g = -2.0 * r  # pairs of equal particles: the extremes of g_e over the body
        elif edge.base == "contact":
            g = (edge.scale - 1.0) * 2.0 * r
        else:
            g = edge.scale * 2.0 * R - 2.0 * r
        steep = max(0.0, float(np.max(g * dk))) if sharp else 0.0
        bound += steep * beta / math.sqrt(math.pi) + 0.242 * abs(dk)
    return bound


def hessian_inputs(body, force, D0: float, arr, device):
    """The Hessian kernel's inputs: ((attraction, beta, top edge) for the pair list, and the
    law's arrays: attraction R_i and beta (D0 units), the material fields, the bands)."""
    n = body.n
    attraction = arr(body.attraction_radii() / D0)
    beta = arr(np.broadcast_to(body.beta, (n,)))
    fields = arr(np.stack([np.broadcast_to(np.asarray(body.material(f), np.float64), (n,)) for f in LAW_FIELDS]))
    kinds, values, bases, scales = law_arrays(force)
    top = (force.edges[-1].base, force.edges[-1].scale)
    args = [attraction, beta, fields, wp.array(bases, dtype=int, device=device), arr(scales),
            wp.array(kinds, dtype=int, device=device), arr(values)]
    return (attraction, beta, top), args


def damping_rate(body, force, units) -> float:
    """The law's own dashpot decay rate beyond the c_c, c_t bound ``timestep`` takes: 0."""
    return 0.0


def contact_beta(body) -> np.ndarray:
    """(n,) each particle's band sharpness for the contact rule (grfsim.contacts: a gap under
    CONTACT_WIDTHS / beta_ij is a contact): the material's beta, per D0."""
    return np.broadcast_to(np.asarray(body.beta, dtype=np.float64), (body.n,))


def reach_tail(body) -> float:
    """How far past its last edge a pair's force reaches (D0): the pair beta is a series
    value, >= beta_min / 2, so the widest tail is BAND_TAIL / (beta_min / 2)."""
    return BAND_TAIL / (body.least_beta() / 2.0)
