"""Prescribed displacements on a set B, the rest F relaxed: ``H_FF u_F = -H_FB u_B`` (SPEC 8).

The system keeps all n particles: a prescribed degree of freedom's row and column leave H
and an identity takes its diagonal, and its value moves to the right-hand side, so that

    A x = b,  A = P H P + (I - P) + P W,  b = P (W a - H u_B) + (I - P) u_B

(P the 0/1 diagonal of free degrees of freedom, W springs to prescribed anchor points a, e.g.
wall contacts) and x is the whole displacement.  A is assembled as a Warp BSR matrix of
dim x dim blocks and solved by conjugate gradients: ``warp.optim.linear.cg`` on any device
("warp"), or on the host over the same triplets as a SciPy CSR matrix, by SciPy's CG
("scipy") or by ``host_pcg`` here ("host", the CPU's default: bench/linear.py times all
three).  The reactions are H x.

The preconditioner: block Jacobi (each particle's diagonal block inverted), or on the host
one V-cycle of smoothed-aggregation algebraic multigrid (PyAMG, the body's rigid-body modes
as its near-null space).  Block Jacobi's CG needs iterations ~ the body's size in particles;
multigrid's stay ~ 10-20 at any size, for a set-up of a few matvecs' worth per level, so
"auto" takes it on the host from ``AMG_FROM`` free degrees of freedom (bench/linear.py).
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
import warp as wp
import warp.optim.linear as wla
import warp.sparse as wsp

from ..errors import GrfsimError, InputError
from .hessian import PairSystem, assemble, assemble_triplets, hessian_apply, vec_type

PRECONDITIONERS = ("auto", "block_jacobi", "amg")
AMG_FROM = 20_000  # free degrees of freedom from which "auto" takes multigrid on the host
# Warp's CG: "float64" throughout, or "float32": the matrix and the preconditioner in float32
# (half the bytes a matvec reads), CG in float32 to INNER_TOL, refined in float64 (the true
# residual b - A x in float64, the correction solved again) until it meets tol; "auto":
# float32 from FLOAT32_FROM free degrees of freedom (H100, bench/linear.py: 0.82x float64's
# speed at 2.1e5, 1.28x at 2.1e6, each to tol 1e-10)
MATVECS = ("auto", "float64", "float32")
WARP_MATVEC = "auto"
FLOAT32_FROM = 2_000_000
INNER_TOL, MAX_REFINEMENTS = 1e-5, 12
# a float32 solve takes at most this share of maxiter; one that leaves the true residual no
# smaller hands the solve to float64 (1000x GRF seed 2: float32 CG ran all 34,470 iterations
# to a relative residual of 1.7e3, H200, 04c2432)
INNER_MAXITER_SHARE = 0.25
log = logging.getLogger("grfsim.linear")


def warp_matvec(matvec: str | None, n_free: int) -> str:
    """Warp's CG's arithmetic for ``n_free`` free degrees of freedom: ``matvec`` (None:
    ``WARP_MATVEC``), "auto" made "float32" from ``FLOAT32_FROM``, else "float64"."""
    matvec = WARP_MATVEC if matvec is None else matvec
    if matvec not in MATVECS:
        raise InputError("matvec", f"must be one of {MATVECS}, got {matvec!r}")
    if matvec == "auto":
        return "float32" if n_free >= FLOAT32_FROM else "float64"
    return matvec


class _NonFinite(Exception):
    """Warp's CG reached a non-finite residual (args: the iteration)."""


def _stop_if_non_finite(iteration, residual, tol) -> None:
    """Warp's CG callback (every check_every iterations): a NaN residual stays NaN, and
    Warp's CG would run to maxiter on it (1000x seed 2's float32 solve: 34,470 iterations)."""
    if not math.isfinite(float(residual)):
        raise _NonFinite(int(iteration))


class NotConverged(GrfsimError, RuntimeError):
    """CG stopped at its iteration limit above its tolerance: names both."""


class NotPositiveDefinite(NotConverged):
    """CG met a direction of non-positive curvature: the state is not a stable equilibrium
    (or the constrained body has a floppy mode the load excites)."""


class NotAtBalance(InputError):
    """The body is not at force balance: names the largest residual force and the tolerance."""

    def __init__(self, field: str, message: str, residual: float = float("nan"), tolerance: float = float("nan")):
        self.residual = residual
        self.tolerance = tolerance
        super().__init__(field, message)

    def __reduce__(self):
        return (type(self), (self.field, self.message, self.residual, self.tolerance))


