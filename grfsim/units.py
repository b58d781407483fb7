"""Non-dimensional units of SPEC section 2 (thesis eq. 13).

D0 = min(2 r_i), m0 = min(m_i), omega0 = sqrt(2 max(k_ij) / m0) over every pair stiffness
(compressive, tensile and wall contacts; for the Hertz law dF/d delta at the reference
overlap, docs/contact_laws.md).  Time is t_bar = omega0 t, so one period of the
stiffest pair of lightest particles is 2 pi and dt_bar = 2 pi / steps_per_period.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import laws
from .body import Body
from .laws.mixing import largest_pair_constant  # noqa: F401  (the units' name for it)


@dataclass(frozen=True)
class Units:
    D0: float  # length
    m0: float  # mass
    omega0: float  # 1/time

    @property
    def time(self) -> float:
        return 1.0 / self.omega0

    @property
    def velocity(self) -> float:
        return self.D0 * self.omega0

    @property
    def force(self) -> float:
        return self.m0 * self.omega0**2 * self.D0

    @property
    def stiffness(self) -> float:
        return self.m0 * self.omega0**2

    @property
    def modulus(self) -> float:
        """Young's modulus (force / length^2; the Hertz law's E)."""
        return self.stiffness / self.D0

    @property
    def damping(self) -> float:
        return self.m0 * self.omega0

    @property
    def energy(self) -> float:
        return self.force * self.D0

    def as_dict(self) -> dict:
        return {"D0": self.D0, "m0": self.m0, "omega0": self.omega0}


def stiffest_pair(body: Body, wall_stiffness: list[float | None] = (), uses_tension: bool = True) -> float:
    """max k_ij over particle pairs and particle-wall contacts (user units), by the body's
    contact law (``grfsim.laws``: the banded law's k_c and k_t in series, the Hertz law's
    dF/d delta at its reference overlap)."""
    return laws.of(body).stiffest_pair(body, wall_stiffness, uses_tension)


def units_for(body: Body, wall_stiffness: list[float | None] = (), uses_tension: bool = True) -> Units:
    D0 = float(2.0 * np.min(body.radius))
    m0 = float(np.min(body.masses()))
    k = stiffest_pair(body, wall_stiffness, uses_tension)
    return Units(D0=D0, m0=m0, omega0=math.sqrt(2.0 * k / m0))
