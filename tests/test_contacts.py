"""The contact rule (grfsim.contacts) and the fabric tensors it gives: lattices against their
known fabric, a GRF body against a brute-force count, the engine's count against the host's."""
import math

import numpy as np
import pytest

from grfsim import Body, Simulation, isotropy
from grfsim.contacts import CONTACT_WIDTHS, bonded_pairs, touching_pairs
from grfsim.fill import close_pack, grf, make_body
from grfsim.regions import make_region


def lattice_body(points, r, scale=1.0, angle=0.0, beta=50.0, ratio=1.5):
    c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    x = (np.asarray(points) * scale) @ np.array([[c, s], [-s, c]])
    return Body(position=x, radius=r, mass=1.0, k_c=1.0, k_t=0.3, beta=beta, attraction_ratio=ratio)


def per_particle(n, i, j):
    return np.bincount(np.r_[i, j], minlength=n)


def interior(x, margin):
    return np.linalg.norm(x - x.mean(axis=0), axis=1) < np.max(np.linalg.norm(x - x.mean(axis=0), axis=1)) - margin


@pytest.mark.parametrize("scale", [1.0, 0.995, 1.005])  # touching, 0.5% compressed, 0.5% stretched
@pytest.mark.parametrize("angle", [0.0, 17.0, 45.0, 90.0])
def test_hexagonal_lattice_has_six_contacts_and_an_isotropic_fabric(scale, angle):
    """Every interior particle of a hexagonal lattice has its 6 neighbours in contact and
    bonded (R = 1.5 r: the second neighbours at 2 sqrt(3) r lie beyond 3 r), and both
    fabric tensors are I/2: a disk-shaped lattice has as many bonds along each of its three
    directions, whatever its orientation.  (D < r_i + r_j, the bare test, finds some of a
    touching lattice's bonds and not others, by rounding.)"""
    f = close_pack(make_region({"shape": "disk", "center": [0, 0], "radius": 15.0}), radius=0.5)
    body = lattice_body(f.position, 0.5, scale, angle)
    inner = interior(body.position, 2.0)
    for pairs in (touching_pairs(body), bonded_pairs(body)):
        assert np.all(per_particle(body.n, *pairs)[inner] == 6)
        F, _ = isotropy.fabric_tensor(body.position, pairs=pairs)
        np.testing.assert_allclose(F, np.eye(2) / 2, atol=1e-13)
    fab = isotropy.Fabric.of(body)
    assert fab.anisotropy < 1e-12 and fab.bond_anisotropy < 1e-12


def test_square_lattice_fabric():
    """A square lattice of spacing 2r: 4 contacts per interior particle, and 8 bonds with
    R = 1.5 r (the diagonals at 2 sqrt(2) r < 3 r); both fabrics are I/2 (the second-order
    fabric of a square lattice is isotropic)."""
    g = np.arange(-10, 11, dtype=float)
    pts = np.array([(a, b) for a in g for b in g])
    body = lattice_body(pts, 0.5)
    inner = np.all(np.abs(body.position) < 9, axis=1)
    i, j = touching_pairs(body)
    assert np.all(per_particle(body.n, i, j)[inner] == 4)
    bi, bj = bonded_pairs(body)
    assert np.all(per_particle(body.n, bi, bj)[inner] == 8)
    for pairs in ((i, j), (bi, bj)):
        F, n = isotropy.fabric_tensor(body.position, pairs=pairs)
        np.testing.assert_allclose(F, np.eye(2) / 2, atol=1e-13)
    assert n == 2 * 20 * 21 + 2 * 20 * 20  # 840 edges and 800 diagonals


def grf_body():
    f = grf({"shape": "disk", "center": [0, 0], "radius": 9.0}, 1.0, 0.999, 0.2, 3000, seed=4, device="cpu")
    return make_body(f, beta=50.0)


def test_grf_body_counts_against_brute_force():
    """Contacts: gap < 1 / beta_ij, beta_ij = (beta_i beta_j / (beta_i + beta_j)) / D0;
    bonds: D < R_i + R_j + the same width.  Every pair, by an O(n^2) loop."""
    body = grf_body()
    x, r, R = body.position, body.radius, body.attraction_radii()
    D0 = 2 * r.min()
    beta_pair = (50.0 * 50.0 / 100.0) / D0
    touch, bond = set(), set()
    for a in range(body.n):
        for b in range(a + 1, body.n):
            D = math.dist(x[a], x[b])
            if D - (r[a] + r[b]) < CONTACT_WIDTHS / beta_pair:
                touch.add((a, b))
            if D < R[a] + R[b] + CONTACT_WIDTHS / beta_pair:
                bond.add((a, b))
    assert set(zip(*touching_pairs(body))) == touch and len(touch) > body.n
    assert set(zip(*bonded_pairs(body))) == bond and len(bond) > len(touch)


def test_engine_counts_contacts_by_the_same_rule():
    body = grf_body()
    sim = Simulation(body, device="cpu", precision="float64")
    assert sim.diagnostics().contacts == touching_pairs(body)[0].size


