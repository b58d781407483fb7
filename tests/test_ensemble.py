"""Several bodies in one simulation (grfsim.engine.Ensemble, grfsim.stages.together): each
body runs as it would alone (its own step, clock, drag, stop, walls and samples), to the
rounding of the shared summation order; a held body stands still to the bit."""
from __future__ import annotations

import numpy as np
import pytest

from grfsim import Scene, stages
from grfsim.engine import Simulation
from grfsim.engine.ensemble import Ensemble
from grfsim.scene import Cure, Cut
from grfsim.scene import Test as TestSpec
from grfsim.stages.together import cure_together, compression_together

from test_pipeline import TINY


@pytest.fixture(scope="module")
def two_bodies():
    s = Scene.from_file(TINY)
    return [stages.fill(Scene.from_dict({**s.model_dump(), "seed": k}), device="cpu")[1] for k in (0, 1)]


def test_each_body_keeps_its_own_step_clock_and_drag(two_bodies):
    drags = [0.3, 0.5]
    ens = Ensemble(two_bodies, drags=drags, device="cpu")
    solo = [Simulation(b, drag=d, device="cpu") for b, d in zip(two_bodies, drags)]
    assert [s.dt / s.units.omega0 for s in solo] == list(ens.body_dt)  # the same floats
    ens.step(150)
    for s in solo:
        s.step(150)
    for k, (s, x) in enumerate(zip(solo, ens.member_positions())):
        assert ens.times[k] == pytest.approx(s.time, rel=1e-15)
        scale = np.abs(s.positions() - two_bodies[k].position).max()  # how far the fill relaxes
        assert np.abs(s.positions() - x).max() < 1e-4 * scale
    # body 0 held: it stands still to the bit while body 1 goes on
    ens.hold(0)
    x0, x1 = (p.copy() for p in ens.member_positions())
    ens.step(50)
    a, b = ens.member_positions()
    assert np.array_equal(a, x0) and not np.array_equal(b, x1)
    assert list(ens.body_steps) == [150, 200]


def test_cure_and_test_together_match_each_body_alone(two_bodies):
    """The cure stops each body at the check its solo cure stops at; the thesis protocol's
    curves agree with the solo tests' to float32 rounding (summation order)."""
    spec = Cure(max_steps=20000)
    solo = [stages.cure(b, spec, device="cpu") for b in two_bodies]
    together = cure_together(two_bodies, [spec, spec], device="cpu")
    for (b1, r1), (b2, r2) in zip(solo, together):
        assert (r1.reason, r1.steps, r1.dt) == (r2.reason, r2.steps, r2.dt)
        assert np.abs(b1.position - b2.position).max() < 1e-4
    specimens = [stages.cut(b, Cut(angles=[0, 90], width=10, height=20)) for b, _ in solo]
    test = TestSpec(strain=0.02, samples=40, protocol="thesis")
    alone = [stages.compression_test(s, test, device="cpu") for s in specimens]
    side = compression_together(specimens, test, device="cpu")
    for r1, r2 in zip(alone, side):
        assert (r1.steps, r1.sample_every, r1.dt) == (r2.steps, r2.sample_every, r2.dt)
        for c1, c2 in zip(r1.specimens, r2.specimens):
            assert len(c1.stress) == len(c2.stress)
            np.testing.assert_allclose(c2.time, c1.time, rtol=1e-12)
            np.testing.assert_allclose(c2.stress, c1.stress, rtol=0, atol=1e-5 * np.abs(c1.stress).max())
            np.testing.assert_allclose(c2.strain, c1.strain, rtol=0, atol=1e-6)


def test_bodies_together_stall_and_go_on_in_float64_as_alone(monkeypatch, two_bodies):
    """A float32 cure together that stalls above the floor's allowance is held there and, under
    precision 'auto', goes on alone in float64 to the tolerance, as its solo cure does (the
    stall forced by a tolerance float32 cannot reach), instead of stepping to the limit."""
    import sys

    C = sys.modules["grfsim.stages.cure"]
    monkeypatch.setattr(C, "FLOOR_FACTOR", 1.0)
    monkeypatch.setattr(C, "FLOAT32_FLOOR_ULPS", 0.0)
    spec = Cure(force_tolerance=1e-7, max_steps=40000)
    for body, res in cure_together(two_bodies, [spec, spec], device="cpu", precision="float32"):
        assert res.precision == "float32, then float64" and res.cured, (res.reason, res.max_force)
        assert res.max_force < 1e-7 and res.steps < spec.max_steps
    only32 = spec.model_copy(update={"precision": "float32"})
    for _, res in cure_together(two_bodies, [only32, only32], device="cpu", precision="float32"):
        assert res.reason == "stalled" and not res.cured and res.steps < spec.max_steps


def test_layer_means_and_closest_pairs_are_each_bodys(two_bodies):
    """A sample's strain layers summed on the device (engine.LayerMeans) equal numpy's means of
    the positions read back, before and after the lists' builds re-sort the state; each
    body's closest pair is its own (its guard's), the smallest of them the whole's."""
    from grfsim.engine.layers import LayerMeans

    ens = Ensemble(two_bodies, drags=[0.3, 0.5], device="cpu")
    solo = [Simulation(b, device="cpu") for b in two_bodies]
    assert ens._min_gaps == pytest.approx([s._min_gap for s in solo], rel=1e-6)
    assert ens._min_gap == min(ens._min_gaps) and ens._min_gaps[0] != ens._min_gaps[1]
    rng = np.random.default_rng(0)
    o = ens.offsets
    sets = [(o[0] + rng.choice(two_bodies[0].n, 1), 0), (o[1] + rng.choice(two_bodies[1].n, 17, replace=False), 1),
            (np.arange(o[0], o[1]), 0)]
    body = [0, 1, 0]
    layers = LayerMeans(ens, sets, [ens.member_units[b].D0 for b in body])
    builds = ens.lists.builds
    for _ in range(2):
        x = ens.positions()
        np.testing.assert_allclose(layers.means(), [x[ix, a].mean() for ix, a in sets], rtol=1e-12, atol=0)
        ens.step(400)
    assert ens.lists.builds > builds  # (the state was re-sorted in between)


def test_layer_means_in_blocks_of_a_few_members(two_bodies, monkeypatch):
    """A GPU sums a layer in blocks of members (engine.layers.MEMBERS_A_BLOCK) and adds the
    blocks' sums on the host: the same means to rounding as one block a layer."""
    from grfsim.engine import layers as lm

    ens = Ensemble(two_bodies, device="cpu")
    sets = [(np.arange(0, 17), 1), (np.arange(ens.offsets[1], ens.offsets[2]), 0), (np.array([3]), 0)]
    whole = lm.LayerMeans(ens, sets, [1.0, 1.0, 1.0]).means()
    monkeypatch.setattr(lm, "members_a_block", lambda device, size: 5)
    cut = lm.LayerMeans(ens, sets, [1.0, 1.0, 1.0])
    assert cut.sums.shape[0] == 4 + -(-(ens.offsets[2] - ens.offsets[1]) // 5) + 1
    np.testing.assert_allclose(cut.means(), whole, rtol=1e-12, atol=0)
