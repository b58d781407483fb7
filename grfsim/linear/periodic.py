"""The elastic tensor of a periodic body (SPEC sections 8 and 10): the affine strain applied
to the cell itself, the non-affine relaxation solved with the body's Hessian.

With pair vectors d = x_j - x_i (minimum image), D = |d|, n = d / D, phi' and phi'' the pair
energy's derivatives (phi' > 0 pulls), V the cell's area (volume), the Cauchy (virial) stress
is ``sigma = (1/V) sum_pairs (phi' / D) d (x) d``.  The cell deformed by F = I + eps (eps
symmetric, small) moves the particles to F x + u; linearised at force balance,

    d sigma = C_Born : eps + eps sigma0 + sigma0 eps - tr(eps) sigma0 - (1/V) Xi^T H^+ Xi eps

    C_Born = (1/V) sum_pairs (phi'' - phi' / D) D^2 n n n n           (Born; Lutsko 1989)
    (Xi eps)_i = sum_j K_ij eps d_ij                                 (the affine strain's force on i)
    H u = Xi eps                                                     (the particles relax)

(Maloney and Lemaitre 2006).  The stress terms vanish for a body at zero stress.  ``C`` (Voigt,
engineering shear strain) is d sigma_I / d e_J; with a stress that is not isotropic it is not
symmetric: its asymmetry is reported and its symmetric part kept, as for a finite body.

The floppy modes: the global translation is removed by holding one particle (Xi eps sums to
zero over the body, so the held particle carries no reaction and u differs from H^+ Xi eps by
a translation, which moves no pair); rattlers, particles with fewer than dim + 1 stiff pairs
(found by pruning repeatedly, as in jammed packings), are left out with their pairs: a
particle held by dim or fewer force-free pairs follows its neighbours exactly (its pairs'
Born stiffness is cancelled by its own relaxation), so it adds nothing to C.  What floppy
modes remain take no load; conjugate gradients solves the consistent system.
"""
from __future__ import annotations

import math
import time

import numpy as np
import warp as wp

from ..errors import InputError
from .hessian import PairSystem, banded_system, hessian_apply, vec_type
from .soft_spot import SoftSpot, checked_spot, non_affine
from .solve import DirichletSolver, check_balance
from .tensor import ElasticTensor, isotropy, strain_modes, uniaxial, voigt_stress, zero_mode_strains
from .tensor import directions as tensor_directions

STIFF = 1e-6  # a pair counts as a bond of the rigid network when its block is above this share of the largest


def pair_geometry(system: PairSystem) -> dict:
    """Host arrays per pair: i, j (m,); d (m, dim) minimum-image pair vectors; D (m,); n (m, dim);
    K (m, dim, dim) blocks; phi2 = n.K.n (phi''), pD = phi' / D (the transverse stiffness)."""
    i, j = system.pi.numpy().astype(np.int64), system.pj.numpy().astype(np.int64)
    x = system.position
    d = x[j] - x[i]
    if system.cell is not None:
        d = system.cell.separation(d)
    D = np.linalg.norm(d, axis=1)
    n = d / D[:, None]
    K = system.blocks.numpy().reshape(-1, system.dim, system.dim)
    phi2 = np.einsum("pa,pab,pb->p", n, K, n)
    pD = (np.einsum("paa->p", K) - phi2) / (system.dim - 1)
    return {"i": i, "j": j, "d": d, "D": D, "n": n, "K": K, "phi2": phi2, "pD": pD}


def rattlers(n: int, dim: int, g: dict, stiff: float = STIFF) -> np.ndarray:
    """(n,) mask of the rattlers: pruned repeatedly while they have fewer than dim + 1 pairs
    whose block norm exceeds ``stiff`` of the largest."""
    norm = np.linalg.norm(g["K"], axis=(1, 2))
    bond = norm > stiff * (norm.max() if norm.size else 0.0)
    i, j = g["i"][bond], g["j"][bond]
    out = np.zeros(n, dtype=bool)
    while True:
        live = ~out[i] & ~out[j]
        deg = np.bincount(i[live], minlength=n) + np.bincount(j[live], minlength=n)
        new = ~out & (deg < dim + 1)
        if not new.any():
            return out
        out |= new


