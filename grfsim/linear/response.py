"""The public linear-response functions: a specimen's stiffness, the body's elastic tensor,
and the linear isotropic deviation (docs/linear_response.md has the formulas and rules)."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..bands import BandedForce
from ..body import Body
from ..device import resolve_device
from ..errors import InputError
from .hessian import PairSystem, banded_system
from .periodic import bulk_tensor
from .soft_spot import SoftSpot, checked_spot, non_affine
from .solve import DirichletSolver, check_balance
from .tensor import ElasticTensor, isotropy, strain_modes, uniaxial, voigt_stress, zero_mode_strains
from .tensor import directions as tensor_directions

BALANCE_TOL = 1e-4  # largest residual force on a free particle, in k_c D0
AXIS = 1  # specimens are loaded along y (grfsim.stages.cut)


# ---- specimens ------------------------------------------------------------------------------------
@dataclass
class SpecimenStiffness:
    """A specimen's linear stiffness along its loading axis (y).

    ``stiffness``: stress / strain, with stress = mean platen force / width (3D: / width x
    depth) and strain = platen closure / height, as ``grfsim.stages.compression_test``
    defines them: force per length in 2D, per area in 3D (user units), the slope its
    stress - wall-strain curve has where it is linear.  ``angle``: the cut's angle (degrees,
    from ``meta``).  ``platen``: "glued" | "wall_springs".  ``width``, ``height``: the
    specimen's extents including radii; ``area``: width (2D), width x depth (3D) (user
    length, length^(dim-1)).  ``layer``: glued: thickness of each platen layer; wall_springs:
    the seat depth (user length).  ``bottom``, ``top``: particles held by each platen (or in
    wall contact).  ``platen_force``: (bottom, top) force the platens apply along y per unit
    strain (user force; equal and opposite to rounding).  ``poisson_ratio``: lateral over axial
    strain from the mean x-displacements of the 20% particles at each side, as the dynamic
    test measures it.  ``iterations``, ``residual``: CG's count and |b - A x| / |b|.
    ``balance``: the largest residual force on a free particle (k_c D0).  ``seconds``:
    (assembly, solve)."""

    stiffness: float
    angle: float | None
    platen: str
    width: float
    height: float
    area: float
    layer: float
    bottom: int
    top: int
    platen_force: tuple
    poisson_ratio: float
    iterations: int
    residual: float
    balance: float
    seconds: tuple

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _extent(body: Body, axis: int) -> tuple[float, float]:
    x, r = body.position[:, axis], body.radius
    return float(np.min(x - r)), float(np.max(x + r))


LAYER_MARGIN = 1e-3  # in D0: a surface this near a layer's depth is left out with it (far above float32 rounding)


def within_layer(s: np.ndarray, depth: float, margin: float) -> np.ndarray:
    """``s < depth``, made robust: the particles whose distance ``s`` lies within ``margin`` of
    the depth, and those chained to them by gaps under 2 margin, are left out, and the layer
    ends in the gap below them (a surface at exactly the depth is out, as ``s < depth`` has
    it in exact arithmetic).  A lattice puts whole rows at exactly one diameter from an
    extent, where rounding (4e-7 between a close pack's image specimens) would otherwise
    decide a row in or out; a disordered body rarely has a surface that near."""
    s = np.asarray(s, dtype=np.float64)
    near = s[np.abs(s - depth) < margin]
    if near.size == 0:
        return s < depth
    cut = float(near.min())
    below = np.sort(s[s < cut])[::-1]
    for v in below:  # chain downward through gaps under 2 margin
        if cut - v >= 2.0 * margin:
            break
        cut = float(v)
    return s < cut


def platen_sets(specimen: Body, platen: str, layer: float | None, seat_strain: float) -> tuple:
    """The particles each platen holds: glued, those whose surface (y_i -+ r_i) lies within
    ``layer`` (default one largest diameter) of the specimen's bottom / top extent, a surface
    within LAYER_MARGIN D0 of the depth left out (``within_layer``); wall_springs,
    those the walls reach by ``seat_strain`` (the walls start at the extents, as in the
    dynamic test, and each has moved in by seat_strain x height / 2).  Returns (bottom mask,
    top mask, the layer or seat depth)."""
    y, r = specimen.position[:, AXIS], specimen.radius
    lo, hi = _extent(specimen, AXIS)
    if platen == "glued":
        depth = 2.0 * float(np.max(r)) if layer is None else float(layer)
        if not (depth > 0 and math.isfinite(depth)):
            raise InputError("layer", f"must be a length > 0, got {layer}")
        margin = LAYER_MARGIN * 2.0 * float(np.min(r))
        bottom, top = within_layer((y - r) - lo, depth, margin), within_layer(hi - (y + r), depth, margin)
    elif platen == "wall_springs":
        if not (0 < seat_strain < 0.5):
            raise InputError("seat_strain", f"must lie in (0, 0.5), got {seat_strain}")
        depth = 0.5 * seat_strain * (hi - lo)
        bottom, top = (y - r) - lo < depth, hi - (y + r) < depth
    else:
        raise InputError("platen", f"must be 'glued' or 'wall_springs', got {platen!r}")
    if not bottom.any() or not top.any() or (bottom & top).any() or (bottom | top).all():
        raise InputError("layer", f"the platen layers ({int(bottom.sum())} and {int(top.sum())} particles, "
                                  f"{depth:.4g} deep) must be non-empty, apart, and leave particles free")
    return bottom, top, depth


def specimen_stiffness(specimen: Body, *, platen: str = "glued", layer: float | None = None,
                       seat_strain: float = 0.005, balance_tol: float = BALANCE_TOL, check: bool = True,
                       force: BandedForce | None = None, tol: float = 1e-10, maxiter: int | None = None,
                       device: str = "cpu", method: str = "auto", system: PairSystem | None = None
                       ) -> SpecimenStiffness:
    """A specimen's linear stiffness under its platens (load along y), about its current state.

    ``platen="glued"``: the particles whose surface lies within ``layer`` of each end
    (default one largest diameter) move with their platen in every direction.  ``platen="wall_springs"``: the
    dynamic test's frictionless walls, linearised: each particle that the walls reach by
    ``seat_strain`` gets a spring of its own k_c (a rigid wall in series) along y; one
    particle's lateral motion is pinned (the walls do not hold it).  The free particles must
    be at force balance (``balance_tol``, k_c D0; ``check=False`` skips it, for timing only).
    ``tol``, ``maxiter``: CG's; ``method``: "auto", "warp" (any device), "scipy" or "host"
    (the CPU; grfsim.linear.solve)."""
    t0 = time.perf_counter()
    device = resolve_device(device)
    dim = specimen.dim
    bottom, top, depth = platen_sets(specimen, platen, layer, seat_strain)
    system = system or banded_system(specimen, force=force, device=device)
    lo, hi = _extent(specimen, AXIS)
    height = hi - lo
    delta = height  # closure at unit strain (the response is linear)
    free, u, springs, anchors, balance_set = _platen_problem(specimen, platen, bottom, top, delta)
    balance = check_balance(system, balance_set, balance_tol)[0] if check else float("nan")
    solver = DirichletSolver(system, free, springs, tol=tol, maxiter=maxiter, method=method)
    t1 = time.perf_counter()
    sol = solver.solve(u, anchors)
    if platen == "glued":
        fb, ft = sol.reaction[bottom, AXIS].sum(), sol.reaction[top, AXIS].sum()
    else:  # the walls' springs push the particles: W (a - u)
        push = springs[:, AXIS] * (anchors[:, AXIS] - sol.u[:, AXIS])
        fb, ft = push[bottom].sum(), push[top].sum()
    width = _extent(specimen, 0)[1] - _extent(specimen, 0)[0]
    area = width if dim == 2 else width * (_extent(specimen, 2)[1] - _extent(specimen, 2)[0])
    stress = 0.5 * (fb - ft) / area
    return SpecimenStiffness(stiffness=float(stress), angle=specimen.meta.get("angle"), platen=platen,
                             width=width, height=height, area=area, layer=depth, bottom=int(bottom.sum()),
                             top=int(top.sum()), platen_force=(float(fb), float(ft)),
                             poisson_ratio=_poisson(specimen, sol.u), iterations=sol.iterations,
                             residual=sol.residual, balance=balance,
                             seconds=(t1 - t0, sol.seconds))


def _platen_problem(specimen: Body, platen: str, bottom: np.ndarray, top: np.ndarray, delta: float):
    """The prescribed system of a platen closure ``delta``: (free (n, dim), prescribed
    displacements (n, dim), wall springs (n, dim) or None, their anchors' displacements or
    None, the particles that must be at balance (n,))."""
    n, dim = specimen.n, specimen.dim
    free = np.ones((n, dim), dtype=bool)
    u = np.zeros((n, dim))
    if platen == "glued":
        free[bottom | top] = False
        u[bottom, AXIS] = +0.5 * delta
        u[top, AXIS] = -0.5 * delta
        return free, u, None, None, ~(bottom | top)
    kc = np.broadcast_to(np.asarray(specimen.k_c, np.float64), (n,))
    springs = np.zeros((n, dim))
    springs[bottom | top, AXIS] = kc[bottom | top]  # a rigid wall in series with the particle's k_c
    anchors = np.zeros((n, dim))
    anchors[bottom, AXIS] = 0.5 * delta
    anchors[top, AXIS] = -0.5 * delta
    _pin_lateral(specimen, free)
    return free, u, springs, anchors, np.ones(n, dtype=bool)


def _pin_lateral(specimen: Body, free: np.ndarray):
    """Frictionless walls leave the lateral translation (3D: and the spin about y) free:
    pin the lateral motion of the particle nearest the centroid (3D: and z of the particle
    farthest from it along x); their reactions vanish to the solve's tolerance."""
    x = specimen.position
    c = np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1))
    lateral = [a for a in range(specimen.dim) if a != AXIS]
    free[c, lateral] = False
    if specimen.dim == 3:
        far = int(np.argmax(np.abs(x[:, 0] - x[c, 0])))
        free[far, 2] = False