def check_balance(system: PairSystem, free: np.ndarray, tol: float) -> tuple[float, float]:
    """Largest residual force over free particles (``free``: (n,) booleans), in k_c D0 and in
    user force.  Raises ``NotAtBalance`` above ``tol`` (k_c D0, k_c the largest particle's)."""
    if not (tol > 0 and math.isfinite(tol)):
        raise InputError("balance_tol", f"must be a finite number > 0 (k_c D0), got {tol}")
    F = np.linalg.norm(system.force.numpy(), axis=1)
    F = np.where(free, F, 0.0)
    i = int(np.argmax(F))
    user = float(F[i])
    unit = system.stiffness_unit * system.length_unit
    rel = user / unit
    if rel > tol:
        raise NotAtBalance("balance_tol", f"the body is not at force balance: the largest residual force on a free "
                                          f"particle is {rel:.3g} k_c D0 ({user:.6g} in the body's units, particle "
                                          f"{i}), above the tolerance balance_tol = {tol:.3g} k_c D0 (k_c = "
                                          f"{system.stiffness_unit:.6g}, D0 = {system.length_unit:.6g}); cure the "
                                          "body to rest first (a body off balance has no linear response)",
                           residual=rel, tolerance=tol)
    return rel, user


@dataclass
class Solution:
    """One solve.  ``u``: (n, dim) displacements (user length); ``reaction``: (n, dim) H u,
    the force the surroundings apply to each particle (user force; zero on a free particle
    to the solve's tolerance, the wall springs' force where there are springs);
    ``iterations``: CG iterations; ``residual``: |b - A x| / |b| recomputed after the solve."""

    u: np.ndarray
    reaction: np.ndarray
    iterations: int
    residual: float
    seconds: float


def default_maxiter(n_dof: int) -> int:
    """CG needs ~ sqrt(condition) ~ the body's size in particles; 20 sqrt(n_dof) bounds it
    with a wide margin for a connected body (bench/linear.py: iterations against size)."""
    return max(1000, int(20 * math.sqrt(n_dof)))


