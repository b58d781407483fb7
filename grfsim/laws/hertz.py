"""The Hertz contact law, SPEC section 11: a normal force F = (4/3) E* sqrt(R*) delta^(3/2)
in contact (overlap delta = r_i + r_j - D > 0), none out of it, with 1/E* = (1 - nu_i^2)/E_i
+ (1 - nu_j^2)/E_j (the series rule on E' = E / (1 - nu^2), ``grfsim.laws.mixing``) and
1/R* = 1/r_i + 1/r_j; its energy (8/15) E* sqrt(R*) delta^(5/2); its stiffness dF/d delta =
2 E* sqrt(R* delta).  Damping (Tsuji type): a dashpot c = alpha(e) sqrt(mu k(delta)),
mu = m_i m_j / (m_i + m_j), which gives one restitution coefficient e at every impact
speed; alpha(e) is solved from the law's own impact equation (``alpha_for``).

Units (SPEC section 2 with k = dF/d delta at the reference overlap delta_ref = ``overlap``
D0, the largest overlap expected): D0 = min(2 r_i), m0 = min(m_i), omega0 = sqrt(2 k_max /
m0), k_max = 2 E*_max sqrt(R*_max delta_ref).  The engine carries E' in m0 omega0^2 / D0.
docs/contact_laws.md.
"""
import functools
import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..bands import CONTACT, ZERO
from ..kernels.spec import KernelSpec
from .mixing import largest_pair_constant, series as np_series, series_func

# no c_c, c_t network: a pair's dashpot bound (damping_rate) is the step's
NETWORK_DAMPING = False
NAME = "hertz"
# the pair's "band sharpness" the kernels' contact rule reads (a contact is a gap under
# CONTACT_WIDTHS / beta): a Hertz contact is an overlap, so a width of 1e-30 D0
CONTACT_BETA = 1.0e30


@dataclass(frozen=True)
class HertzForce:
    """The Hertz law's force description (what ``BandedForce`` is to the banded law):
    ``restitution`` e in (0, 1]; 1 is undamped."""

    restitution: float = 1.0

    @property
    def damped(self) -> bool:
        return self.restitution < 1.0

    @property
    def edges(self):
        return (ZERO, CONTACT)  # the force ends at contact (neighbour reach)

    @property
    def fields(self) -> set:
        return set()  # no banded material field (k_c, c_c, ...) is read per pair

    def without_damping(self) -> "HertzForce":
        return HertzForce(1.0)


def default_force(body) -> HertzForce:
    return HertzForce(float(body.restitution))


# ---- damping: alpha(e) from the impact equation --------------------------------------------

def restitution_of(alpha: float) -> float:
    """e of a head-on impact under F = K d^(3/2) + alpha sqrt(1.5 mu K) d^(1/4) d' (the law:
    k(d) = 1.5 K d^(1/2)).  With d = d* y, t = T s (T^2 = mu / (K d*^(1/2))) it is
    y'' = -y^(3/2) - alpha sqrt(1.5) y^(1/4) y', y(0) = 0, y'(0) = 1: e = -y'(end)."""
    from scipy.integrate import solve_ivp

    c = alpha * math.sqrt(1.5)

    def rhs(t, z):
        y = max(z[0], 0.0)
        return [z[1], -y ** 1.5 - c * y ** 0.25 * z[1]]

    def out(t, z):
        return z[0]
    out.terminal, out.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 50.0), [0.0, 1.0], events=out, rtol=1e-11, atol=1e-13, first_step=1e-6)
    return float(-sol.y_events[0][0][1]) if sol.y_events[0].size else 0.0


@functools.lru_cache(maxsize=256)
def alpha_for(e: float) -> float:
    """The damping factor alpha of c = alpha sqrt(mu k(delta)) that gives restitution e
    (0 < e <= 1), to 1e-9 in e (bisection on the monotone e(alpha))."""
    from scipy.optimize import brentq

    if e >= 1.0:
        return 0.0
    lo, hi = 0.0, 1.0
    while restitution_of(hi) > e:
        hi *= 2.0
    return float(brentq(lambda a: restitution_of(a) - e, lo, hi, xtol=1e-12, rtol=1e-10))


# ---- the engine's Warp functions -----------------------------------------------------------

def used_fields(spec: KernelSpec) -> set:
    return set()


def kernel_funcs(spec: KernelSpec, use: dict, Material) -> dict:
    """The Hertz law's per-pair Warp functions (``kernels.pair.PairLaw``): material -> vec4
    (E*, R*, mu, 0); beta -> CONTACT_BETA; range -> r_i + r_j; chain -> vec2 (f, 0), f > 0
    attracts (so -F + c g'); energy -> (8/15) E* sqrt(R*) delta^(5/2)."""
    s = spec.scalar
    v2 = wp.types.vector(2, s)
    v4 = wp.types.vector(4, s)
    d4 = wp.types.vector(4, wp.float64)
    U = spec.uniform
    pair_E = series_func("modulus" in U, s)
    pair_m = series_func("mass" in U, s)
    damping = spec.laws[0][1]
    damped = damping is not None
    alpha = s(damping[1] if damped else 0.0)

    @wp.func
    def material(m: Material, i: int, j: int) -> v4:
        ri = m.radius[i]
        rj = m.radius[j]
        return v4(wp.static(pair_E)(m.modulus, m.modulus0, i, j), ri * rj / (ri + rj),
                  wp.static(pair_m)(m.mass, m.mass0, i, j), s(0.0))

    @wp.func
    def beta(arr: wp.array(dtype=s), v0: s, i: int, j: int) -> s:
        return s(CONTACT_BETA)

    @wp.func
    def pair_range(rs: s, Rs: s, b: s) -> s:
        return rs

    @wp.func
    def chain(D: s, b: s, rs: s, Rs: s, g: s, gd: s, pm: v4) -> v2:
        f = s(0.0)
        if g < s(0.0):
            a = wp.sqrt(-pm[1] * g)  # sqrt(R* delta): the contact radius
            f = s(4.0 / 3.0) * pm[0] * a * g  # -(4/3) E* sqrt(R*) delta^(3/2)
            if wp.static(damped):
                f = f + wp.static(alpha) * wp.sqrt(s(2.0) * pm[2] * pm[0] * a) * gd
        return v2(f, s(0.0))

    @wp.func
    def energy(D: wp.float64, Dc: wp.float64, b: wp.float64, rs: wp.float64, Rs: wp.float64, pm: d4) -> wp.float64:
        e = wp.float64(0.0)
        delta = rs - D
        if delta > wp.float64(0.0):
            e = wp.float64(8.0 / 15.0) * pm[0] * wp.sqrt(pm[1]) * delta * delta * wp.sqrt(delta)
        return e

    return {"material": material, "beta": beta, "range": pair_range, "chain": chain, "energy": energy}


