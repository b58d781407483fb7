"""What a ``Simulation`` is built from: its parameters checked, the default force, and the
kernel spec of a scene."""
from __future__ import annotations

import math

import numpy as np

from .. import laws
from ..body import Body
from ..errors import InputError
from ..kernels import KernelSpec
from . import integrators
from .state import KERNEL_FIELDS, nondim


def validate(precision, steps_per_period, skin, erf_tails, method: str = "rk2") -> None:
    if precision not in ("float32", "float64"):
        raise InputError("precision", f"must be 'float32' or 'float64', got {precision!r}")
    if not (isinstance(steps_per_period, (int, float)) and math.isfinite(steps_per_period) and steps_per_period > 0):
        raise InputError("integrator.steps_per_period", f"must be > 0 (dt > 0), got {steps_per_period}")
    if not (skin > 0):
        raise InputError("skin", f"must be > 0, got {skin}")
    if erf_tails not in (None, "all", "zero", "none"):
        raise InputError("erf_tails", f"must be 'all', 'zero' or 'none', got {erf_tails!r}")
    integrators.get(method)  # (an InputError naming integrator.method and the registered names)


def check_walls(walls, dim: int) -> None:
    for w in walls:
        if w.point.shape != (dim,) or w.normal.shape != (dim,) or w.velocity.shape != (dim,):
            raise InputError("wall", f"point, normal and velocity must have {dim} components")


def wall_groups(groups, n: int, n_walls: int):
    if groups is None:
        return None
    g = np.asarray(groups, dtype=np.int32)
    if g.shape != (n,) or g.min() < 0 or 2 * (int(g.max()) + 1) > n_walls:
        raise InputError("wall_groups", "need one group per particle, and walls 2g and 2g+1 for each group g")
    return g


def default_force(body: Body):
    """The body's contact law's default force description (``grfsim.laws``)."""
    return laws.of(body).default_force(body)


def kernel_spec(body: Body, force, units, precision: str, walls, grouped: bool, drag: bool,
                erf_tails: str | None, module_options: tuple, device: str, method: str = "rk2",
                pair_once: bool = False, bodies: bool = False) -> KernelSpec:
    """What a scene's kernels are specialised to: band edges, laws (material fields or
    non-dimensional constants), the uniform fields, walls, drag, the erf tails."""
    # (an ensemble's units are per particle: a field uniform in the user's units is then not)
    uniform = frozenset(f for f in KERNEL_FIELDS if np.ndim(nondim(f, body.material(f), units)) == 0)
    law = laws.of(body)
    wall_damped = any(w.damping > 0 for w in walls) and bool(np.any(np.asarray(body.c_c) > 0))
    return KernelSpec(dim=body.dim, dtype=precision, **law.spec_parts(body, force, units), law=law.NAME,
                      uniform=uniform, attraction="ratio" if body.attraction_ratio is not None else "array",
                      n_walls=len(walls), wall_damping=wall_damped, wall_groups=grouped, drag=drag,
                      erf_tails=erf_tails or ("none" if device.startswith("cuda") else "all"),
                      module_options=module_options, integrator=integrators.get(method), pair_once=pair_once,
                      periodic=tuple(body.cell.periodic) if body.cell is not None else (), bodies=bodies)