def affine_forces(g: dict, n: int, eps: np.ndarray) -> np.ndarray:
    """(n, dim) Xi eps: each particle's force from the affine strain eps of every pair vector
    (K_ij eps d_ij on i, its opposite on j)."""
    f = np.einsum("pab,pb->pa", g["K"], g["d"] @ eps.T)
    out = np.zeros((n, g["d"].shape[1]))
    for a in range(out.shape[1]):
        out[:, a] = np.bincount(g["i"], f[:, a], minlength=n) - np.bincount(g["j"], f[:, a], minlength=n)
    return out


def affine_stress(g: dict, volume: float, eps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Born : eps, sigma0): the Born term's stress for the strain eps and the stress itself."""
    w = (g["phi2"] - g["pD"]) * g["D"] ** 2
    s = np.einsum("pa,ab,pb->p", g["n"], eps, g["n"]) * w
    born = np.einsum("p,pa,pb->ab", s, g["n"], g["n"]) / volume
    sigma0 = np.einsum("p,pa,pb->ab", g["pD"], g["d"], g["d"]) / volume
    return born, sigma0


def _pruned(system: PairSystem, keep: np.ndarray) -> PairSystem:
    """The system with only the pairs ``keep`` (a mask)."""
    dev = system.device
    idx = np.nonzero(keep)[0]
    blocks = system.blocks.numpy()[idx]
    return PairSystem(dim=system.dim, n=system.n, device=dev,
                      pi=wp.array(system.pi.numpy()[idx], dtype=wp.int32, device=dev),
                      pj=wp.array(system.pj.numpy()[idx], dtype=wp.int32, device=dev),
                      blocks=wp.array(blocks, dtype=system.blocks.dtype, device=dev),
                      force=wp.zeros_like(system.force), position=system.position,
                      stiffness_unit=system.stiffness_unit, length_unit=system.length_unit, cell=system.cell)


def periodic_tensor(system: PairSystem, *, tol: float = 1e-10, maxiter: int | None = None,
                    method: str = "auto", held: np.ndarray | None = None) -> dict:
    """The Voigt tensor of a periodic pair system (user units: force per length in 2D, per
    area in 3D).  Returns {C_raw, C_affine (Born and stress terms), C_born, stress (sigma0,
    (dim, dim)), rattlers, iterations, residuals, seconds_assembly, non_affine (n,): each
    network particle's |u - mean u|^2 summed over the unit strains (the relaxation is the
    non-affine displacement; its mean, a translation, moves no pair), affine: the network's
    |eps (x - x_c)|^2 summed alike, network: (n,) mask of the particles that relax}.
    ``held``: particles also held (no non-affine displacement: grfsim.linear.soft_spot)."""
    cell, dim, n = system.cell, system.dim, system.n
    if cell is None or not all(cell.periodic):
        raise InputError("cell", "the bulk tensor needs a body periodic along every axis")
    V = cell.measure
    g = pair_geometry(system)
    rat = rattlers(n, dim, g)
    if rat.all():
        raise InputError("position", "no particle of the body has dim + 1 stiff pairs: it has no rigid network")
    keep = ~rat[g["i"]] & ~rat[g["j"]]
    g = {k: (v[keep] if isinstance(v, np.ndarray) and v.shape[:1] == keep.shape else v) for k, v in g.items()}
    free = np.repeat(~rat[:, None], dim, axis=1)
    free[int(np.argmin(rat)), :] = False  # hold one particle of the network: no global translation
    if held is not None:
        free[held, :] = False
    sub = _pruned(system, keep)
    solver = DirichletSolver(sub, free, tol=tol, maxiter=maxiter, method=method)
    modes = strain_modes(dim)
    xi = [affine_forces(g, n, e) for e in modes]
    nv = len(modes)
    C_aff, C_born, C_rel = np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros((nv, nv))
    its, res = [], []
    vec = vec_type(dim)
    net = ~rat
    x = system.position - system.position[net].mean(axis=0)
    a, scale = np.zeros(n), 0.0
    for J, eps in enumerate(modes):
        born, sigma0 = affine_stress(g, V, eps)
        C_born[:, J] = voigt_stress(born)
        C_aff[:, J] = voigt_stress(born + eps @ sigma0 + sigma0 @ eps - np.trace(eps) * sigma0)
        u, it = solver.solve_force(xi[J])
        Hu = hessian_apply(sub, wp.array(u, dtype=vec, device=system.device)).numpy()
        r = np.where(free, Hu - xi[J], 0.0)
        res.append(float(np.linalg.norm(r) / max(np.linalg.norm(np.where(free, xi[J], 0.0)), 1e-300)))
        its.append(int(it))
        for I in range(nv):
            C_rel[I, J] = -float(np.einsum("ia,ia->", xi[I], u)) / V
        a[net] += non_affine(u[net], u[net].mean(axis=0))
        scale += float(np.sum((x[net] @ eps.T) ** 2))
    _, sigma0 = affine_stress(g, V, modes[0])
    return {"C_raw": C_aff + C_rel, "C_affine": C_aff, "C_born": C_born, "stress": sigma0, "rattlers": int(rat.sum()),
            "iterations": its, "residuals": res, "seconds_assembly": solver.seconds_assembly,
            "non_affine": a, "affine": scale, "network": net}


