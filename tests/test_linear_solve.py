"""The linear response's CG preconditioners: multigrid (PyAMG) gives the solution block Jacobi
gives, in far fewer iterations, with a rattler and in a periodic cell (grfsim.linear.solve).

Both solves run to a relative residual of 1e-10, so their displacements agree to ~1e-8 of
the largest; the tests allow 1e-6 (the two reach the tolerance along different paths, and
SciPy's sparse products may sum in a CPU-dependent order)."""
import numpy as np
import pytest

import grfsim
from grfsim.linear import lattices as L
from grfsim.linear import solve as S
from grfsim.linear.hessian import spring_system
from grfsim.linear.periodic import periodic_tensor


def _network(radius=14.0, seed=0):
    """A disordered spring network on a jittered hexagonal disk, k over a decade, plus one
    node with no spring (a rattler), its bottom rows held and its top rows pushed down."""
    rng = np.random.default_rng(seed)
    x = L.hex_disk(radius, 1.0)
    pairs = L.bonds(x, 1.0)
    x = x + rng.normal(0.0, 0.02, x.shape)
    x = np.vstack([x, [radius + 5.0, 0.0]])  # the rattler
    system = spring_system(x, pairs, 10 ** rng.uniform(0.0, 1.0, len(pairs)))
    free = np.ones(x.shape, dtype=bool)
    bottom, top = x[:, 1] < x[:, 1].min() + 1.5, x[:, 1] > x[:, 1].max() - 1.5
    free[bottom | top] = False
    u = np.zeros(x.shape)
    u[top, 1] = -1e-3
    return system, free, u


def test_multigrid_gives_block_jacobis_solution_in_fewer_iterations():
    system, free, u = _network()
    jac = S.DirichletSolver(system, free, method="host", preconditioner="block_jacobi")
    amg = S.DirichletSolver(system, free, method="host", preconditioner="amg")
    a, b = jac.solve(u), amg.solve(u)
    assert a.residual < 1e-9 and b.residual < 1e-9
    assert np.abs(b.u - a.u).max() <= 1e-6 * np.abs(a.u).max()
    assert b.iterations * 5 < a.iterations, (a.iterations, b.iterations)
    assert np.all(b.u[-1] == 0.0) and np.all(a.u[-1] == 0.0)  # the rattler stays where it is
    scipy_amg = S.DirichletSolver(system, free, method="scipy", preconditioner="amg").solve(u)
    assert np.abs(scipy_amg.u - a.u).max() <= 1e-6 * np.abs(a.u).max()


def test_auto_takes_multigrid_on_the_host_from_its_size(monkeypatch):
    system, free, _ = _network(radius=6.0)
    assert S.DirichletSolver(system, free, method="host").preconditioner == "block_jacobi"
    monkeypatch.setattr(S, "AMG_FROM", int(free.sum()))
    assert S.DirichletSolver(system, free, method="host").preconditioner == "amg"
    assert S.DirichletSolver(system, free, method="warp").preconditioner == "block_jacobi"


def test_multigrid_in_a_periodic_cell(monkeypatch):
    """The bulk tensor of a disordered periodic spring network: the same with either
    preconditioner (multigrid's near-null space there is the translations only)."""
    rng = np.random.default_rng(1)
    x, cell = L.hex_cell(12, 12, 1.0)
    pairs = L.periodic_bonds(x, cell, 1.0)
    x = cell.wrap(x + rng.normal(0.0, 0.03, x.shape))[0]
    system = spring_system(x, pairs, 10 ** rng.uniform(0.0, 1.0, len(pairs)), cell=cell)
    monkeypatch.setattr(S, "AMG_FROM", 10**9)
    jac = periodic_tensor(system, method="host")
    monkeypatch.setattr(S, "AMG_FROM", 0)
    amg = periodic_tensor(system, method="host")
    assert np.abs(amg["C_raw"] - jac["C_raw"]).max() <= 1e-6 * np.abs(jac["C_raw"]).max()
    assert max(amg["iterations"]) < min(jac["iterations"])
    assert S.rigid_modes(x, periodic=True).shape == (2 * len(x), 2)
    assert S.rigid_modes(np.zeros((4, 3)), periodic=False).shape == (12, 6)