def test_fill_reports_contacts_per_particle():
    from grfsim import Scene, stages
    scene = Scene.from_dict({"dimension": 2, "seed": 4, "fill": {"method": "grf", "r1": 1.0, "alpha": 0.999,
                                                                 "o_max": 0.2, "max_rejections": 3000,
                                                                 "region": {"shape": "disk", "radius": 9.0}}})
    f, body = stages.fill(scene, device="cpu")
    assert f.stats.contacts_per_particle == pytest.approx(2 * touching_pairs(body)[0].size / body.n)


def test_the_papers_cured_close_pack_has_an_isotropic_fabric():
    """grfsim paper --scale small's CP body (its scene, its count, its cure): a hexagonal
    pack in a disk has as many bonds along each direction, and the cure moves the boundary
    particles by rounding only: its fabric anisotropy is 1.6e-9 (measured), against 0.126
    by the bare D < r_i + r_j test at the thesis's size."""
    from grfsim import Scene, stages
    from grfsim.experiments.paper import scenes
    from grfsim.scene import Cure

    docs = scenes(0.2, seeds=[0], device="cpu")
    strip = ("cure", "cut", "test")
    f0, _ = stages.fill(Scene.from_dict({k: v for k, v in docs["grf"][0].items() if k not in strip}), device="cpu")
    cp = {**docs["cp"], "fill": {**docs["cp"]["fill"], "count": f0.n}}
    _, body = stages.fill(Scene.from_dict({k: v for k, v in cp.items() if k not in strip}), device="cpu")
    cured, info = stages.cure(body, Cure(**cp["cure"]), device="cpu")
    fab = isotropy.Fabric.of(cured)
    assert info.cured and fab.anisotropy < 1e-7 and fab.bond_anisotropy < 1e-7
    assert 2 * fab.contacts / cured.n > 5.7  # 6 inside, fewer on the boundary


def test_bare_fabric_call_takes_the_body_not_the_rounding_rule():
    """``fabric_tensor`` of a Body uses the contact rule: a hexagonal close pack at exact
    touching (a disk of the fill's close pack, and the same lattice in a periodic cell) has 6
    contacts per interior particle and an isotropic fabric to rounding.  Bare positions need
    their pairs: a call with a radius array instead is refused by name, so no caller counts
    D < r_i + r_j by default (which finds 2.69 contacts per particle here, anisotropy 0.71)."""
    from grfsim.errors import InputError
    from grfsim.linear.lattices import hex_cell

    f = close_pack(make_region({"shape": "disk", "center": [0, 0], "radius": 12.0}), radius=0.5)
    body = make_body(f)
    inner = interior(body.position, 2.0)
    F, nc = isotropy.fabric_tensor(body)
    assert np.all(per_particle(body.n, *touching_pairs(body))[inner] == 6)
    assert isotropy.fabric_anisotropy(F) < 1e-9 and nc == touching_pairs(body)[0].size
    x, cell = hex_cell(10, 10, 1.0)
    per = Body(position=x, radius=0.5, mass=1.0, k_c=1.0, k_t=0.3, beta=50.0, cell=cell)
    F, nc = isotropy.fabric_tensor(per)
    assert nc == 3 * per.n and isotropy.fabric_anisotropy(F) < 1e-9
    B, nb = isotropy.fabric_tensor(per, rule="bonds")
    assert nb == 3 * per.n and isotropy.fabric_anisotropy(B) < 1e-9
    with pytest.raises(InputError, match="pairs"):
        isotropy.fabric_tensor(body.position)
    with pytest.raises(InputError, match="pairs.*radius"):
        isotropy.fabric_tensor(body.position, body.radius)


def test_device_candidate_pairs_give_the_hosts_pairs(monkeypatch):
    """A large body's candidate pairs listed on a device (here the CPU through Warp, as a GPU
    would) give the host's contacts and bonds: the same pairs, sorted by (i, j), and the
    same fabric tensors to rounding."""
    from grfsim import contacts, isotropy
    from conftest import random_body_arrays

    x, r = random_body_arrays(600, seed=4, packing=0.8)
    body = Body(position=x * 3.0, radius=r * 3.0, mass=r**2, k_c=1.0, k_t=0.5, beta=50.0,
                       attraction_ratio=1.3)
    host = [contacts.touching_pairs(body), contacts.bonded_pairs(body)]
    F_host = [isotropy.fabric_tensor(body, rule=rule)[0] for rule in ("contacts", "bonds")]
    monkeypatch.setattr(contacts, "DEVICE_PAIRS_FROM", 0)
    monkeypatch.setattr(contacts, "PAIR_DEVICE", "cpu")
    assert contacts._pair_device(body) == "cpu"
    dev = [contacts.touching_pairs(body), contacts.bonded_pairs(body)]
    for (hi, hj), (di, dj) in zip(host, dev):
        assert hi.size > 0 and sorted(zip(hi.tolist(), hj.tolist())) == list(zip(di.tolist(), dj.tolist()))
    assert dev[1][0].size > dev[0][0].size  # (the bonds reach further)
    for F, rule in zip(F_host, ("contacts", "bonds")):
        np.testing.assert_allclose(isotropy.fabric_tensor(body, rule=rule)[0], F, rtol=0, atol=1e-14)
