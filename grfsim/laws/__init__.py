"""Contact laws, one module each, registered by name (the pattern of LAMMPS GRANULAR's
sub-models and HOOMD's evaluators): ``banded`` (the Boscovich banded force, SPEC section 1)
and ``hertz`` (SPEC section 11).  docs/contact_laws.md gives the interface.

Each law module gives, written once: its Warp functions for the engine's kernels
(``kernel_funcs(spec)``: the pair's constants, range, force and energy), its f(D) and
df/dD for the Hessian (``hessian_kernel``, ``hessian_inputs``), its largest slope for the
step rule (``slope_ratio``), its stiffest pair for the units (``stiffest_pair``), its
default force description (``default_force``) and its mixing rule for unlike particles
(``grfsim.laws.mixing``).  The law modules are imported on first use (by name).
"""
from __future__ import annotations

import importlib

from ..errors import InputError

LAWS = ("banded", "hertz")


def get(name: str, field: str = "material.law"):
    """The module of the law ``name``; an unknown name is an InputError naming ``field``."""
    if name not in LAWS:
        raise InputError(field, f"must be one of {', '.join(repr(k) for k in LAWS)}, got {name!r}")
    return importlib.import_module(f"{__name__}.{name}")


def of(body):
    """The law module of a body (``body.law``)."""
    return get(getattr(body, "law", "banded"), "law")
