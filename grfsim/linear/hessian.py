"""The stiffness (Hessian) of a body's elastic pair forces, per pair, and its assembly.

For a central pair energy phi(D) with phi'(D) = f the pair force of SPEC section 1 (positive
attracts), ``n = (x_j - x_i) / D``:

    K_ij = phi''(D) n n^T + (phi'(D) / D) (I - n n^T)                        (dim x dim)
    H_ii += K_ij,  H_jj += K_ij,  H_ij = H_ji = -K_ij                        (H = d^2 U / dx dx)

The pair's f and df/dD come from its contact law (``grfsim.laws``: ``hessian_pair``); the
Hertz law's are f = -(4/3) E* sqrt(R*) delta^(3/2), df/dD = 2 E* sqrt(R* delta).  For the
banded force (no dashpots: the elastic part), with band r on edges e_r < e_r+1,
``B_r = (E_r - E_r+1) / 2``, ``E_e = erf(beta (D - e))``, ``g = D - (r_i + r_j)``:

    phi'(D)  = sum_r k_r g B_r
    phi''(D) = sum_r k_r (B_r + g B_r'),   B_r' = (beta / sqrt(pi)) [exp(-beta^2 (D - e_r)^2)
                                                               - exp(-beta^2 (D - e_r+1)^2)]

exactly the derivative of the force the engine integrates (same edges, series rule for k and
beta, same cut at the last edge + BAND_TAIL / beta), so the kink at contact is resolved by
beta as the dynamics sees it.  A plain spring network (phi' = k (D - L), phi'' = k) goes
through the same blocks: it is what the lattice checks use.

A ``PairSystem`` holds the pairs, their blocks and the residual force on each particle, on a
Warp device.  Units: positions in the user's length; blocks in the user's stiffness
(force / length); forces in the user's force.
"""

import functools
from dataclasses import dataclass

import numpy as np
import warp as wp
import warp.sparse as wsp

from ..body import Body
from ..kernels.pair import min_image_func
from .. import laws
from ..laws import banded as banded_law, hertz as hertz_law
from ..laws.banded import series
from .pairs import pair_list



def block_type(dim: int):
    return wp.types.matrix((dim, dim), wp.float64)


def vec_type(dim: int):
    return wp.types.vector(dim, wp.float64)


@dataclass
class PairSystem:
    """Pairs and their stiffness blocks for one linearisation.

    ``pi, pj``: (m,) int32, i < j; ``blocks``: (m,) dim x dim float64 K_ij (user stiffness);
    ``force``: (n,) float64 vectors, the residual (elastic) force on each particle (user
    force); ``position``: (n, dim) host copy (user length); ``stiffness_unit`` and
    ``length_unit``: the k_c and D0 that the balance tolerance is measured in.
    """

    dim: int
    n: int
    device: str
    pi: wp.array
    pj: wp.array
    blocks: wp.array
    force: wp.array
    position: np.ndarray
    stiffness_unit: float
    length_unit: float
    cell: object = None

    @property
    def n_pairs(self) -> int:
        return self.pi.shape[0]