def test_preconditioner_is_checked():
    system, free, _ = _network(radius=4.0)
    with pytest.raises(grfsim.InputError, match="preconditioner"):
        S.DirichletSolver(system, free, preconditioner="ilu")
    with pytest.raises(grfsim.InputError, match="preconditioner.*host"):
        S.DirichletSolver(system, free, method="warp", preconditioner="amg")


def test_float32_matvecs_refined_in_float64_reach_the_float64_solution():
    """Warp's CG with the matrix in float32, refined in float64: its true residual (computed in
    float64 by the solve) meets the same 1e-10 as the float64 CG's, and the displacements agree
    with the host solve's to 1e-6 of the largest; the refinement takes more than one float32
    solve (float32 alone stops near its rounding, ~1e-7)."""
    system, free, u = _network(radius=8.0)
    ref = S.DirichletSolver(system, free, method="host", preconditioner="block_jacobi").solve(u)
    mixed = S.DirichletSolver(system, free, method="warp", matvec="float32")
    calls = []
    cg = S.wla.cg

    def counted(A, *args, **kw):
        calls.append(A.scalar_type)
        return cg(A, *args, **kw)
    S.wla.cg = counted
    try:
        got = mixed.solve(u)
    finally:
        S.wla.cg = cg
    assert got.residual < 1e-9, got.residual
    assert np.abs(got.u - ref.u).max() <= 1e-6 * np.abs(ref.u).max()
    assert len(calls) >= 2 and set(calls) == {S.wp.float32}
    assert np.all(got.u[-1] == 0.0)  # the rattler
    with pytest.raises(grfsim.InputError, match="matvec"):
        S.DirichletSolver(system, free, method="warp", matvec="float16")


def test_auto_matvec_takes_float32_from_its_size(monkeypatch):
    system, free, _ = _network(radius=6.0)
    assert S.DirichletSolver(system, free, method="warp").matvec == "float64"
    monkeypatch.setattr(S, "FLOAT32_FROM", int(free.sum()))
    assert S.DirichletSolver(system, free, method="warp").matvec == "float32"
    assert S.DirichletSolver(system, free, method="host").matvec == "float64"  # (the host CG: float64 only)


def test_float32_cg_going_non_finite_is_solved_in_float64(caplog):
    """A float32 solve whose CG goes non-finite (a near-singular preconditioner block can
    overflow in float32) stops there, not at maxiter, and the solve goes on in float64 from
    the refinement's x: the float64 solution, a fallback counted and logged.  A float64 CG
    going non-finite raises NotConverged saying so, at once."""
    system, free, u = _network(radius=6.0)
    ref = S.DirichletSolver(system, free, method="warp", matvec="float64").solve(u)
    mixed = S.DirichletSolver(system, free, method="warp", matvec="float32")
    vals = mixed.A32.values.numpy()
    vals[0] = np.nan
    mixed.A32.values.assign(vals)
    with caplog.at_level("WARNING", logger="grfsim.linear"):
        got = mixed.solve(u)
    assert mixed.float64_fallbacks == 1 and "non-finite" in caplog.text
    assert got.residual < 1e-9 and got.iterations < mixed.maxiter
    assert np.abs(got.u - ref.u).max() <= 1e-8 * np.abs(ref.u).max()
    broken = S.DirichletSolver(system, free, method="warp", matvec="float64")
    vals = broken.A.values.numpy()
    vals[0] = np.nan
    broken.A.values.assign(vals)
    with pytest.raises(S.NotConverged, match="non-finite after"):
        broken.solve(u)


def test_float32_cg_that_does_not_lower_the_residual_hands_over_to_float64(caplog):
    """A float32 solve whose correction leaves the true (float64) residual no smaller (here
    a float32 matrix at half the stiffness: its correction doubles the displacement) is
    undone and the solve goes on in float64: the float64 solution, a fallback logged."""
    system, free, u = _network(radius=6.0)
    ref = S.DirichletSolver(system, free, method="warp", matvec="float64").solve(u)
    mixed = S.DirichletSolver(system, free, method="warp", matvec="float32")
    mixed.A32.values.assign(mixed.A32.values.numpy() * 0.5)
    mixed.M32 = S.wla.preconditioner(mixed.A32, "block_jacobi_direct")
    with caplog.at_level("WARNING", logger="grfsim.linear"):
        got = mixed.solve(u)
    assert mixed.float64_fallbacks == 1 and "no smaller" in caplog.text
    assert got.residual < 1e-9
    assert np.abs(got.u - ref.u).max() <= 1e-8 * np.abs(ref.u).max()