class DirichletSolver:
    """Assemble once, solve for several prescribed displacements.

    ``free``: (n, dim) booleans (True: relaxed); ``springs``: (n, dim) extra diagonal
    stiffness on free degrees of freedom (user stiffness), or None; ``tol``: CG's relative
    residual; ``method``: "warp", "scipy", "host", or "auto" ("host" on the CPU, "warp" on CUDA);
    ``preconditioner``: "block_jacobi", "amg" (host methods only) or "auto" (multigrid on
    the host from ``AMG_FROM`` free degrees of freedom, block Jacobi otherwise); ``matvec``:
    Warp's CG's arithmetic, "float64", "float32" with float64 refinement, or "auto" (float32
    from ``FLOAT32_FROM`` free degrees of freedom) (``MATVECS``; None: ``WARP_MATVEC``)."""

    def __init__(self, system: PairSystem, free: np.ndarray, springs: np.ndarray | None = None, *,
                 tol: float = 1e-10, maxiter: int | None = None, method: str = "auto",
                 preconditioner: str = "auto", matvec: str | None = None):
        if method not in ("auto", "warp", "scipy", "host"):
            raise InputError("method", f"must be 'auto', 'warp', 'scipy' or 'host', got {method!r}")
        if preconditioner not in PRECONDITIONERS:
            raise InputError("preconditioner", f"must be one of {PRECONDITIONERS}, got {preconditioner!r}")
        if method == "auto":  # the host CG on the CPU (bench/linear.py: ~100x Warp's there), Warp on a GPU
            method = "host" if str(system.device) == "cpu" else "warp"
        if preconditioner == "amg" and method == "warp":
            raise InputError("preconditioner", "'amg' runs on the host: take method 'host' or 'scipy' with it")
        self.free = np.asarray(free, dtype=bool)
        self.matvec = warp_matvec(matvec, int(self.free.sum())) if method == "warp" else "float64"
        if preconditioner == "auto":
            host_amg = method != "warp" and int(self.free.sum()) >= AMG_FROM
            preconditioner = "amg" if host_amg else "block_jacobi"
        self.system, self.method, self.preconditioner, self.tol = system, method, preconditioner, float(tol)
        self.springs = np.zeros(self.free.shape) if springs is None else np.asarray(springs, dtype=np.float64)
        self.maxiter = maxiter or default_maxiter(int(self.free.sum()))
        self.float64_fallbacks = 0  # float32 solves that failed and were done in float64 (_float64_instead)
        t0 = time.perf_counter()
        if method == "warp":
            self.A = assemble(system, self.free, self.springs)
            self.M = wla.preconditioner(self.A, "block_jacobi_direct")
            if self.matvec == "float32":
                self.A32 = wsp.bsr_copy(self.A, scalar_type=wp.float32)
                self.M32 = wla.preconditioner(self.A32, "block_jacobi_direct")
        else:
            self._host_setup(*assemble_triplets(system, self.free, self.springs))
        wp.synchronize_device(system.device)
        self.seconds_assembly = time.perf_counter() - t0

    def _host_setup(self, rows, cols, vals):
        """CSR on the host from the same triplets, and the preconditioner."""
        import scipy.sparse as sp
        import scipy.sparse.linalg as spl

        d, n = self.system.dim, self.system.n
        r, c, v = rows.numpy(), cols.numpy(), vals.numpy()
        a, shape = np.arange(d), (len(r), d, d)
        R = np.broadcast_to(r[:, None, None] * d + a[None, :, None], shape)  # block row -> scalar rows
        C = np.broadcast_to(c[:, None, None] * d + a[None, None, :], shape)
        self.A_host = sp.csr_matrix((v.ravel(), (R.ravel(), C.ravel())), shape=(n * d, n * d))
        self.A_host.sum_duplicates()
        if self.preconditioner == "amg":
            self.M_host = amg_preconditioner(self.A_host, self.system)
            return
        blocks = np.zeros((n, d, d))
        on = r == c
        np.add.at(blocks, r[on], v[on])
        inv = np.linalg.pinv(blocks)  # zero-safe: a rattler's empty block inverts to zero
        self.M_host = spl.LinearOperator((n * d, n * d), dtype=np.float64,
                                         matvec=lambda x: np.einsum("nij,nj->ni", inv, x.reshape(-1, d)).ravel())

    def solve(self, prescribed: np.ndarray, anchors: np.ndarray | None = None) -> Solution:
        """``prescribed``: (n, dim) displacements, read on prescribed degrees of freedom;
        ``anchors``: (n, dim) displacements of the springs' anchor points (user length)."""
        s, dev, dim = self.system, self.system.device, self.system.dim
        vec = vec_type(dim)
        t0 = time.perf_counter()
        P = self.free.astype(np.float64)
        uB = np.where(self.free, 0.0, np.asarray(prescribed, dtype=np.float64))
        HuB = hessian_apply(s, wp.array(uB, dtype=vec, device=dev)).numpy()
        a = np.zeros_like(uB) if anchors is None else np.asarray(anchors, dtype=np.float64)
        b = P * (self.springs * a - HuB) + (1 - P) * uB
        if self.method == "warp":
            x, iters = self._cg_warp(b)
        elif self.method == "scipy":
            x, iters = self._cg_scipy(b)
        else:
            x, iters = self._cg_host(b)
        xw = wp.array(x, dtype=vec, device=dev)
        if self.method == "warp":
            Ax = wp.zeros_like(xw)
            wsp.bsr_mv(self.A, xw, Ax)
            Ax = Ax.numpy()
        else:
            Ax = (self.A_host @ x.ravel()).reshape(x.shape)
        res = np.linalg.norm(Ax - b) / max(np.linalg.norm(b), np.finfo(float).tiny)
        reaction = hessian_apply(s, xw).numpy()
        return Solution(u=x, reaction=reaction, iterations=iters, residual=float(res),
                        seconds=time.perf_counter() - t0)

    def solve_force(self, force: np.ndarray) -> tuple[np.ndarray, int]:
        """x with A x = P f: the displacements (user length) under the forces ``f`` ((n, dim),
        user force) on the free degrees of freedom, the prescribed ones held at zero.
        Returns (x (n, dim), CG iterations)."""
        b = np.where(self.free, np.asarray(force, dtype=np.float64), 0.0)
        if self.method == "warp":
            return self._cg_warp(b)
        if self.method == "scipy":
            return self._cg_scipy(b)
        return self._cg_host(b)

    def _check(self, iters: int, rel: float):
        if not rel <= self.tol * 10:  # the recursive residual drifts from the true one by rounding
            raise NotConverged(f"CG stopped after {iters} iterations (maxiter = {self.maxiter}) at a relative "
                               f"residual {rel:.3g} above tol = {self.tol:.3g}: raise maxiter, or check that the "
                               "body is connected and at a stable balance")

    def _cg_warp(self, b: np.ndarray):
        dev, vec = self.system.device, vec_type(self.system.dim)
        bw = wp.array(b, dtype=vec, device=dev)
        xw = wp.zeros_like(bw)
        nb = float(np.linalg.norm(b))
        if nb == 0:
            return np.zeros_like(b), 0
        if self.matvec == "float32":
            return self._cg_refined(b, nb)
        return self._cg_float64(bw, xw, nb, 0)

    def _cg_float64(self, bw, xw, nb: float, before: int):
        """Warp's float64 CG from ``xw``: (x, iterations with ``before`` added)."""
        # atol 0: Warp's CG then stops at tol |b| (with atol None it takes atol = tol, an absolute
        # bound that stops a small |b| early)
        try:
            iters, rnorm, _ = wla.cg(self.A, bw, xw, tol=self.tol, atol=0.0, maxiter=self.maxiter, M=self.M,
                                     check_every=10, callback=_stop_if_non_finite)
        except _NonFinite as e:
            raise NotConverged(f"CG's residual became non-finite after {e.args[0]} iterations: the stiffness "
                               "matrix or its block-Jacobi preconditioner is singular (check that the body is "
                               "connected and at a stable balance: the soft-spot check names soft particles)") from e
        self._check(before + int(iters), float(rnorm) / nb)
        return xw.numpy().reshape(-1, self.system.dim), before + int(iters)

    def _cg_refined(self, b: np.ndarray, nb: float):
        """Mixed precision: the correction d of A d = r by float32 CG (to INNER_TOL of |r|, or
        what brings |r| to tol |b|), x += d in float64, r = b - A x by a float64 matvec; until
        |r| <= tol |b|.  Returns (x, the float32 CG iterations in all)."""
        dev, d = self.system.device, self.system.dim
        vec, vec32 = vec_type(d), (wp.vec2f if d == 2 else wp.vec3f)
        x = np.zeros_like(b)
        r, iters = b.copy(), 0
        cap = max(10, int(INNER_MAXITER_SHARE * self.maxiter))
        for _ in range(MAX_REFINEMENTS):
            nr = float(np.linalg.norm(r))
            if nr <= self.tol * nb or iters >= self.maxiter:
                break
            tol = max(INNER_TOL, 0.5 * self.tol * nb / nr)
            r32 = wp.array(r.astype(np.float32), dtype=vec32, device=dev)
            d32 = wp.zeros_like(r32)
            try:
                k, _, _ = wla.cg(self.A32, r32, d32, tol=tol, atol=0.0, maxiter=min(cap, self.maxiter - iters),
                                 M=self.M32, check_every=10, callback=_stop_if_non_finite)
            except _NonFinite as e:
                return self._float64_instead(b, x, nb, iters + e.args[0], "went non-finite")
            iters += int(k)
            trial = x + d32.numpy().astype(np.float64).reshape(b.shape)
            Ax = wp.zeros(len(x), dtype=vec, device=dev)
            wsp.bsr_mv(self.A, wp.array(trial, dtype=vec, device=dev), Ax)
            r_trial = b - Ax.numpy().reshape(b.shape)
            if not float(np.linalg.norm(r_trial)) < nr:
                return self._float64_instead(b, x, nb, iters, "left the residual no smaller")
            x, r = trial, r_trial
        if not float(np.linalg.norm(r)) <= self.tol * 10 * nb:  # (float32's refinements used up)
            return self._float64_instead(b, x, nb, iters, "did not reach the tolerance")
        return x, iters

    def _float64_instead(self, b: np.ndarray, x: np.ndarray, nb: float, iters: int, why: str):
        """The float32 CG failed (went non-finite: a near-singular block of the preconditioner
        can overflow in float32; left the true residual no smaller; or ran out of refinements
        above the tolerance): the solve goes on in float64 from the refinement's x so far."""
        vec = vec_type(self.system.dim)
        self.float64_fallbacks += 1
        log.warning("linear: float32 CG %s after %d iterations; solving in float64 instead", why, iters)
        dev = self.system.device
        return self._cg_float64(wp.array(b, dtype=vec, device=dev), wp.array(x, dtype=vec, device=dev), nb, iters)

    def _cg_host(self, b: np.ndarray):
        x, iters, rel = host_pcg(self.A_host, self.M_host.matvec, b.ravel(), self.tol, self.maxiter)
        self._check(iters, rel)
        return x.reshape(b.shape), iters

    def _cg_scipy(self, b: np.ndarray):
        import scipy.sparse.linalg as spl

        count = [0]

        def cb(_):
            count[0] += 1

        rhs = b.ravel()
        if not np.any(rhs):
            return np.zeros_like(b), 0
        x, _ = spl.cg(self.A_host, rhs, rtol=self.tol, atol=0.0, maxiter=self.maxiter, M=self.M_host, callback=cb)
        self._check(count[0], float(np.linalg.norm(self.A_host @ x - rhs) / np.linalg.norm(rhs)))
        return x.reshape(b.shape), count[0]