@functools.lru_cache(maxsize=None)
def _kernels(dim: int, periodic: bool = False):
    """{law name: kernel, "springs": kernel}: each pair's block K_ij and its force, by the
    contact law (its f and df/dD from grfsim.laws) or a spring."""
    vec, mat, d = vec_type(dim), block_type(dim), wp.float64
    module = f"grfsim_linear_hessian_{dim}d" + ("_periodic" if periodic else "")
    sep = min_image_func(dim, "float64", (True,) * dim if periodic else ())

    @wp.func
    def block(n: vec, D: d, f: d, dfdD: d) -> mat:
        nn = wp.outer(n, n)
        return dfdD * nn + (f / D) * (wp.identity(n=wp.static(dim), dtype=d) - nn)

    @wp.func
    def store(q: int, i: int, j: int, n: vec, D: d, f: d, dfdD: d, length: d, K: wp.array(dtype=mat),
              F: wp.array(dtype=vec)):
        # a law's pair: its block, and its force on i and j (user force: f per D0 times D0)
        K[q] = block(n, D, f, dfdD)
        fi = (f * length) * n
        wp.atomic_add(F, i, fi)
        wp.atomic_sub(F, j, fi)

    @wp.kernel(enable_backward=False, module=module)
    def banded(X: wp.array(dtype=vec), radius: wp.array(dtype=d), attraction: wp.array(dtype=d),
               beta: wp.array(dtype=d), fields: wp.array(dtype=d, ndim=2), edge_base: wp.array(dtype=int),
               edge_scale: wp.array(dtype=d), law_kind: wp.array(dtype=int), law_value: wp.array(dtype=d),
               length: d, pi: wp.array(dtype=wp.int32), pj: wp.array(dtype=wp.int32),
               K: wp.array(dtype=mat), F: wp.array(dtype=vec), L: wp.vec3d):
        # X, radius, attraction in D0 (the engine's units, beta per D0); k's in user stiffness;
        # L: a periodic cell's edges (D0)
        q = wp.tid()
        i = pi[q]
        j = pj[q]
        dx = wp.static(sep)(X[j] - X[i], L)
        D = wp.length(dx)
        if D <= d(0.0):
            return
        n = dx / D
        rs = radius[i] + radius[j]
        Rs = attraction[i] + attraction[j]
        b = series(beta[i], beta[j])
        fd = banded_law.hessian_pair(D, rs, Rs, b, i, j, fields, edge_base, edge_scale, law_kind, law_value)
        f = fd[0]
        dfdD = fd[1]
        store(q, i, j, n, D, f, dfdD, length, K, F)

    @wp.kernel(enable_backward=False, module=module)
    def springs(X: wp.array(dtype=vec), k: wp.array(dtype=d), rest: wp.array(dtype=d),
                pi: wp.array(dtype=wp.int32), pj: wp.array(dtype=wp.int32),
                K: wp.array(dtype=mat), F: wp.array(dtype=vec), L: wp.vec3d):
        q = wp.tid()
        i = pi[q]
        j = pj[q]
        dx = wp.static(sep)(X[j] - X[i], L)
        D = wp.length(dx)
        n = dx / D
        f = k[q] * (D - rest[q])
        K[q] = block(n, D, f, k[q])
        wp.atomic_add(F, i, f * n)
        wp.atomic_sub(F, j, f * n)

    @wp.kernel(enable_backward=False, module=module)
    def hertz(X: wp.array(dtype=vec), radius: wp.array(dtype=d), modulus: wp.array(dtype=d), length: d,
              pi: wp.array(dtype=wp.int32), pj: wp.array(dtype=wp.int32), K: wp.array(dtype=mat),
              F: wp.array(dtype=vec), L: wp.vec3d):
        # X, radius in D0; modulus: E' D0 (user stiffness), so f * length is the user's force
        q = wp.tid()
        i = pi[q]
        j = pj[q]
        dx = wp.static(sep)(X[j] - X[i], L)
        D = wp.length(dx)
        if D <= d(0.0):
            return
        n = dx / D
        ri = radius[i]
        rj = radius[j]
        fd = hertz_law.hessian_pair(D, ri + rj, series(modulus[i], modulus[j]), ri * rj / (ri + rj))
        store(q, i, j, n, D, fd[0], fd[1], length, K, F)

    return {"banded": banded, "hertz": hertz, "springs": springs}