def _poisson(specimen: Body, u: np.ndarray) -> float:
    """Lateral over axial strain from the 20% particles at each side (stages.compression_test)."""
    x = specimen.position
    q = max(1, int(round(0.2 * specimen.n)))
    # stable: a lattice has rows of equal coordinates, and an unstable sort orders ties by the CPU's SIMD path
    ox, oy = np.argsort(x[:, 0], kind="stable"), np.argsort(x[:, AXIS], kind="stable")
    ref_y = x[oy[-q:], AXIS].mean() - x[oy[:q], AXIS].mean()
    ref_x = x[ox[-q:], 0].mean() - x[ox[:q], 0].mean()
    eps = -(u[oy[-q:], AXIS].mean() - u[oy[:q], AXIS].mean()) / ref_y
    if not (ref_x > 0 and eps != 0):  # a single column has no width to measure
        return float("nan")
    lat = (u[ox[-q:], 0].mean() - u[ox[:q], 0].mean()) / ref_x
    return float(lat / eps)


def linear_isotropic_deviation(stiffnesses: dict) -> dict:
    """Eq. 14 applied to linear curves sigma_r = S_r eps: ``2 |S_r - S_av| / (S_r + S_av)``
    in percent, S_av the mean over the specimens.  ``stiffnesses``: {angle: S or
    SpecimenStiffness}; returns {angle: percent}."""
    if not stiffnesses:
        raise InputError("stiffnesses", "needs at least one specimen")
    S = {a: float(getattr(s, "stiffness", s)) for a, s in stiffnesses.items()}
    if not all(math.isfinite(v) and v > 0 for v in S.values()):
        raise InputError("stiffnesses", f"must be finite and > 0, got {S}")
    av = sum(S.values()) / len(S)
    return {a: 200.0 * abs(v - av) / (v + av) for a, v in S.items()}


