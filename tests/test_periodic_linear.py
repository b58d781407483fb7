"""The bulk elastic tensor of periodic bodies (SPEC sections 8 and 10): lattices whose tensor
is known exactly, the non-affine relaxation of the honeycomb, rattlers left out, the banded
model's touching hexagonal cell, and a cured GRF cell against finite differences of its
relaxed stress (which checks the Born, stress and relaxation terms together)."""
import math
from dataclasses import replace

import numpy as np
import pytest

from grfsim import Body
from grfsim.cell import Cell
from grfsim.fill import grf, make_body
from grfsim.linear import linear_response
from grfsim.linear.hessian import banded_system, spring_system
from grfsim.linear.lattices import contact_stiffness, hex_cell, honeycomb_cell, periodic_bonds, square_cell
from grfsim.linear.periodic import pair_geometry, periodic_tensor, rattlers
from grfsim.linear.solve import DirichletSolver
from grfsim.linear.tensor import isotropy, strain_modes, uniaxial, voigt_stress
from grfsim.linear.tensor import directions


def test_hexagonal_cell_of_springs():
    """E = 2 k / sqrt(3), nu = 1/3, isotropic: a Bravais lattice, so the tensor is its Born
    term; to float64 rounding."""
    k, a = 1.7, 1.3
    x, cell = hex_cell(8, 8, a)
    bonds = periodic_bonds(x, cell, a)
    assert len(bonds) == 3 * len(x)
    out = periodic_tensor(spring_system(x, bonds, k, cell=cell))
    C = out["C_raw"]
    E, nu = uniaxial(C, directions(2))
    assert np.abs(E / (2 * k / math.sqrt(3)) - 1).max() < 1e-13
    assert np.abs(nu - 1 / 3).max() < 1e-13
    assert isotropy(C)["distance"] < 1e-13 and np.abs(out["stress"]).max() < 1e-13 * k


def test_square_cell_with_diagonal_springs():
    """C11 = C22 = k1 + k2, C12 = C66 = k2 (2D moduli, any spacing)."""
    a, k1, k2 = 0.9, 2.0, 0.5
    x, cell = square_cell(7, a)
    b1, b2 = periodic_bonds(x, cell, a), periodic_bonds(x, cell, a * math.sqrt(2))
    k = np.r_[np.full(len(b1), k1), np.full(len(b2), k2)]
    C = periodic_tensor(spring_system(x, np.vstack([b1, b2]), k, cell=cell))["C_raw"]
    expected = np.array([[k1 + k2, k2, 0], [k2, k1 + k2, 0], [0, 0, k2]])
    assert np.abs(C - expected).max() < 1e-13 * (k1 + k2)


def test_honeycomb_relaxes_its_shear_to_zero():
    """Central springs on a honeycomb (two nodes per cell): the affine (Born) tensor has
    C66 = k / (4 sqrt 3), but the sublattices slide and the relaxed C66 is 0 exactly, with
    C11 = C12 = k / (2 sqrt 3): the relaxation term at work, to float64 rounding."""
    k = 1.7
    x, cell = honeycomb_cell(6, 6, 1.0)
    bonds = periodic_bonds(x, cell, 1.0)
    out = periodic_tensor(spring_system(x, bonds, k, cell=cell), tol=1e-13)
    C, B = out["C_raw"], out["C_born"]
    assert abs(B[2, 2] - k / (4 * math.sqrt(3))) < 1e-13 * k
    assert abs(C[0, 0] - k / (2 * math.sqrt(3))) < 1e-13 * k and abs(C[0, 1] - k / (2 * math.sqrt(3))) < 1e-13 * k
    assert abs(C[2, 2]) < 1e-13 * k
    assert out["rattlers"] == 0


def test_rattlers_are_left_out():
    """A node in a honeycomb's hexagon held by two (then one) force-free springs adds nothing
    to the tensor: it is pruned (rattlers = 1) and C is the honeycomb's to rounding."""
    k = 1.7
    x, cell = honeycomb_cell(6, 6, 1.0)
    bonds = periodic_bonds(x, cell, 1.0)
    ref = periodic_tensor(spring_system(x, bonds, k, cell=cell), tol=1e-13)["C_raw"]
    centre = x[0] + np.array([math.sqrt(3) / 2, 0.5])  # the centre of a hexagon, a from six nodes
    d = np.linalg.norm(cell.separation(x - centre), axis=1)
    ring = np.nonzero(np.abs(d - 1.0) < 1e-9)[0]
    assert len(ring) == 6
    xr = np.vstack([x, centre])
    for held in (ring[:2], ring[:1]):
        extra = np.column_stack([held, np.full(len(held), len(x))])
        out = periodic_tensor(spring_system(xr, np.vstack([bonds, extra]), k, cell=cell), tol=1e-13)
        assert out["rattlers"] == 1
        assert np.abs(out["C_raw"] - ref).max() < 1e-13 * k