@functools.lru_cache(maxsize=None)
def _product_kernels(dim: int):
    """(apply, triplets, diag_triplets): H u pair by pair, and H's BSR triplets."""
    vec, mat, d = vec_type(dim), block_type(dim), wp.float64
    module = f"grfsim_linear_hessian_{dim}d"

    @wp.kernel(enable_backward=False, module=module)
    def apply(pi: wp.array(dtype=wp.int32), pj: wp.array(dtype=wp.int32), K: wp.array(dtype=mat),
              u: wp.array(dtype=vec), out: wp.array(dtype=vec)):
        # out = H u, pair by pair: (H u)_i += K (u_i - u_j), (H u)_j -= K (u_i - u_j)
        q = wp.tid()
        i = pi[q]
        j = pj[q]
        y = K[q] * (u[i] - u[j])
        wp.atomic_add(out, i, y)
        wp.atomic_sub(out, j, y)

    @wp.kernel(enable_backward=False, module=module)
    def triplets(pi: wp.array(dtype=wp.int32), pj: wp.array(dtype=wp.int32), K: wp.array(dtype=mat),
                 P: wp.array(dtype=vec), rows: wp.array(dtype=int), cols: wp.array(dtype=int),
                 vals: wp.array(dtype=mat)):
        # P: 1 on a free degree of freedom, 0 on a prescribed one (its row and column leave H)
        q = wp.tid()
        i = pi[q]
        j = pj[q]
        Pi = wp.diag(P[i])
        Pj = wp.diag(P[j])
        k = K[q]
        rows[4 * q] = i
        cols[4 * q] = i
        vals[4 * q] = Pi * k * Pi
        rows[4 * q + 1] = j
        cols[4 * q + 1] = j
        vals[4 * q + 1] = Pj * k * Pj
        rows[4 * q + 2] = i
        cols[4 * q + 2] = j
        vals[4 * q + 2] = -(Pi * k * Pj)
        rows[4 * q + 3] = j
        cols[4 * q + 3] = i
        vals[4 * q + 3] = -(Pj * k * Pi)

    @wp.kernel(enable_backward=False, module=module)
    def diag_triplets(P: wp.array(dtype=vec), W: wp.array(dtype=vec), offset: int, rows: wp.array(dtype=int),
                      cols: wp.array(dtype=int), vals: wp.array(dtype=mat)):
        # identity on prescribed degrees of freedom, springs W (to a prescribed point) on free ones
        i = wp.tid()
        p = P[i]
        one = vec()
        for c in range(wp.static(dim)):
            one[c] = d(1.0)
        rows[offset + i] = i
        cols[offset + i] = i
        vals[offset + i] = wp.diag(one - p + wp.cw_mul(p, W[i]))

    return apply, triplets, diag_triplets


def default_force(body: Body):
    """The engine's default force of the body's law, without dashpots (banded bilinear, with
    the tensile band when the body has one; Hertz undamped)."""
    return laws.of(body).default_force(body).without_damping()


def banded_system(body: Body, *, force=None, device: str = "cpu") -> PairSystem:
    """Pairs, blocks and residual forces of a body under its contact law's elastic force
    (float64): the banded force, or the Hertz law (``grfsim.laws``)."""
    from ..units import units_for

    law = laws.of(body)
    force = force or default_force(body)
    n, dim = body.n, body.dim
    D0 = units_for(body).D0
    vec = vec_type(dim)
    cell = body.cell
    if cell is not None and not all(cell.periodic):
        raise ValueError("the linear response of a partly periodic cell is not implemented")
    position = np.array(body.position, dtype=np.float64) if cell is None else cell.wrap(body.position)[0]

    def arr(a, dtype=wp.float64):
        return wp.array(np.ascontiguousarray(a, dtype=np.float64), dtype=dtype, device=device)

    X = arr(position / D0, vec)
    radius = arr(body.radius / D0)
    (attraction, beta, top), args = law.hessian_inputs(body, force, D0, arr, device)
    cell_d0 = cell.scaled(1.0 / D0) if cell is not None else None
    pi, pj = pair_list(X, radius, attraction, beta, top, device, cell=cell_d0)
    m = pi.shape[0]
    K = wp.zeros(m, dtype=block_type(dim), device=device)
    F = wp.zeros(n, dtype=vec, device=device)
    if m:
        kernel = _kernels(dim, cell is not None)[law.NAME]
        L = wp.vec3d(*cell_d0.kernel_lengths()) if cell is not None else wp.vec3d(0.0, 0.0, 0.0)
        wp.launch(kernel, m, inputs=[X, radius] + args + [wp.float64(D0), pi, pj, K, F, L], device=device)
    return PairSystem(dim=dim, n=n, device=device, pi=pi, pj=pj, blocks=K, force=F,
                      position=position, stiffness_unit=float(np.max(body.k_c)), length_unit=D0, cell=cell)