# ---- the body's elastic tensor --------------------------------------------------------------------
def outer_layer(position: np.ndarray, depth: float, margin: float = 0.0) -> tuple[np.ndarray, float]:
    """Particles whose centre lies within ``depth`` of the convex hull of the centres, and
    the hull's area (volume); a centre within ``margin`` of the depth is left out
    (``within_layer``).  Returns ((n,) mask, V)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(position)
    except QhullError:
        raise InputError("position", f"the particle centres span no {'area' if position.shape[1] == 2 else 'volume'}"
                                     ": a body's tensor needs a body, not a line or a plane of particles") from None
    eq = hull.equations  # n . x + c <= 0 inside, |n| = 1
    dist = np.empty(len(position))
    step = max(1, 2_000_000 // max(1, len(eq)))
    for s in range(0, len(position), step):
        dist[s:s + step] = np.min(-(position[s:s + step] @ eq[:, :-1].T + eq[:, -1]), axis=1)
    return within_layer(dist, depth, margin), float(hull.volume)


class TensorSolves(NamedTuple):
    """``elastic_tensor``'s result: C (raw Voigt, before symmetrising), CG iterations and
    residuals per strain mode, the assembly's seconds, ``non_affine`` (n,): each particle's
    |u - eps x|^2 summed over the unit strains, and ``affine``: the free particles' |eps x|^2
    summed alike (its scale; ``grfsim.linear.soft_spot``)."""

    C: np.ndarray
    iterations: list
    residuals: list
    assembly_seconds: float
    non_affine: np.ndarray
    affine: float


def elastic_tensor(system: PairSystem, boundary: np.ndarray, volume: float, *, tol: float = 1e-10,
                   maxiter: int | None = None, method: str = "auto") -> TensorSolves:
    """Voigt C of any pair system: ``u_B = eps (x_B - x_c)`` for each unit strain mode, the rest
    relaxed, ``sigma = sym(sum_B f_b (x) (x_b - x_c)) / V``."""
    dim = system.dim
    x = system.position - system.position.mean(axis=0)
    free = np.repeat(~boundary[:, None], dim, axis=1)
    solver = DirichletSolver(system, free, tol=tol, maxiter=maxiter, method=method)
    modes = strain_modes(dim)
    C = np.zeros((len(modes), len(modes)))
    its, res = [], []
    a, scale = np.zeros(system.n), 0.0
    for J, eps in enumerate(modes):
        affine = x @ eps.T
        sol = solver.solve(affine)
        f = sol.reaction[boundary]
        sigma = f.T @ x[boundary] / volume
        C[:, J] = voigt_stress(0.5 * (sigma + sigma.T))
        its.append(sol.iterations)
        res.append(sol.residual)
        a += non_affine(sol.u, affine)
        scale += float(np.sum(affine[~boundary] ** 2))
    return TensorSolves(C, its, res, solver.seconds_assembly, a, scale)


def soft_spot_check(system: PairSystem, boundary: np.ndarray, volume: float, solves: TensorSolves,
                    **solve) -> SoftSpot:
    """The soft-spot figures of a tensor's ``solves``; where the spot carries enough of the
    relaxation, the index with it held affine (``solve``: elastic_tensor's tol, maxiter,
    method)."""
    def held(particles):
        outer = boundary.copy()
        outer[particles] = True
        return elastic_tensor(system, outer, volume, **solve).C

    return checked_spot(system, solves.non_affine, ~boundary, solves.affine, solves.C, held)


def linear_response(body: Body, *, layer: float | None = None, balance_tol: float = BALANCE_TOL,
                    check: bool = True, force: BandedForce | None = None, tol: float = 1e-10,
                    maxiter: int | None = None, device: str = "cpu", method: str = "auto") -> ElasticTensor:
    """The body's elastic tensor about its current state: the particles within ``layer``
    (default one largest diameter) of the convex hull of the centres move affinely with each
    unit strain, the rest relax; the stress is the boundary reactions' virial over the hull's
    area (volume).  The free particles must be at force balance (``balance_tol``, k_c D0;
    ``check=False`` skips it, for timing only).  A periodic body (``body.cell``) has no
    surface: its bulk tensor strains the cell itself (``grfsim.linear.periodic``; ``layer``
    unused)."""
    t0 = time.perf_counter()
    device = resolve_device(device)
    if body.cell is not None:
        return bulk_tensor(body, balance_tol=balance_tol, check=check, force=force, tol=tol, maxiter=maxiter,
                           device=device, method=method)
    depth = 2.0 * float(np.max(body.radius)) if layer is None else float(layer)
    if not (depth > 0 and math.isfinite(depth)):
        raise InputError("layer", f"must be a length > 0, got {layer}")
    if body.n < body.dim + 2:
        raise InputError("position", f"a body needs at least {body.dim + 2} particles, got {body.n}")
    boundary, volume = outer_layer(body.position, depth, LAYER_MARGIN * 2.0 * float(np.min(body.radius)))
    if boundary.all():
        raise InputError("layer", f"the outer layer ({depth:.4g} deep) holds every particle: make it thinner")
    system = banded_system(body, force=force, device=device)
    balance = check_balance(system, ~boundary, balance_tol)[0] if check else float("nan")
    t1 = time.perf_counter()
    solves = elastic_tensor(system, boundary, volume, tol=tol, maxiter=maxiter, method=method)
    Craw, its, res, t_asm = solves.C, solves.iterations, solves.residuals, solves.assembly_seconds
    C = 0.5 * (Craw + Craw.T)
    n = tensor_directions(body.dim)
    E, nu = uniaxial(C, n)
    iso = isotropy(C)
    return ElasticTensor(C=C, asymmetry=float(np.linalg.norm(Craw - Craw.T) / np.linalg.norm(Craw)),
                         volume=volume, layer=depth, boundary=int(boundary.sum()), directions=n,
                         angles=np.degrees(np.arctan2(n[:, 1], n[:, 0])) if body.dim == 2 else None,
                         E=E, nu=nu, isotropy_index=iso["spread"], distance_to_isotropic=iso["distance"],
                         bulk=iso["bulk"], shear=iso["shear"], iterations=its, residuals=res, balance=balance,
                         seconds=(t1 - t0 + t_asm, time.perf_counter() - t1 - t_asm),
                         zero_modes=zero_mode_strains(C),
                         soft_spot=soft_spot_check(system, boundary, volume, solves, tol=tol, maxiter=maxiter,
                                                   method=method))
