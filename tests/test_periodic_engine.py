"""The engine in a periodic cell (CPU, float64): forces by the minimum image against a sum
over every image, momentum and a rigid drift across the seams, 2D = 3D, walls beside a
periodic axis, and the refusal of a cell too small for the interaction range."""
import math

import numpy as np
import pytest
from scipy.special import erf

from conftest import random_body_arrays
from grfsim import Body, InputError, Simulation
from grfsim.cell import Cell
from grfsim.engine import Wall
from grfsim.linear.lattices import hex_cell

KW = dict(k_c=62.8, k_t=20.9, beta=50.0)


def periodic_random(n=150, seed=9, packing=0.7, dim=2):
    x, r = random_body_arrays(n, dim=dim, seed=seed, packing=packing)
    L = float(np.max(x)) + 0.01
    return x, r, Cell((0.0,) * dim, (L,) * dim)


def all_images_force(x, r, cell, k_c, k_t, beta_d0, lam):
    """The banded bilinear force on each particle summed over every pair and each of the 3^dim
    nearest images of the partner (no cut-off, no minimum image): an independent reference."""
    n, dim = x.shape
    L = cell.lengths
    shifts = np.array(np.meshgrid(*[[-1, 0, 1]] * dim, indexing="ij")).reshape(dim, -1).T * L
    b = 0.5 * beta_d0 / (2.0 * r.min())  # the pair's beta: the series value, per length
    F = np.zeros_like(x)
    for i in range(n):
        d = x[None, :, :] - x[i] + shifts[:, None, :]
        D = np.linalg.norm(d, axis=2)
        rs = r[i] + r[None, :]
        g = D - rs
        f = 0.5 * k_c * g * 0.5 * (erf(b * D) - erf(b * (D - rs))) + \
            0.5 * k_t * g * 0.5 * (erf(b * (D - rs)) - erf(b * (D - lam * rs)))
        f = np.where(D > 0, f / np.where(D > 0, D, 1.0), 0.0)
        F[i] = np.sum(f[..., None] * d, axis=(0, 1))
    return F


def test_minimum_image_forces_equal_the_sum_over_all_images():
    """A random overlapping body (packing 0.7) in a periodic cell, shifted so that a third of
    its particles sit within one diameter of a seam: every force equals the sum over the
    partner's nine images to 1e-14 of the largest (float64 rounding of ~20-term sums)."""
    x, r, cell = periodic_random()
    x = (x + 0.43 * cell.lengths) % cell.lengths  # the body's own edges away from the seams
    near = np.any((x < 2.0) | (x > cell.lengths - 2.0), axis=1)
    assert near.mean() > 0.3
    body = Body(position=x, radius=r, mass=np.pi * r**2, cell=cell, **KW)
    sim = Simulation(body, device="cpu", precision="float64")
    F = sim.forces()
    ref = all_images_force(x, r, cell, KW["k_c"], KW["k_t"], KW["beta"], 1.5)
    assert np.abs(F - ref).max() < 1e-14 * np.abs(ref).max()
    assert np.abs(ref[near]).max() > 1.0  # the seam's pairs carry force


def test_momentum_is_conserved_across_the_seams():
    """Pair forces are equal and opposite across a seam too: a damped overlapping body
    drifting through the cell (every particle crosses a seam) keeps its momentum to rounding."""
    x, r, cell = periodic_random(200, seed=3, packing=0.75)
    rng = np.random.default_rng(3)
    v = rng.normal(0, 0.05, x.shape) + np.array([0.4, 0.25])
    m = np.pi * r**2
    body = Body(position=x, velocity=v, radius=r, mass=m, c_c=0.5, c_t=0.5, cell=cell, **KW)
    sim = Simulation(body, device="cpu", precision="float64")
    p0 = np.array(sim.diagnostics().momentum)
    ds = sim.run(4000, sample_every=1000)
    scale = float(np.sum(m * np.linalg.norm(v, axis=1)))
    drift = max(np.linalg.norm(np.array(d.momentum) - p0) for d in ds)
    assert drift < 1e-11 * scale, (drift, scale)
    assert np.all(np.abs(sim.state.images()).max(axis=0) >= 1)  # particles crossed both seams
    assert np.all((sim.positions() >= -1.0) & (sim.positions() <= cell.lengths + 1.0))


