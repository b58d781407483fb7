"""Image specimens give the same linear stiffness: the close pack's specimens at 30 and 90
degrees (and 0 and 60) are images under the lattice's rotation by 60 degrees, to the
rounding of a float32 cure; their glued platens must hold the same particles, though a whole
row sits at exactly one diameter from each extent (the layer's depth)."""
import numpy as np

from grfsim.experiments import paper, paper_body
from grfsim.linear.response import within_layer
from grfsim.pipeline import run
from grfsim.scene import Scene


def test_a_row_at_the_layer_depth_is_taken_in_whatever_the_rounding():
    rows = np.repeat([0.0, 0.79, 1.58, 2.37], 5)
    for jitter in (0.0, 4e-7, -4e-7):
        s = rows + jitter * np.sign(np.sin(np.arange(rows.size)))
        assert within_layer(s, 1.58, 1e-3).sum() == 10  # two rows: the one at the depth left out
    assert within_layer(rows + 0.3, 1.58, 1e-3).sum() == 10  # nothing near the depth: s < depth as before
    chain = np.r_[0.0, 1.58 - 2.9e-3, 1.58 - 1.5e-3, 1.58 + 1e-7, 1.6]
    assert within_layer(chain, 1.58, 1e-3).sum() == 1  # chained by gaps under 2 margin, cut in the gap below


def test_close_pack_image_specimens_agree():
    """The paper's CP body at scale 0.05 (253 particles): fill, cure (float32), cut, settle,
    FIRE balance (float64), glued-platen stiffness.  Measured: 2e-8 (0/60) and 2e-8 (30/90);
    a plain cut at the layer's depth (s < depth), which takes or leaves the row lying at the
    depth by rounding, leaves 30 and 90 degrees 2% apart."""
    doc = paper.scenes(0.05, seeds=(1,), device="cpu")["cp"]
    doc = paper_body.base_document({**doc, "fill": {**doc["fill"], "count": 253}})
    lin = run(Scene.from_dict(doc), device="cpu").linear
    S = {s.angle: s for s in lin.specimens}
    assert abs(S[0.0].stiffness / S[60.0].stiffness - 1) < 1e-6
    assert abs(S[30.0].stiffness / S[90.0].stiffness - 1) < 1e-6
    assert (S[30.0].bottom, S[30.0].top) == (S[90.0].bottom, S[90.0].top)
    assert abs(S[0.0].stiffness / S[30.0].stiffness - 1) > 1e-2  # the two families differ (their boundaries)