def rigid_modes(position: np.ndarray, periodic: bool) -> np.ndarray:
    """(n dim, m) the body's rigid-body modes, multigrid's near-null space: the dim
    translations, and the rotations about the centroid (none in a periodic cell, where a
    rotation is not a mode)."""
    n, d = position.shape
    x = position - position.mean(axis=0)
    modes = [np.eye(d)[a][None, :].repeat(n, 0) for a in range(d)]
    if not periodic:
        for a, b in ((0, 1),) if d == 2 else ((0, 1), (1, 2), (2, 0)):
            m = np.zeros((n, d))
            m[:, a], m[:, b] = -x[:, b], x[:, a]
            modes.append(m)
    return np.column_stack([m.ravel() for m in modes])


def amg_preconditioner(A, system: PairSystem):
    """One V-cycle of smoothed-aggregation multigrid (PyAMG) on A as a LinearOperator.  A
    degree of freedom with no stiffness (a rattler's) gets a unit diagonal in the hierarchy's
    copy of A: its right-hand side is zero, so its value stays zero, as block Jacobi's
    zero-safe inverse leaves it.

    The set-up and the cycles run with one BLAS thread: their dense algebra is many small
    products (an aggregate's QR, the coarse solve), which threads only slow down (on a busy
    2-core machine, a 2.3e5-unknown set-up took 8 s threaded, 1.5 s on one)."""
    import pyamg
    import scipy.sparse as sp
    import scipy.sparse.linalg as spl
    from threadpoolctl import threadpool_limits

    d = system.dim
    empty = A.diagonal() == 0
    A_mg = A + sp.diags(empty.astype(np.float64)) if empty.any() else A
    B = rigid_modes(np.asarray(system.position, dtype=np.float64), system.cell is not None)
    with threadpool_limits(1):
        cycle = pyamg.smoothed_aggregation_solver(A_mg.tobsr(blocksize=(d, d)), B=B, max_coarse=500).aspreconditioner()

    def apply(r):
        with threadpool_limits(1):
            return cycle.matvec(r)
    return spl.LinearOperator(A.shape, matvec=apply, dtype=np.float64)


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    # einsum, not np.dot: OpenBLAS threads its dot above ~1e4 entries, and on a loaded
    # 2-core machine that made a 21,000-unknown solve take 41 s instead of 1.9 s
    return float(np.einsum("i,i->", a, b))


