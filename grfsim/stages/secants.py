"""The dynamic test's secants beside the linear stiffness: what a job with both a linear
stage and a test reports of the two side by side."""
from __future__ import annotations

import numpy as np

from ..isotropy import angle_key, stress_at, windows_for


def beside_dynamic(rep, test, strain: float, samples: int = 33) -> dict:
    """Each specimen's dynamic secant stiffness over the test's linear window (``windows_for``:
    1/8 to 1/2 of the target strain), on the wall strain and on the 20%-particle strain,
    beside its linear stiffness; kept in ``rep.dynamic`` by angle key.  The secant is
    (sigma(hi) - sigma(lo)) / (hi - lo), sigma read by ``isotropy.stress_at``.  With walls
    the two differ by the seating and the rearrangements the linear response leaves out;
    with glued platens (``test.platen = "glued"``) the slope at small strain is the glued
    linear stiffness (docs/linear_response.md)."""
    lo, hi = windows_for(strain)["linear"]
    grid = np.linspace(lo, hi, samples)
    curves = {angle_key(c.angle): c for c in test.specimens}
    out = {}
    for s in rep.specimens:
        c = curves.get(angle_key(s.angle))
        if c is None:
            continue
        row = {"linear": s.stiffness, "window": [lo, hi], "test_platen": getattr(test, "platen", "walls")}
        for name, e in (("wall", c.strain_wall), ("particle", c.strain)):
            sig = stress_at(np.asarray(e), np.asarray(c.stress), grid)
            sec = float((sig[-1] - sig[0]) / (hi - lo)) if np.max(e) >= hi else float("nan")
            row[f"secant_{name}"] = sec
            row[f"linear_over_{name}"] = s.stiffness / sec if sec > 0 else float("nan")
        out[angle_key(s.angle)] = row
    rep.dynamic = out
    return out