def test_banded_touching_hexagonal_cell():
    """The banded model's hexagonal cell of touching disks (g = 0 in every contact, at
    balance): isotropic with E = 2 phi''(2r) / sqrt(3), phi'' the average of the two sides
    of the kink (grfsim.linear.lattices.contact_stiffness), nu = 1/3; by linear_response."""
    x, cell = hex_cell(10, 10, 1.0)
    body = Body(position=x, radius=0.5, mass=1.0, k_c=62.83, k_t=20.94, beta=50.0, cell=cell)
    t = linear_response(body, device="cpu")
    k = contact_stiffness(body)
    assert t.periodic and t.rattlers == 0 and t.boundary == 0
    assert np.abs(t.E / (2 * k / math.sqrt(3)) - 1).max() < 1e-12
    assert np.abs(t.nu - 1 / 3).max() < 1e-12 and t.isotropy_index < 1e-12


def _newton(body, tol=1e-12, steps=8):
    """Force balance by Newton's method on the banded Hessian (one particle held)."""
    for _ in range(steps):
        s = banded_system(body)
        F = s.force.numpy()
        free = np.ones((body.n, body.dim), dtype=bool)
        free[0] = False
        if np.abs(F[1:]).max() < tol * 62.83:
            return body, s
        u, _ = DirichletSolver(s, free, tol=1e-13).solve_force(F)
        body = body.with_state(s.position + u, body.velocity)
    raise AssertionError("Newton did not converge")


def _stress(body):
    g = pair_geometry(banded_system(body))
    return np.einsum("p,pa,pb->ab", g["pD"], g["d"], g["d"]) / body.cell.measure


@pytest.fixture(scope="module")
def grf_cell():
    """A GRF periodic cell (64 particles), FIRE-cured and brought to balance by Newton: under
    stress (the cell cannot expand), with no rattler."""
    from grfsim.stages.linear import balance

    f = grf({"shape": "periodic_box", "min": [0, 0], "max": [14, 14]}, 1.0, 0.999, 0.285, 2000, 1, device="cpu")
    body = balance(make_body(f, k_c=62.83, k_t=20.94, c_c=0.0, c_t=0.0), 1e-6, device="cpu")
    return _newton(body)


def test_grf_cell_tensor_against_finite_differences(grf_cell):
    """The cell stretched by +-1e-5 along x (then y), the particles relaxed again (Newton),
    the virial stress differenced: the columns C[:, xx] and C[:, yy] of d sigma / d e, the
    asymmetric stress terms included, agree with the formula to 1e-7 of |C| (central
    differences: h^2 ~ 1e-10; the relaxations: 1e-12)."""
    body, system = grf_cell
    out = periodic_tensor(system, tol=1e-12)
    C = out["C_raw"]
    assert out["rattlers"] == 0 and np.abs(np.asarray(out["stress"])).max() > 0.1  # a stressed cell
    assert abs(C[0, 1] - C[1, 0]) > 1e-3 * abs(C[0, 1])  # the stress terms are not symmetric
    h = 1e-5
    lo, hi = np.asarray(body.cell.lo), np.asarray(body.cell.hi)
    for J in (0, 1):
        eps = strain_modes(2)[J]
        s = []
        for sign in (1.0, -1.0):
            F = np.eye(2) + sign * h * eps
            strained = replace(body.with_state(lo + (body.position - lo) @ F.T, body.velocity),
                               cell=Cell(tuple(lo), tuple(lo + (hi - lo) * np.diag(F))))
            s.append(_stress(_newton(strained)[0]))
        fd = voigt_stress((s[0] - s[1]) / (2 * h))
        assert np.abs(fd - C[:, J]).max() < 1e-7 * np.abs(C).max(), (J, fd, C[:, J])


def test_grf_cell_tensor_through_linear_response(grf_cell):
    """linear_response on a periodic body gives the bulk tensor: the cell's volume, no
    boundary, the symmetric part of d sigma / d e, its asymmetry and the cell's stress."""
    body, system = grf_cell
    t = linear_response(body, device="cpu")
    raw = periodic_tensor(system)["C_raw"]
    assert t.periodic and t.volume == pytest.approx(14 * 14) and t.boundary == 0
    assert np.allclose(t.C, 0.5 * (raw + raw.T), rtol=1e-9, atol=1e-9 * np.abs(raw).max())
    assert t.asymmetry > 0 and len(t.stress) == 2 and t.balance < 1e-10
    assert rattlers(body.n, 2, pair_geometry(system)).sum() == 0