def spring_system(position: np.ndarray, pairs: np.ndarray, k, rest=None, *, device: str = "cpu",
                  cell=None) -> PairSystem:
    """A plain network of linear springs: ``pairs`` (m, 2), stiffness ``k`` and rest length
    ``rest`` (scalars or (m,); rest default: the current lengths).  Units are the caller's;
    the balance tolerance is measured in the largest k and the shortest rest length.
    ``cell``: a periodic cell (pair vectors by its minimum image)."""
    x = np.asarray(position, dtype=np.float64)
    if cell is not None:
        x = cell.wrap(x)[0]
    n, dim = x.shape
    pairs = np.asarray(pairs, dtype=np.int64)
    m = pairs.shape[0]
    dx = x[pairs[:, 1]] - x[pairs[:, 0]]
    L = np.linalg.norm(dx if cell is None else cell.separation(dx), axis=1)
    k = np.broadcast_to(np.asarray(k, np.float64), (m,))
    rest = L if rest is None else np.broadcast_to(np.asarray(rest, np.float64), (m,))
    vec = vec_type(dim)
    X = wp.array(x, dtype=vec, device=device)
    pi = wp.array(pairs[:, 0].astype(np.int32), dtype=wp.int32, device=device)
    pj = wp.array(pairs[:, 1].astype(np.int32), dtype=wp.int32, device=device)
    K = wp.zeros(m, dtype=block_type(dim), device=device)
    F = wp.zeros(n, dtype=vec, device=device)
    springs = _kernels(dim, cell is not None)["springs"]
    Lw = wp.vec3d(*cell.kernel_lengths()) if cell is not None else wp.vec3d(0.0, 0.0, 0.0)
    wp.launch(springs, m, inputs=[X, wp.array(np.ascontiguousarray(k), dtype=wp.float64, device=device),
                                  wp.array(np.ascontiguousarray(rest), dtype=wp.float64, device=device),
                                  pi, pj, K, F, Lw], device=device)
    return PairSystem(dim=dim, n=n, device=device, pi=pi, pj=pj, blocks=K, force=F, position=x,
                      stiffness_unit=float(k.max()), length_unit=float(rest.min()), cell=cell)


def hessian_apply(system: PairSystem, u: wp.array) -> wp.array:
    """H u for (n,) vectors u (user length): the force the body's surroundings must apply
    to hold the displacement u (user force), pair by pair (matrix-free)."""
    out = wp.zeros(system.n, dtype=vec_type(system.dim), device=system.device)
    if system.n_pairs:
        wp.launch(_product_kernels(system.dim)[0], system.n_pairs, inputs=[system.pi, system.pj, system.blocks, u, out],
                  device=system.device)
    return out


def assemble_triplets(system: PairSystem, free: np.ndarray | None = None, springs: np.ndarray | None = None):
    """The Dirichlet system's blocks as (row, column, dim x dim value) triplets, duplicates to
    be summed: 4 per pair and one diagonal block per particle.

    ``free``: (n, dim) booleans, True on a degree of freedom the solve relaxes (None: all):
    a prescribed one keeps only the identity on its diagonal.  ``springs``: (n, dim) extra
    diagonal stiffness on free degrees of freedom (wall contacts; user stiffness).
    With neither, the triplets are those of H itself."""
    n, dim, dev = system.n, system.dim, system.device
    vec, mat = vec_type(dim), block_type(dim)
    _, triplets, diag_triplets = _product_kernels(dim)
    P = np.ones((n, dim)) if free is None else np.asarray(free, dtype=np.float64)
    W = np.zeros((n, dim)) if springs is None else np.asarray(springs, dtype=np.float64)
    Pw = wp.array(np.ascontiguousarray(P), dtype=vec, device=dev)
    Ww = wp.array(np.ascontiguousarray(W), dtype=vec, device=dev)
    m = system.n_pairs
    total = 4 * m + n
    rows = wp.zeros(total, dtype=int, device=dev)
    cols = wp.zeros(total, dtype=int, device=dev)
    vals = wp.zeros(total, dtype=mat, device=dev)
    if m:
        wp.launch(triplets, m, inputs=[system.pi, system.pj, system.blocks, Pw, rows, cols, vals], device=dev)
    wp.launch(diag_triplets, n, inputs=[Pw, Ww, 4 * m, rows, cols, vals], device=dev)
    return rows, cols, vals


def assemble(system: PairSystem, free: np.ndarray | None = None, springs: np.ndarray | None = None) -> wsp.BsrMatrix:
    """The Dirichlet system as a Warp BSR matrix of dim x dim blocks (``assemble_triplets``)."""
    rows, cols, vals = assemble_triplets(system, free, springs)
    A = wsp.bsr_zeros(system.n, system.n, block_type=block_type(system.dim), device=system.device)
    wsp.bsr_set_from_triplets(A, rows, cols, vals, prune_numerical_zeros=False)
    return A