def host_pcg(A, M, b: np.ndarray, tol: float, maxiter: int) -> tuple[np.ndarray, int, float]:
    """Preconditioned CG on the host: ``A`` a SciPy sparse matrix, ``M(r)`` the
    preconditioner.  Stops when |r| <= tol |b|.  Returns (x, iterations, |b - A x| / |b|)."""
    x = np.zeros_like(b)
    nb = math.sqrt(_dot(b, b))
    if nb == 0:
        return x, 0, 0.0
    r = b.copy()
    z = M(r)
    p = z.copy()
    rz = _dot(r, z)
    k = 0
    while k < maxiter and math.sqrt(_dot(r, r)) > tol * nb:
        Ap = A @ p
        pAp = _dot(p, Ap)
        if not pAp > 0:  # not positive definite along p: an unstable or floppy state
            raise NotPositiveDefinite(f"CG met non-positive curvature p.Ap = {pAp:.3g} at iteration {k} "
                                      f"(relative residual {math.sqrt(_dot(r, r)) / nb:.3g}): the body is not "
                                      "at a stable balance under these constraints")
        alpha = rz / pAp
        x += alpha * p
        r -= alpha * Ap
        z = M(r)
        rz, rz_old = _dot(r, z), rz
        p = z + (rz / rz_old) * p
        k += 1
    res = b - A @ x
    return x, k, math.sqrt(_dot(res, res)) / nb
