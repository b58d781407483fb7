"""The quasi-static test with glued platens (``test.platen = "glued"``): the linear stage's
platen layers move with their platens, and the curve's slope at small strain is the glued
linear stiffness (the validation of the one by the other: docs/linear_response.md)."""
from pathlib import Path

import numpy as np
import pytest

import grfsim
from grfsim.linear.lattices import hex_body
from grfsim.linear.response import platen_sets
from grfsim.scene import Cut
from grfsim.stages.compression import loading_walls, side_by_side
from grfsim.stages.platens import GluedPlatens

TINY = Path(__file__).resolve().parents[1] / "examples" / "tiny.toml"
STRAIN = 2e-4  # far under the strain of the first rearrangement; float64: a float32 position loses such steps


@pytest.fixture(scope="module")
def glued():
    doc = grfsim.Scene.from_file(TINY).to_dict()
    doc.update(precision="float64", linear={"tensor": False},
               test={"strain": STRAIN, "samples": 40, "platen": "glued"})
    return grfsim.run(doc, device="cpu")


def test_glued_slope_is_the_linear_stiffness(glued):
    """Least-squares slope of stress against wall strain from 10% of the test on: within 1% of
    the glued linear stiffness at every angle (measured 0.014-0.034%).  The stress is over the
    settled specimen's width, as the linear stage takes it (the cut's width is 1-4% less)."""
    assert glued.test.platen == "glued"
    for c, lin in zip(glued.test.specimens, glued.linear.specimens):
        e, s = np.asarray(c.strain_wall), np.asarray(c.stress)
        k = e >= 0.1 * STRAIN
        slope = np.polyfit(e[k], s[k], 1)[0]
        assert abs(slope / lin.stiffness - 1) < 0.01, (c.angle, slope, lin.stiffness)
    dyn = glued.linear.to_dict()["dynamic"]
    assert set(dyn) == {"0", "45", "90"}
    for row in dyn.values():
        assert abs(row["linear_over_wall"] - 1) < 0.01 and row["test_platen"] == "glued"


def test_the_layers_are_the_linear_stages():
    """The glued layers are ``platen_sets``'s, held (HELD_MASS) and moving at the walls' speeds."""
    body = hex_body(5.0, 0.5)
    specs = grfsim.cut(body, Cut(angles=[0.0, 90.0], width=4.3, height=8.6))
    side, off = side_by_side(specs)
    walls = [w for g in range(2) for w in loading_walls(side, float(np.min(side.position[off[g]:off[g + 1], 1]) - 0.5),
                                                        float(np.max(side.position[off[g]:off[g + 1], 1]) + 0.5),
                                                        0.01, 1.0)]
    held, platens = GluedPlatens.glue(side, off, walls)
    for g, s in enumerate(specs):
        bottom, top, _ = platen_sets(s, "glued", None, 0.005)
        assert np.array_equal(platens.layers[g][0] - off[g], np.nonzero(bottom)[0])
        assert np.array_equal(platens.layers[g][1] - off[g], np.nonzero(top)[0])
        assert np.all(held.velocity[platens.layers[g][0], 1] > 0) and np.all(held.velocity[platens.layers[g][1], 1] < 0)
    assert np.allclose(held.masses()[~platens.free], 1e9 * side.masses()[~platens.free])


def test_platen_field_defaults_to_walls_and_is_checked():
    doc = grfsim.Scene.from_file(TINY).to_dict()
    assert grfsim.Scene.from_dict(doc).test.platen == "walls"
    doc["test"]["platen"] = "sticky"
    with pytest.raises(grfsim.InputError, match="test.platen"):
        grfsim.Scene.from_dict(doc)
