"""The general banded (Boscovich) force: a patchwork of bands, each with its own law.

``f_ij = sum_r law_r(g, g') * band(D; e_r, e_{r+1})`` (SPEC section 1, eq. 5-7), with
``band(s; a, b) = 0.5 [erf(beta (s - a)) - erf(beta (s - b))]``, ``g = D - (r_i + r_j)``
and ``law_r = k_r g + c_r g'``.  Bands are contiguous: band r ends where band r+1 starts,
so each edge's erf is evaluated once and shared by the two bands that meet there.

An edge is a multiple of a pair length: ``zero`` (0), ``contact`` (r_i + r_j) or
``attraction`` (R_i + R_j).  A law's ``k`` and ``c`` name a material field (combined in
series over the pair, SPEC eq. 12) or give a pair constant in the user's units.
"""
from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError

EDGE_BASES = ("zero", "contact", "attraction")
K_FIELDS = ("k_c", "k_t")
C_FIELDS = ("c_c", "c_t")


@dataclass(frozen=True)
class Edge:
    base: str
    scale: float = 1.0

    def __post_init__(self):
        if self.base not in EDGE_BASES:
            raise InputError("band.edge", f"base must be one of {EDGE_BASES}, got {self.base!r}")
        if not (self.scale >= 0):
            raise InputError("band.edge", f"scale must be >= 0, got {self.scale}")


@dataclass(frozen=True)
class Band:
    start: Edge
    end: Edge
    k: str | float
    c: str | float | None = None

    def __post_init__(self):
        if isinstance(self.k, str) and self.k not in K_FIELDS + C_FIELDS:
            raise InputError("band.k", f"must be a number or one of {K_FIELDS}, got {self.k!r}")
        if isinstance(self.c, str) and self.c not in K_FIELDS + C_FIELDS:
            raise InputError("band.c", f"must be a number, None or one of {C_FIELDS}, got {self.c!r}")


ZERO, CONTACT, ATTRACTION = Edge("zero"), Edge("contact"), Edge("attraction")


@dataclass(frozen=True)
class BandedForce:
    """A contiguous list of bands (the patchwork of eq. 5)."""

    bands: tuple[Band, ...]

    def __post_init__(self):
        if not self.bands:
            raise InputError("bands", "at least one band is needed")
        for a, b in zip(self.bands, self.bands[1:]):
            if a.end != b.start:
                raise InputError("bands", f"bands must be contiguous: one ends at {a.end}, the next starts at {b.start}")

    @property
    def edges(self) -> tuple[Edge, ...]:
        return (self.bands[0].start,) + tuple(b.end for b in self.bands)

    @property
    def fields(self) -> set[str]:
        return {x for b in self.bands for x in (b.k, b.c) if isinstance(x, str)}

    @classmethod
    def bilinear(cls, tension: bool = True) -> "BandedForce":
        """The banded bilinear model (eq. 8-9): compression inside contact, tension to R_i + R_j."""
        comp = Band(ZERO, CONTACT, "k_c", "c_c")
        if not tension:
            return cls((comp,))
        return cls((comp, Band(CONTACT, ATTRACTION, "k_t", "c_t")))

    def without_damping(self) -> "BandedForce":
        return BandedForce(tuple(Band(b.start, b.end, b.k, None) for b in self.bands))
