"""The linear stage (SPEC section 8): each settled specimen's stiffness, the linear isotropic
deviation, and the body's elastic tensor, from the stiffness matrix (``grfsim.linear``)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace

import numpy as np

from ..body import Body
from ..isotropy import angle_key
from ..linear import ElasticTensor, linear_isotropic_deviation, linear_response, specimen_stiffness
from ..engine.integrators import FIRE
from ..scene import Cure, Integrator, Linear
from .compression import settle
from .cure import cure
from .protocol import Steps


@dataclass
class LinearReport:
    """A job's linear response.  platen: 'glued' | 'wall_springs'; specimens: each settled
    specimen's ``SpecimenStiffness`` (stress / strain in the test's units); isotropic_deviation:
    eq. 14 on the linear curves, percent by angle key; tensor: the body's ``ElasticTensor``
    (Voigt C, E and nu by direction, isotropy index), or None; dynamic: with a test, each
    specimen's dynamic secant stiffness in the test's linear window beside its linear
    stiffness (``beside_dynamic``)."""

    platen: str
    specimens: list = field(default_factory=list)
    isotropic_deviation: dict = field(default_factory=dict)
    tensor: ElasticTensor | None = None
    dynamic: dict = field(default_factory=dict)

    @property
    def stiffness(self) -> dict[str, float]:
        return {angle_key(s.angle): s.stiffness for s in self.specimens}

    def to_dict(self) -> dict:
        out = {"platen": self.platen, "stiffness": self.stiffness, "isotropic_deviation": self.isotropic_deviation,
               "specimens": [_plain(s.as_dict()) for s in self.specimens], "tensor": None}
        if self.dynamic:
            out["dynamic"] = self.dynamic
        if self.tensor is not None:
            out["tensor"] = tensor_dict(self.tensor)
        return out


def tensor_dict(t: ElasticTensor) -> dict:
    """The tensor's figures as plain data (E and nu every degree in 2D).  A tensor with zero
    modes has no E along some directions (NaN there): E_mean, E_min, E_max are over the
    directions that have one (NaN when none does), E_missing counts the others."""
    E = np.asarray(t.E, dtype=np.float64)
    has = np.isfinite(E)
    return {"C": np.asarray(t.C).tolist(), "isotropy_index": t.isotropy_index,
            "distance_to_isotropic": t.distance_to_isotropic, "bulk": t.bulk, "shear": t.shear,
            "E_mean": float(np.mean(E[has])) if has.any() else float("nan"),
            "E_min": float(np.min(E[has])) if has.any() else float("nan"),
            "E_max": float(np.max(E[has])) if has.any() else float("nan"),
            "E_missing": int((~has).sum()), "zero_modes": list(t.zero_modes),
            "nu_mean": float(np.nanmean(t.nu)) if np.isfinite(t.nu).any() else float("nan"),
            "angles": None if t.angles is None else np.asarray(t.angles).tolist(),
            "E": np.asarray(t.E).tolist(), "nu": np.asarray(t.nu).tolist(), "volume": t.volume,
            "boundary": t.boundary, "layer": t.layer, "iterations": list(t.iterations), "balance": t.balance,
            "periodic": t.periodic, "stress": t.stress, "rattlers": t.rattlers,
            "soft_spot": None if t.soft_spot is None else t.soft_spot.to_dict()}


def _plain(d: dict) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


BALANCE_MARGIN = 10.0  # FIRE goes this far under the linear stage's balance tolerance


def balance(body: Body, tolerance: float, *, integrator=None, device: str | None = "auto", ticker=None) -> Body:
    """``body`` brought to force balance by FIRE in float64 (its largest force under
    ``tolerance`` / BALANCE_MARGIN k_c D0), at rest: the state the stiffness matrix is taken
    about.  float64 because a close pack's specimens hold near-floppy surface particles: a
    float32 relaxation can move one into a neighbouring equilibrium of another stiffness
    (1-2% at the 0.2x thesis scale), breaking the lattice's symmetry."""
    # (the scene's skin: a settled body moves little, so FIRE_SKIN's longer lists would not pay)
    spec = Cure(method=FIRE.name, force_tolerance=tolerance / BALANCE_MARGIN, check_every=100,
                skin=(integrator or Integrator()).skin)
    out, _ = cure(body, spec, integrator=integrator, device=device, precision="float64", ticker=ticker)
    return out.with_state(out.position, np.zeros_like(out.velocity))


