"""The per-particle properties a fill's body derives (SPEC section 4): mass from a density,
stiffness constant or proportional to mass, damping given or critical for the middle particle."""
from __future__ import annotations

import math

import numpy as np

from .. import material as defaults
from ..body import Body
from ..errors import InputError
from .stats import Fill


def make_body(fill: Fill, *, density: float = defaults.DENSITY, k_c: float = defaults.K_C,
              k_t: float = defaults.K_T, c_c: float | str = defaults.DAMPING, c_t: float | str = defaults.DAMPING,
              beta: float = defaults.BETA, attraction_ratio: float = defaults.ATTRACTION_RATIO,
              stiffness_law: str = defaults.STIFFNESS_LAW, r_ref: float | None = None, law: str = defaults.LAW,
              youngs_modulus: float | None = None, poisson_ratio: float = defaults.POISSON_RATIO,
              restitution: float = defaults.RESTITUTION, overlap: float = defaults.HERTZ_OVERLAP) -> Body:
    """Body from a fill (SPEC section 4): mass = density * volume; stiffness the same for all
    (``constant``) or ``proportional_to_mass`` (k_i = k * m_i / m_ref, m_ref the mass of a
    particle of radius ``r_ref``, default the largest); damping given or ``critical_middle``:
    c = 2 sqrt(k m) for the middle particle (index n/2 in fill order).  A periodic box's fill
    gives a periodic body (``body.cell``).  ``law = "hertz"``: the Hertz law's fields instead
    of the stiffness and damping (grfsim.laws.hertz)."""
    dim = fill.position.shape[1]
    r = fill.radius
    if not (density > 0):
        raise InputError("material.density", f"must be > 0, got {density}")
    m = density * (np.pi * r**2 if dim == 2 else 4.0 / 3.0 * np.pi * r**3)
    region = getattr(fill, "region", None)
    cell = region.cell if region is not None else None
    if law == "hertz":
        return Body(position=fill.position, radius=r, mass=m, law="hertz", youngs_modulus=youngs_modulus,
                    poisson_ratio=poisson_ratio, restitution=restitution, overlap=overlap, beta=beta,
                    meta={"fill": fill.stats}, cell=cell)
    if stiffness_law == "constant":
        kc, kt = float(k_c), float(k_t)
    elif stiffness_law == "proportional_to_mass":
        rr = float(r_ref if r_ref is not None else np.max(r))
        m_ref = density * (np.pi * rr**2 if dim == 2 else 4.0 / 3.0 * np.pi * rr**3)
        kc, kt = k_c * m / m_ref, k_t * m / m_ref
    else:
        raise InputError("material.stiffness_law", f"must be 'constant' or 'proportional_to_mass', got {stiffness_law!r}")
    mid = len(r) // 2

    def damping(name, value, k):
        if value == "critical_middle":
            km = float(np.atleast_1d(k)[mid] if np.ndim(k) else k)
            return 2.0 * math.sqrt(km * float(m[mid]))
        if isinstance(value, str) or not (value >= 0):
            raise InputError(f"material.{name}", f"must be a number >= 0 or 'critical_middle', got {value!r}")
        return float(value)

    return Body(position=fill.position, radius=r, mass=m, k_c=kc, k_t=kt, c_c=damping("c_c", c_c, kc),
                c_t=damping("c_t", c_t, kt), beta=beta, attraction_ratio=attraction_ratio,
                meta={"fill": fill.stats}, cell=cell)


def material_args(m) -> dict:
    """``make_body``'s material arguments from a scene's ``[material]``."""
    return dict(density=m.density, k_c=m.k_c, k_t=m.k_t, c_c=m.c_c, c_t=m.c_t, beta=m.beta,
                attraction_ratio=m.attraction_ratio, stiffness_law=m.stiffness_law, law=m.law,
                youngs_modulus=m.youngs_modulus, poisson_ratio=m.poisson_ratio, restitution=m.restitution,
                overlap=m.overlap)
