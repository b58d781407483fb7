"""Elastic tensors in Voigt notation: directional Young's modulus and Poisson's ratio, and
how far a tensor is from isotropy.

Voigt order: 2D (xx, yy, xy), 3D (xx, yy, zz, yz, xz, xy); stresses as they are, strains
engineering (gamma_xy = 2 eps_xy), so ``sigma = C e``.  In 2D the moduli are force per
length, in 3D force per area.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .soft_spot import SoftSpot

VOIGT = {2: ((0, 0), (1, 1), (0, 1)), 3: ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))}


def voigt_strain(eps: np.ndarray) -> np.ndarray:
    """Engineering Voigt vector of a symmetric strain tensor."""
    d = eps.shape[0]
    return np.array([eps[i, j] * (1.0 if i == j else 2.0) for i, j in VOIGT[d]])


def strain_modes(dim: int) -> list[np.ndarray]:
    """The unit strain tensor of each Voigt component (e_J = 1, the others 0)."""
    out = []
    for i, j in VOIGT[dim]:
        e = np.zeros((dim, dim))
        if i == j:
            e[i, i] = 1.0
        else:
            e[i, j] = e[j, i] = 0.5
        out.append(e)
    return out


def voigt_stress(sigma: np.ndarray) -> np.ndarray:
    return np.array([sigma[i, j] for i, j in VOIGT[sigma.shape[0]]])


def directions(dim: int, count: int | None = None) -> np.ndarray:
    """Unit vectors: 2D every degree over 0..179 (E is pi-periodic); 3D a Fibonacci sphere
    (half of it: E(n) = E(-n))."""
    if dim == 2:
        th = np.radians(np.arange(count or 180) * 180.0 / (count or 180))
        return np.column_stack([np.cos(th), np.sin(th)])
    m = count or 2000
    k = np.arange(m) + 0.5
    z = k / m  # upper hemisphere
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    s = np.sqrt(1 - z * z)
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


ZERO_MODE = 1e-10  # a Mandel eigenvalue under this share of the largest is a zero mode of the tensor


def zero_modes(C: np.ndarray, rtol: float = ZERO_MODE) -> np.ndarray:
    """The strain modes C does not resist: (k, nv) unit Mandel strain vectors spanning the
    eigenvectors of C's Mandel matrix whose eigenvalue is under ``rtol`` of the largest in
    magnitude (k = 0 for a tensor of full rank).  A square lattice of nearest-neighbour
    bonds has one: the shear along its axes."""
    M = mandel(0.5 * (C + C.T))
    lam, Q = np.linalg.eigh(M)
    top = float(np.max(np.abs(lam))) if lam.size else 0.0
    return Q[:, np.abs(lam) <= rtol * top].T if top > 0 else np.eye(len(lam))


def zero_mode_strains(C: np.ndarray) -> list:
    """``zero_modes`` as engineering Voigt strains (nested lists, for a report)."""
    Z = zero_modes(C)
    return (Z * _mandel_weights(2 if C.shape[0] == 3 else 3)).tolist()


def uniaxial(C: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Young's modulus E(n) = 1 / (n.eps.n) under the uniaxial stress n (x) n, and (2D) the
    Poisson ratio nu(n) = -(t.eps.t) / (n.eps.n), t the in-plane normal (3D: nan).
    ``n``: (m, dim) unit vectors.  Returns two (m,) arrays.

    A tensor with zero modes (``zero_modes``) has E(n) only where the uniaxial stress does no
    work on them (it lies in C's range and its strain's n.eps.n does not depend on the free
    mode): elsewhere no strain balances the stress, the body gives way, and E (and nu) are
    NaN; nu also where t.eps.t depends on the free mode."""
    dim = n.shape[1]
    sig = np.stack([voigt_stress(np.outer(v, v)) for v in n])  # (m, nv)
    Z = zero_modes(C)
    if len(Z) == 0:
        e = sig @ np.linalg.inv(C).T  # engineering strains
    else:  # the least-norm strain (Mandel); where the stress works on a zero mode it is no solution
        w = _mandel_weights(dim)
        e = ((sig * w) @ np.linalg.pinv(mandel(0.5 * (C + C.T)), rcond=ZERO_MODE, hermitian=True).T) * w
    enn, ett = _along(e, n, n), (_along(e, *(2 * [_normal(n)])) if dim == 2 else None)
    E = 1.0 / enn
    nu = -ett / enn if dim == 2 else np.full(len(n), np.nan)
    if len(Z):
        # sigma : eps_z = n . eps_z . n: the stress does work on a zero mode, so nothing holds it
        z = Z * _mandel_weights(dim)  # the zero modes as engineering Voigt strains
        gone = np.stack([np.abs(_along(np.tile(zk, (len(n), 1)), n, n)) for zk in z], 1).max(axis=1) > ZERO_MODE
        E = np.where(gone, np.nan, E)
        if dim == 2:
            t = _normal(n)
            moves_t = np.stack([np.abs(_along(np.tile(zk, (len(n), 1)), t, t)) for zk in z], 1).max(axis=1)
            nu = np.where(gone | (moves_t > ZERO_MODE), np.nan, nu)
    return E, nu


def _normal(n: np.ndarray) -> np.ndarray:
    return np.column_stack([-n[:, 1], n[:, 0]])