def linear(body: Body | None, specimens: list[Body], spec: Linear, *, device: str | None = "cpu",
           ticker=None) -> LinearReport:
    """The linear response of ``specimens`` (settled: a freshly cut specimen is not at
    balance and is refused) and of ``body`` (None: no tensor); ``ticker`` ticks after each
    solve.  Raises ``grfsim.linear.NotAtBalance`` naming the residual force of a body off
    balance."""
    rep = LinearReport(platen=spec.platen)
    total = len(specimens) + 1
    if spec.specimens and specimens:
        for s in specimens:
            rep.specimens.append(specimen_stiffness(s, platen=spec.platen, balance_tol=spec.balance_tolerance,
                                                    device=device))
            if ticker is not None:
                ticker.tick(len(rep.specimens), total)
        rep.isotropic_deviation = {angle_key(a): v for a, v in linear_isotropic_deviation(
            {s.angle: s for s in rep.specimens}).items()}
    if spec.tensor and body is not None:
        rep.tensor = linear_response(body, balance_tol=spec.balance_tolerance, device=device)
    return rep


# ---- the linear stage in the pipeline (grfsim.stages.STAGES) --------------------------------------
def run_linear(job) -> None:
    """Settle the specimens (as a quasi-static test would: the test then uses them too),
    bring them and the body to force balance (FIRE, from where the cures left them) and take
    the linear response of both."""
    scene, res = job.scene, job.result
    spec, ticker = scene.linear, job.ticker("settle")
    specimens = []
    at = {"integrator": scene.integrator, "device": job.device}
    if spec.specimens and res.specimens:
        if res.settled is None:  # (settled already where several bodies settle together)
            res.settled = settle(res.specimens, ticker=ticker, **job.kw)
        balanced = balance(res.settled.body, spec.balance_tolerance, ticker=ticker, **at)
        specimens = replace(res.settled, body=balanced).split()
    body = balance(res.body, spec.balance_tolerance, ticker=ticker, **at) if spec.tensor else None
    res.linear = linear(body, specimens, spec, device=job.device, ticker=ticker)


def write_linear(f, res) -> None:
    """/linear: per specimen (angle, stiffness, poisson_ratio, isotropic_deviation), the
    tensor (C, and E, nu by direction) and the whole report as JSON."""
    lin = res.linear
    lg = f.create_group("linear")
    lg.attrs["platen"] = lin.platen
    if lin.specimens:
        lg.create_dataset("angle", data=np.asarray([s.angle for s in lin.specimens], dtype=np.float64))
        lg.create_dataset("stiffness", data=np.asarray([s.stiffness for s in lin.specimens]))
        lg.create_dataset("poisson_ratio", data=np.asarray([s.poisson_ratio for s in lin.specimens]))
        lg.create_dataset("isotropic_deviation",
                          data=np.asarray([lin.isotropic_deviation[angle_key(s.angle)] for s in lin.specimens]))
    if lin.tensor is not None:
        t = lin.tensor
        tg = lg.create_group("tensor")
        tg.create_dataset("C", data=np.asarray(t.C))
        tg.create_dataset("E", data=np.asarray(t.E))
        tg.create_dataset("nu", data=np.asarray(t.nu))
        tg.create_dataset("direction", data=np.asarray(t.directions))
        for k in ("isotropy_index", "distance_to_isotropic", "bulk", "shear", "volume", "layer", "balance"):
            tg.attrs[k] = float(getattr(t, k))
        if t.soft_spot is not None:
            tg.attrs["soft_spot_share"] = t.soft_spot.share
            tg.attrs["soft_spot_flagged"] = bool(t.soft_spot.flagged)
    lg.attrs["report"] = json.dumps(lin.to_dict())


def linear_steps(scene, inputs) -> dict:
    """The settle and the two FIRE balances (the specimens', the body's): each a cure of the
    default limit."""
    c = Cure()
    return {"linear": Steps(float(c.max_steps), "linear", runs=3, samples=c.max_steps / c.check_every)}


def linear_summary(res) -> dict:
    """The linear response's headline figures (the whole report is in the result files)."""
    d = res.linear.to_dict()
    t = d["tensor"]
    keep = ("E_mean", "E_min", "E_max", "nu_mean", "bulk", "shear", "isotropy_index", "distance_to_isotropic")
    return {"platen": d["platen"], "stiffness": d["stiffness"], "isotropic_deviation": d["isotropic_deviation"],
            "tensor": None if t is None else {k: t.get(k) for k in keep}}