def spec_parts(body, force: HertzForce, units) -> dict:
    """The KernelSpec's law part: the force ends at contact; the one 'band' holds the
    damping factor alpha(e) as a constant (None: undamped)."""
    c = ("v", alpha_for(force.restitution)) if force.damped else None
    return {"edges": (("zero", 1.0), ("contact", 1.0)), "laws": ((None, c),)}


# ---- the Hessian's f(D) and df/dD ----------------------------------------------------------

@wp.func
def hessian_pair(D: wp.float64, rs: wp.float64, Es: wp.float64, Rs: wp.float64) -> wp.vec2d:
    """(f, df/dD) of one pair, f = -(4/3) E* sqrt(R*) delta^(3/2) (f > 0 attracts) and
    df/dD = 2 E* sqrt(R* delta); 0 out of contact."""
    f = wp.float64(0.0)
    k = wp.float64(0.0)
    delta = rs - D
    if delta > wp.float64(0.0):
        a = wp.sqrt(Rs * delta)
        f = -wp.float64(4.0 / 3.0) * Es * a * delta
        k = wp.float64(2.0) * Es * a
    return wp.vec2d(f, k)


# ---- the step rule and the units (host) ----------------------------------------------------

def reference_overlap(body) -> float:
    """delta_ref (user length): ``body.overlap`` D0, the largest overlap the step is set for."""
    return float(body.overlap) * 2.0 * float(np.min(body.radius))


def pair_stiffness(E_star, R_star, delta):
    """dF/d delta = 2 E* sqrt(R* delta)."""
    return 2.0 * np.asarray(E_star) * np.sqrt(np.asarray(R_star) * np.asarray(delta))


def stiffest_pair(body, wall_stiffness=(), uses_tension: bool = True) -> float:
    """An upper bound of dF/d delta at delta_ref over the pairs, 2 E*_max sqrt(R*_max
    delta_ref) (E* and R* each the series of the two largest values), and of the walls'
    linear contacts (the particle's reference k_c in series with the wall's)."""
    k = float(pair_stiffness(largest_pair_constant(body.contact_modulus()), largest_pair_constant(body.radius),
                             reference_overlap(body)))
    kc_max = float(np.max(body.k_c))
    for kw in wall_stiffness:
        k = max(k, kc_max if kw is None else float(np_series(kc_max, kw)))
    return k


def particle_stiffness(E_prime, radius, delta_ref):
    """A particle's own reference stiffness k_c: E'_i sqrt(2 r_i delta_ref), so that two
    equal particles' series value is their pair's dF/d delta at delta_ref (the walls' linear
    contact and the tolerances in k_c D0 read it)."""
    return np.asarray(E_prime) * np.sqrt(2.0 * np.asarray(radius) * delta_ref)


def slope_ratio(body, force, units) -> float:
    """1: omega0 is built on the stiffness at delta_ref; an overlap d beyond it is stiffer
    by (d / delta_ref)^(1/2), its period shorter by (d / delta_ref)^(1/4)."""
    return 1.0


def damping_rate(body, force: HertzForce, units) -> float:
    """Largest velocity-decay rate of a pair's dashpot (non-dimensional): c (1/m_i + 1/m_j)
    = alpha sqrt(k / mu) = alpha omega_pair <= alpha at delta_ref (omega0 bounds every pair)."""
    return alpha_for(force.restitution) if force.damped else 0.0


def hessian_inputs(body, force, D0: float, arr, device):
    """The Hessian kernel's inputs: the pair list reaches r_i + r_j (attraction = radius, a
    contact beta), and the law's one array, E' D0 (user stiffness)."""
    n = body.n
    radius = arr(np.asarray(body.radius, np.float64) / D0)
    beta = arr(np.full(n, CONTACT_BETA))
    modulus = arr(np.broadcast_to(np.asarray(body.contact_modulus(), np.float64), (n,)) * D0)
    return (radius, beta, ("contact", 1.0)), [modulus]


def contact_beta(body) -> np.ndarray:
    """(n,) the contact rule's sharpness (grfsim.contacts): CONTACT_BETA, so that a contact
    is an overlap (or exact touching), as the engine's diagnostics count it."""
    return np.full(body.n, CONTACT_BETA)


def reach_tail(body) -> float:
    """How far past contact a pair's force reaches (D0): nowhere."""
    return 0.0