def test_a_lattice_drifts_rigidly_through_the_cell():
    """A hexagonal lattice of touching disks at rest has no force (g = 0 in every contact);
    moving at a uniform velocity it crosses the seams several times and every unwrapped
    position is x0 + v t to 1e-12 D0, the cell position that wrapped, and the contacts stay."""
    x, cell = hex_cell(12, 10, 1.0)
    v = np.array([0.7, -0.45])
    body = Body(position=x, velocity=np.tile(v, (len(x), 1)), radius=0.5, mass=1.0, cell=cell, **KW)
    sim = Simulation(body, device="cpu", precision="float64")
    c0 = sim.diagnostics().contacts
    sim.step(6000)
    t = sim.time
    u = sim.unwrapped_positions()
    assert np.abs(u - (x + v * t)).max() < 1e-12 * max(1.0, np.abs(v).max() * t)
    assert np.abs(v * t / cell.lengths).min() > 2  # crossed each seam at least twice
    wrapped, _ = cell.wrap(u)
    p = sim.positions()
    assert np.abs(cell.separation(p - wrapped)).max() < 1e-9
    assert sim.diagnostics().contacts == c0 == 3 * len(x)


def test_2d_and_3d_agree_in_a_periodic_cell():
    """A 2D periodic body and the same disks as one layer of spheres in a 3D cell (periodic in
    z too, the layer's images far apart) follow the same trajectory to rounding."""
    x, r, cell = periodic_random(120, seed=5, packing=0.7)
    x = (x + 0.4 * cell.lengths) % cell.lengths
    kw = dict(radius=r, mass=np.pi * r**2, c_c=0.5, c_t=0.5, **KW)
    L = cell.lengths
    b2 = Body(position=x, cell=cell, **kw)
    b3 = Body(position=np.c_[x, np.full(len(x), 4.0)], cell=Cell((0, 0, 0), (L[0], L[1], 9.0)), **kw)
    s2 = Simulation(b2, device="cpu", precision="float64")
    s3 = Simulation(b3, device="cpu", precision="float64")
    s2.step(300)
    s3.step(300)
    p3 = s3.unwrapped_positions()
    assert np.all(p3[:, 2] == 4.0)
    np.testing.assert_allclose(s2.unwrapped_positions(), p3[:, :2], rtol=0, atol=1e-9)


def test_walls_beside_a_periodic_axis():
    """A cell periodic in x only, walls below and above (a shear cell's frame): the walls push
    along y alone, so the x momentum of a drifting, colliding body is conserved to rounding
    while the walls change its y momentum; the x seam is crossed."""
    x, r, _ = periodic_random(150, seed=4, packing=0.6)
    L = float(np.max(x)) + 0.01
    cell = Cell((0.0, -5.0), (L, L + 5.0), periodic=(True, False))
    rng = np.random.default_rng(4)
    v = rng.normal(0, 0.05, x.shape) + np.array([0.5, 0.0])
    m = np.pi * r**2
    walls = [Wall(point=(0.0, -0.2), normal=(0.0, 1.0)), Wall(point=(0.0, L + 0.2), normal=(0.0, -1.0))]
    body = Body(position=x, velocity=v, radius=r, mass=m, c_c=0.5, c_t=0.5, cell=cell, **KW)
    sim = Simulation(body, walls=walls, device="cpu", precision="float64")
    p0 = np.array(sim.diagnostics().momentum)
    ds = sim.run(3000, sample_every=1000)
    scale = float(np.sum(m * np.linalg.norm(v, axis=1)))
    assert max(abs(d.momentum[0] - p0[0]) for d in ds) < 1e-11 * scale
    assert max(abs(d.momentum[1] - p0[1]) for d in ds) > 1e-3 * scale  # the walls act
    assert np.abs(sim.state.images()[:, 0]).max() >= 1 and np.all(sim.state.images()[:, 1] == 0)