def periodic_soft_spot(system: PairSystem, out: dict, **solve) -> SoftSpot:
    """The soft-spot figures of a periodic cell (``periodic_tensor``'s ``out``): the spot
    among the network's particles, held with no non-affine displacement where checked."""
    return checked_spot(system, out["non_affine"], out["network"], out["affine"], out["C_raw"],
                        lambda particles: periodic_tensor(system, held=particles, **solve)["C_raw"],
                        None if system.cell is None else system.cell.separation)


def bulk_tensor(body, *, balance_tol: float, check: bool = True, force=None, tol: float = 1e-10,
                maxiter: int | None = None, device: str = "cpu", method: str = "auto"):
    """The periodic body's elastic tensor (an ``ElasticTensor``: volume the cell's, no
    boundary layer; stress, born, rattlers and periodic set).  Every particle must be at
    force balance (``balance_tol``, k_c D0)."""
    t0 = time.perf_counter()
    if body.n < body.dim + 2:
        raise InputError("position", f"a body needs at least {body.dim + 2} particles, got {body.n}")
    system = banded_system(body, force=force, device=device)
    balance = check_balance(system, np.ones(body.n, dtype=bool), balance_tol)[0] if check else float("nan")
    t1 = time.perf_counter()
    out = periodic_tensor(system, tol=tol, maxiter=maxiter, method=method)
    Craw = out["C_raw"]
    C = 0.5 * (Craw + Craw.T)
    nd = tensor_directions(body.dim)
    E, nu = uniaxial(C, nd)
    iso = isotropy(C)
    return ElasticTensor(C=C, asymmetry=float(np.linalg.norm(Craw - Craw.T) / np.linalg.norm(Craw)),
                         volume=body.cell.measure, layer=0.0, boundary=0, directions=nd,
                         angles=np.degrees(np.arctan2(nd[:, 1], nd[:, 0])) if body.dim == 2 else None,
                         E=E, nu=nu, isotropy_index=iso["spread"], distance_to_isotropic=iso["distance"],
                         bulk=iso["bulk"], shear=iso["shear"], iterations=out["iterations"],
                         residuals=out["residuals"], balance=balance,
                         seconds=(t1 - t0 + out["seconds_assembly"], time.perf_counter() - t1 - out["seconds_assembly"]),
                         stress=out["stress"].tolist(), born=out["C_born"], rattlers=out["rattlers"], periodic=True,
                         zero_modes=zero_mode_strains(C),
                         soft_spot=periodic_soft_spot(system, out, tol=tol, maxiter=maxiter, method=method))


def pressure(stress) -> float:
    """The mean normal stress -tr(sigma) / dim (positive in compression)."""
    s = np.asarray(stress, dtype=np.float64)
    return -float(np.trace(s)) / s.shape[0] if s.size else math.nan