def _along(e: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """v . eps . w for each row's engineering Voigt strain e (m, nv) and vectors v, w (m, dim)."""
    out = np.zeros(len(e))
    for J, (i, j) in enumerate(VOIGT[v.shape[1]]):
        f = 1.0 if i == j else 0.5
        out += e[:, J] * f * (v[:, i] * w[:, j] + (v[:, j] * w[:, i] if i != j else 0.0))
    return out


def _mandel_weights(dim: int) -> np.ndarray:
    return np.array([1.0 if i == j else math.sqrt(2.0) for i, j in VOIGT[dim]])


def mandel(C: np.ndarray) -> np.ndarray:
    """The Voigt stiffness (engineering strain) as a Mandel matrix (an orthonormal basis of
    symmetric tensors: its Frobenius norm is the tensor's)."""
    d = 2 if C.shape[0] == 3 else 3
    w = np.array([1.0 if i == j else math.sqrt(2.0) for i, j in VOIGT[d]])
    return C * np.outer(w, w)


def nearest_isotropic(C: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The orthogonal projection of C on the isotropic tensors (Mandel, Frobenius):
    C_iso = d K J + 2 G (I - J), J the projector on spherical tensors.  Returns (C_iso in
    Voigt, bulk modulus K, shear modulus G)."""
    M = mandel(C)
    nv = M.shape[0]
    d = 2 if nv == 3 else 3
    one = np.array([1.0 if i == j else 0.0 for i, j in VOIGT[d]])
    J = np.outer(one, one) / d
    Kdev = np.eye(nv) - J
    a = float(np.sum(J * M))  # J : M / (J : J), J : J = 1
    b = float(np.sum(Kdev * M)) / (nv - 1)
    Miso = a * J + b * Kdev
    w = np.array([1.0 if i == j else math.sqrt(2.0) for i, j in VOIGT[d]])
    return Miso / np.outer(w, w), a / d, b / 2.0


def isotropy(C: np.ndarray) -> dict:
    """Isotropy measures of C: ``spread`` = (max E - min E) / mean E over directions (the
    index reported; 0 exactly when C is isotropic in 2D; NaN when C has a zero mode and E
    is missing along some direction), ``distance`` = |C - C_iso| / |C|
    (Mandel, Frobenius; 0 exactly when C is isotropic, in 2D and 3D)."""
    dim = 2 if C.shape[0] == 3 else 3
    E, _ = uniaxial(C, directions(dim))
    Ciso, K, G = nearest_isotropic(C)
    dist = float(np.linalg.norm(mandel(C) - mandel(Ciso)) / np.linalg.norm(mandel(C)))
    return {"spread": float((E.max() - E.min()) / E.mean()), "distance": dist, "bulk": K, "shear": G}


@dataclass
class ElasticTensor:
    """The body's linear elastic tensor under affine displacements of its outer layer.

    ``C``: Voigt stiffness (2D (3, 3): xx, yy, xy; 3D (6, 6): xx, yy, zz, yz, xz, xy;
    engineering shear strain), symmetrised; force per length (2D) or per area (3D), user
    units.  ``asymmetry``: |C_raw - C_raw^T| / |C_raw| before that.  ``volume``: V, the
    area (volume) of the convex hull of the particle centres.  ``layer``: the outer layer's
    depth (user length); ``boundary``: particles in it.  ``directions``: (m, dim) unit
    vectors (2D: every degree from 0 to 179; 3D: a hemisphere); ``angles``: their angles in
    degrees (2D; 3D: None); ``E``: Young's modulus along each (C's unit); ``nu``: Poisson's
    ratio (2D; 3D: nan).  ``isotropy_index``: (max E - min E) / mean E.  ``zero_modes``:
    the strains C does not resist (engineering Voigt, each a unit Mandel vector; empty for
    a tensor of full rank, ``grfsim.linear.tensor.zero_modes``): where the uniaxial stress
    works on one, no strain balances it and E and nu are NaN (the isotropy index too).
    ``distance_to_isotropic``: |C - C_iso| / |C| (Mandel); ``bulk``, ``shear``: the nearest
    isotropic tensor's moduli.  ``iterations``, ``residuals``: CG per strain mode.  A
    periodic body's bulk tensor: volume the cell's, layer 0, boundary 0, and ``stress``,
    ``born``, ``rattlers``, ``periodic`` (``grfsim.linear.periodic``).
    ``balance``: the largest residual force on a free particle (k_c D0).  ``seconds``:
    (assembly, solves; the soft spot's held solves, when taken, are not in them).
    ``soft_spot``: whether one soft spot dominates the free particles' relaxation, and the
    index with it held affine (``grfsim.linear.soft_spot.SoftSpot``; a periodic cell's
    among its network's particles, held with no non-affine displacement)."""

    C: np.ndarray
    asymmetry: float
    volume: float
    layer: float
    boundary: int
    directions: np.ndarray
    angles: np.ndarray | None
    E: np.ndarray
    nu: np.ndarray
    isotropy_index: float
    distance_to_isotropic: float
    bulk: float
    shear: float
    iterations: list = field(default_factory=list)
    residuals: list = field(default_factory=list)
    balance: float = float("nan")
    seconds: tuple = ()
    # a periodic body (grfsim.linear.periodic): the cell's stress sigma0 (dim x dim, user
    # units, positive in tension), the Born term (Voigt) and the rattlers left out
    stress: list | None = None
    born: np.ndarray | None = None
    rattlers: int = 0
    periodic: bool = False
    zero_modes: list = field(default_factory=list)
    soft_spot: SoftSpot | None = None  # (grfsim.linear.soft_spot)