def test_a_cell_too_small_for_the_range_is_refused():
    """Every interaction range (last band edge, its tail, the skin) must be below L / 2."""
    x = np.array([[0.5, 0.5], [1.6, 0.5]])
    body = Body(position=x, radius=0.5, mass=1.0, cell=Cell((0, 0), (3.0, 8.0)), **KW)
    with pytest.raises(InputError) as e:
        Simulation(body, device="cpu", precision="float64")
    assert e.value.field == "cell" and "too small" in str(e.value)
    # 1.5 (edge) + 6 / 25 (tail) + 0.3 (skin) = 2.04 D0 < L / 2 = 2.1: accepted
    Simulation(Body(position=x, radius=0.5, mass=1.0, cell=Cell((0, 0), (4.2, 4.2)), **KW), device="cpu",
               precision="float64")


def test_skin_does_not_change_results_across_seams():
    """Lists of a different skin sum the forces in another order: the trajectories agree to
    rounding (as in free space, over a few hundred steps of this chaotic body), seams crossed."""
    x, r, cell = periodic_random(120, seed=6, packing=0.7)
    rng = np.random.default_rng(6)
    v = rng.normal(0, 0.05, x.shape) + np.array([0.3, -0.2])
    kw = dict(position=x, velocity=v, radius=r, mass=np.pi * r**2, c_c=0.5, c_t=0.5, cell=cell, **KW)
    a = Simulation(Body(**kw), device="cpu", precision="float64", skin=0.1)
    b = Simulation(Body(**kw), device="cpu", precision="float64", skin=1.0)
    a.step(400)
    b.step(400)
    assert a.rebuilds > b.rebuilds
    assert np.abs(a.state.images()).max() >= 1
    assert np.abs(a.unwrapped_positions() - b.unwrapped_positions()).max() < 1e-9
    assert math.isclose(a.diagnostics().elastic, b.diagnostics().elastic, rel_tol=1e-9)


def test_forces_stay_exact_between_builds_with_the_seam_bands():
    """The kernels take the minimum image only for particles in a seam band (within the reach
    plus half the skin of a periodic face).  A body drifting through the cell, stopped between
    two builds (particles moved since the last one, some out of the cell by up to half the
    skin): every force still equals the sum over all images.  With the bands shut (no particle
    in one), the seam's pairs are lost and the same comparison fails: the check can fail."""
    x, r, cell = periodic_random(150, seed=9, packing=0.7)
    v = np.tile([0.37, -0.21], (len(r), 1))  # a rigid drift: pair vectors unchanged, the bands crossed
    body = Body(position=x, velocity=v, radius=r, mass=np.pi * r**2, cell=cell, **KW)
    sim = Simulation(body, device="cpu", precision="float64")
    for _ in range(200):  # stop where the last build is some steps back
        sim.step(7)
        moved = np.abs(sim.state.x.numpy() - sim.lists.x_build.numpy()).max()  # D0, both in cell order
        if moved > 0.25 * sim.lists.skin:
            break
    assert moved > 0.25 * sim.lists.skin and sim.rebuilds >= 2
    xs = sim.positions()
    ref = all_images_force(xs, r, cell, KW["k_c"], KW["k_t"], KW["beta"], 1.5)
    near = ((sim.state.mat.seam_lo[0] > xs[:, 0]) | (xs[:, 0] > sim.state.mat.seam_hi[0]) |
            (sim.state.mat.seam_lo[1] > xs[:, 1]) | (xs[:, 1] > sim.state.mat.seam_hi[1]))
    assert 0.2 < near.mean() < 0.9  # both paths of the kernels are taken
    assert np.abs(sim.forces() - ref).max() < 1e-13 * np.abs(ref).max()
    v3 = type(sim.state.mat.seam_lo)
    sim.state.mat.seam_lo, sim.state.mat.seam_hi = v3(-1e30, -1e30, -1e30), v3(1e30, 1e30, 1e30)
    assert np.abs(sim.forces() - ref).max() > 0.1 * np.abs(ref).max()
