"""The cure (SPEC section 5): integrate with no external force until the body is at rest."""
from __future__ import annotations

import contextlib
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import warp as wp

from ..body import Body
from ..engine import FireParameters, Simulation, integrators
from ..engine.setup import default_force
from ..engine.sampling import sampled_run
from ..h5body import write_attrs, write_body
from ..integrity import Integrity, integrity
from ..log import note
from ..scene import Cure, Integrator
from ..units import units_for
from .driver import Ticker
from .protocol import Steps

HISTORY_FIELDS = ("step", "kinetic_per_particle", "max_speed", "elastic", "max_force")
# the rounding floor: after 2 windows of checks past the start, the best value of the last
# window no better than FLAT_GAIN x the best of the window before (a quantity still falling
# by 2% a check gains 10% over a window)
FLAT_WINDOW, FLAT_GAIN = 5, 0.9
# cure.method = 'auto': FIRE from this many particles.  A damped cure's slowest modes decay
# over a time that grows with the body's size L (zeta_b is critical for them, so ~L / c):
# its steps grow with L, FIRE's (dt up to 10x the dynamic step, the mixing) far slower
# (bench/RESULTS.md, "The cure at scale")
FIRE_FROM = 100_000
# cure.skin = 'auto': FIRE's list skin at least this (D0).  FIRE at 100x (H100, 352baf9,
# 3 seeds): skin 0.3 built the lists every ~6 steps, its loop 1.41-1.54 s; 0.6: 182-213
# builds, 1.14-1.29 s; 0.9: 97-117 builds, 1.05-1.29 s (bench/RESULTS.md, "FIRE's skin")
FIRE_SKIN = 0.6
FLOOR_FACTOR = 10.0  # the floor counts as at rest within this factor of the tolerances
# float32's floor of the elastic residual, in ulps of the body's farthest coordinate (k_c D0):
# 3-5 on the 4x thesis body (bench/RESULTS.md, "The cure at scale")
FLOAT32_FLOOR_ULPS = 4.0


@dataclass
class CureResult:
    """How a cure ended.

    cured: at force balance (by tolerance or the float32 rounding floor) and still one body;
    reason: 'tolerance' | 'rounding_floor' | 'step_limit' | 'stalled' (float32, at rest, its
    residual flat above the floor's allowance; under precision 'auto' the cure goes on in
    float64, ``precision`` then 'float32, then float64'); fragmented, integrity_before,
    integrity, warning: whether the body came apart (pieces, largest share), or did not come
    to rest, and what to change; steps, periods (of the stiffest pair);
    kinetic_per_particle (m0 (D0 omega0)^2), max_speed (D0 omega0): at the end; seconds
    (wall time); accelerator, background_damping (damping ratio in omega0, or None); dt (user
    time), dt_limited_by; units {D0, m0, omega0}; history: one row per check,
    HISTORY_FIELDS (elastic energy in user units, max_force in k_c D0); method ('damped' |
    'fire'); max_force: the elastic residual at the returned positions, the largest |F_i|
    of the undamped forces at zero velocity, in k_c D0 (k_c the body's largest); phases:
    seconds by phase (setup, step_choice (within setup), integrity, stepping, rebuilds and
    graph_capture (within stepping: the lists' builds, the host's CUDA graph captures),
    checks, read_back); loop: the stepping loop's counts (rebuilds, skin_checks,
    graph_captures: ``Simulation.loop_counts``; skin: the lists' skin, D0); fire: FIRE's state at the end (its rules,
    dt in user time, restarts), or None; precision: the cure's ('float32' | 'float64' |
    'float32, then float64'; ``cure_precision``)."""

    cured: bool
    reason: str
    fragmented: bool
    integrity_before: Integrity
    integrity: Integrity
    warning: str | None
    steps: int
    periods: float
    kinetic_per_particle: float
    max_speed: float
    seconds: float
    accelerator: str
    background_damping: float | None
    dt: float
    dt_limited_by: str
    units: dict
    history: list
    method: str = "damped"
    max_force: float = float("nan")
    phases: dict = field(default_factory=dict)
    loop: dict = field(default_factory=dict)
    fire: dict | None = None
    precision: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    def history_arrays(self) -> dict[str, np.ndarray]:
        """The history as arrays, HISTORY_FIELDS."""
        return {k: np.asarray([h[k] for h in self.history]) for k in HISTORY_FIELDS}


def slowest_mode_damping(body: Body) -> float:
    """The background damping ratio (in omega0) that about critically damps the body's
    slowest elastic mode: zeta = (pi / 2) c / (L omega0), c the compression-wave speed, L the
    body's longest side.  A drag gamma damps a mode of frequency omega at rate gamma / 2
    while omega > gamma / 2, but only at omega^2 / gamma once overdamped: a drag fit for small
    bodies overdamps a large body's slow modes, and its cure then takes ~L^2 steps instead
    of ~L.  A free rod's slowest mode is pi c / L; a disk's, bending and shearing, lies
    lower: the factor pi / 2 is where bench/cure.py found the fewest steps to cure at 1x
    and 4x the thesis's body (bench/RESULTS.md), and the 1 / L is the theory's."""
    extent = float(np.max(np.ptp(body.position, axis=0))) + 2.0 * float(np.max(body.radius))
    return 0.5 * math.pi * wave_speed(body) / (extent * units_for(body).omega0)


def wave_speed(body: Body) -> float:
    """A compression wave's speed, ~ spacing * sqrt(k_pair / m) (user units)."""
    k = float(np.mean(body.k_c)) / 2.0
    m = float(np.mean(body.masses()))
    return 2.0 * float(np.mean(body.radius)) * math.sqrt(k / m)


def cure(body: Body, spec: Cure, *, integrator: Integrator | None = None, device: str | None = "auto",
         precision: str = "float32", progress=None, ticker: Ticker | None = None) -> tuple[Body, CureResult]:
    """Bring a body to rest, at force balance, with no external force (SPEC sections 5 and 9).

    ``method='damped'``: integrate with the material's damping; ``accelerator='background'``
    adds a drag -gamma v on absolute velocity, gamma = 2 zeta_b omega0: it damps the slow,
    long-wavelength modes that pair damping barely touches, and vanishes at rest, so the
    equilibrium is the same.  ``method='fire'``: FIRE on the undamped forces (``fire_rules``).
    Every ``check_every`` steps the cure takes the kinetic energy per particle, the largest
    speed and the elastic residual (the largest |F_i| at zero velocity, in k_c D0); it is
    cured when all are under their tolerances (FIRE: the energy and the residual), or at the
    float32 rounding floor (``at_rest``), and still one body."""
    integrator = integrator or Integrator()
    ticker = ticker or Ticker(progress)
    ticker.check_steps("cure.max_steps", spec.max_steps, "the cure")
    spec = resolve_method(spec, body.n)
    precision = cure_precision(body, spec, precision)
    phases = Phases()
    with phases("setup"):
        sim, zeta = _simulation(body, spec, integrator, device, precision)
    phases.add("step_choice", sim.setup_seconds["step_choice"])
    loop_before = sim.loop_counts()
    with phases("integrity"):
        whole_before = sim.integrity()
    u = sim.units
    residual_unit = u.force / (float(np.max(body.k_c)) * u.D0)  # non-dimensional force -> k_c D0
    history, end = [], {"reason": "step_limit"}

    def on_sample(d, done, total):
        with phases("checks"):
            history.append({"step": done, "kinetic_per_particle": d.kinetic / body.n / (u.m0 * u.velocity**2),
                            "max_speed": d.max_speed / u.velocity, "elastic": d.elastic,
                            "max_force": sim.elastic_residual() * residual_unit})
        h = history[-1]
        note(kinetic_per_particle=h["kinetic_per_particle"], max_speed=h["max_speed"],
             max_force=h["max_force"])  # for the log lines (grfsim.log)
        reason = at_rest(history, spec) if done > 0 else None
        if reason is None and done > 0 and precision == "float32" and stalled(history, spec):
            reason = "stalled"
        if reason:
            end["reason"] = reason
            return done
        return total

    step = ticker.advance or (lambda s, n, done, total: s.step(n))

    def advance(s, n, done, total):
        with phases("stepping"):
            step(s, n, done, total)
            wp.synchronize_device(s.device)  # (the GPU's work lands in this phase, not the next read)

    t0 = time.perf_counter()
    files = ticker.stage_files("cure", sim, lambda: {"history": history, "end": end})
    start, total = _resumed(files, history, end, on_sample, sim, spec.max_steps)
    steps = sampled_run(sim, total, spec.check_every, on_sample, advance=advance, tick=ticker.tick, start=start,
                        observe=files and files.observe)
    phases.add("checks", time.perf_counter() - t0 - phases.get("stepping") - phases.get("checks"))  # diagnostics
    with phases("read_back"):
        out = sim.to_body()
    with phases("integrity"):
        wholes = whole_before, sim.integrity()
    loop = {k: v - loop_before[k] for k, v in sim.loop_counts().items()}  # (the set-up's first build left out)
    loop["skin"] = sim.skin  # (D0: cure_skin's)
    phases.add("rebuilds", loop.pop("rebuild_seconds"))
    phases.add("graph_capture", loop.pop("capture_seconds"))
    res = cure_result(body, out, sim, end["reason"], steps, history, spec, zeta, 0.0, phases, wholes)
    res.loop = loop
    res.fire = _fire_state(sim, spec)
    res.precision = precision
    res.seconds = phases.total()
    ticker.done_with(sim)  # (the breakdown's plain step rate: after the result is taken)
    return continue_in_float64(out, res, spec, integrator, device, ticker)


def continue_in_float64(body: Body, res: CureResult, spec: Cure, integrator, device, ticker: Ticker):
    """(body, res) as the cure left them, or, for a float32 cure that stalled under
    precision 'auto' with steps left, the cure gone on in float64 (``_in_float64``)."""
    if res.reason == "stalled" and spec.precision == "auto" and res.steps < spec.max_steps:
        return _in_float64(body, res, spec, integrator, device, ticker)
    return body, res


def _in_float64(body: Body, first: CureResult, spec: Cure, integrator, device, ticker: Ticker):
    """A float32 cure that stalled, under precision 'auto', goes on in float64 from where it
    stopped: one result, its steps, periods, seconds and history (steps counted on) both
    parts'."""
    rest = spec.model_copy(update={"precision": "float64", "max_steps": spec.max_steps - first.steps})
    plain = Ticker(ticker.progress, ticker.limits, ticker.start, None, ticker.stage, ticker.meter)  # (no run files)
    out, res = cure(body, rest, integrator=integrator, device=device, precision="float64", ticker=plain)
    res.history = first.history + [dict(h, step=h["step"] + first.steps) for h in res.history[1:]]
    res.steps += first.steps
    res.periods += first.periods
    res.seconds += first.seconds
    res.integrity_before = first.integrity_before
    res.phases = {k: res.phases.get(k, 0.0) + first.phases.get(k, 0.0) for k in {*res.phases, *first.phases}}
    res.loop = {k: res.loop.get(k, 0) + first.loop.get(k, 0) for k in {*res.loop, *first.loop}}
    res.precision = "float32, then float64"
    return out, res


def _resumed(files, history: list, end: dict, on_sample, sim, total: int) -> tuple[int, int]:
    """The cure's first sample, or its state at the run folder's checkpoint (``history`` and
    ``end`` filled in, the simulation put back): (steps done, steps planned)."""
    host = files.resumed() if files is not None else None
    if host is not None:
        history[:] = host["stage"]["history"]
        end.update(host["stage"]["end"])
        return host["done"], host["total"]
    d = sim.diagnostics()
    on_sample(d, 0, total)
    if files is not None:
        files.begin(d)
    return 0, total


def cure_precision(body: Body, spec: Cure, precision: str) -> str:
    """The cure's precision: ``spec.precision``, or for 'auto' the stage's, made float64
    where float32 positions cannot hold the body at balance: a coordinate of size x lies on
    a grid of ulp(x), and the forces rounding then leaves reach FLOAT32_FLOOR_ULPS ulps of
    the farthest coordinate (in k_c D0); float64 once that passes the rounding floor's
    allowance (FLOOR_FACTOR x force_tolerance)."""
    if spec.precision != "auto":
        return spec.precision
    if precision != "float32" or body.n == 0:
        return precision
    d0 = 2.0 * float(np.min(body.radius))
    far = float(np.max(np.abs(np.asarray(body.position, np.float64)))) / d0
    floor = FLOAT32_FLOOR_ULPS * float(np.spacing(np.float32(far)))
    return "float64" if floor >= FLOOR_FACTOR * spec.force_tolerance else precision


def resolve_method(spec: Cure, n: int) -> Cure:
    """``spec`` with method 'auto' made 'damped' or 'fire' for a body of ``n`` particles."""
    if spec.method != "auto":
        return spec
    return spec.model_copy(update={"method": integrators.FIRE.name if n >= FIRE_FROM else "damped"})


def cure_skin(spec: Cure, integrator: Integrator, method: integrators.Method) -> float:
    """The cure's list skin (D0): cure.skin, or for 'auto' the scene's integrator.skin, at
    least FIRE_SKIN for a minimiser."""
    if spec.skin != "auto":
        return float(spec.skin)
    return max(integrator.skin, FIRE_SKIN) if method.minimiser else integrator.skin


def cure_method(spec: Cure, integrator: Integrator) -> integrators.Method:
    """The registered integrator a cure (its method resolved) runs: the scene's dynamics for
    'damped', else the minimiser it names."""
    if spec.method == "damped":
        return integrators.get(integrator.method)
    return integrators.get(spec.method, "cure.method", minimiser=True)


NESTED_PHASES = ("step_choice", "rebuilds", "graph_capture")


class Phases:
    """Seconds by phase, summed over its ``with phases(name)`` blocks."""

    def __init__(self):
        self.seconds = {}

    @contextlib.contextmanager
    def __call__(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - t0)

    def add(self, name: str, seconds: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    def get(self, name: str) -> float:
        return self.seconds.get(name, 0.0)

    def total(self) -> float:
        """All phases but those inside another (NESTED_PHASES: step_choice is part of setup,
        rebuilds and graph_capture of stepping)."""
        return sum(v for k, v in self.seconds.items() if k not in NESTED_PHASES)


def _fire_state(sim, spec: Cure) -> dict | None:
    st = sim.integrator.minimiser_state()
    if st is None:
        return None
    return {"rules": spec.fire_rules, "dt": st["dt"] / sim.units.omega0, "restarts": st["restarts"],
            "steps": st["steps"]}


def _simulation(body: Body, spec: Cure, integrator: Integrator, device, precision) -> tuple[Simulation, float | None]:
    """The cure's simulation, and the background damping ratio (None without a drag)."""
    method = cure_method(spec, integrator)
    common = dict(device=device, precision=precision, steps_per_period=integrator.steps_per_period,
                  skin=cure_skin(spec, integrator, method))
    if method.minimiser:
        return Simulation(body, force=default_force(body).without_damping(), method=method.name,
                          fire=FireParameters.named(spec.fire_rules), **common), None
    zeta = slowest_mode_damping(body) if spec.background_damping == "auto" else float(spec.background_damping)
    drag = 2.0 * zeta * units_for(body).omega0 if spec.accelerator == "background" else None
    return Simulation(body, drag=drag, method=method.name, **common), zeta


def at_rest(history: list, spec: Cure) -> str | None:
    """'tolerance': the kinetic energy per particle, the elastic residual and (damped) the
    largest speed under their tolerances.  'rounding_floor' (float32 rounding leaves a floor
    of force and speed noise): within FLOOR_FACTOR of those, and none of the residual (and
    the speed) still falling: the same rule in either precision, which never looks back to
    the start (a fresh fill's speed there is 0)."""
    h = history[-1]
    ke, f, v = h["kinetic_per_particle"], h["max_force"], h["max_speed"]
    damped = spec.method == "damped"
    if ke < spec.ke_tolerance and f < spec.force_tolerance and (not damped or v < spec.speed_tolerance):
        return "tolerance"
    near = ke < spec.ke_tolerance and f < FLOOR_FACTOR * spec.force_tolerance and \
        (not damped or v < FLOOR_FACTOR * spec.speed_tolerance)
    if near and _flat(history, "max_force") and (not damped or _flat(history, "max_speed")):
        return "rounding_floor"
    return None


def stalled(history: list, spec: Cure) -> bool:
    """A float32 cure at rest (kinetic energy under its tolerance) whose residual (and speed)
    no longer fall, the residual above the rounding floor's allowance: the body sits on a
    fixed point of float32's arithmetic that further steps do not leave (a 0.2x body's
    specimens side by side stayed at 1.09e-4 k_c D0 for 190,000 steps)."""
    h = history[-1]
    damped = spec.method == "damped"
    return h["kinetic_per_particle"] < spec.ke_tolerance and h["max_force"] >= FLOOR_FACTOR * spec.force_tolerance \
        and _flat(history, "max_force") and (not damped or _flat(history, "max_speed"))


def _flat(history: list, key: str) -> bool:
    """Whether ``key`` has stopped falling: 2 windows of checks after the start, the last
    window's best no better than FLAT_GAIN x the window before's."""
    w = FLAT_WINDOW
    if len(history) - 1 < 2 * w:
        return False
    last, before = (min(h[key] for h in history[a:b]) for a, b in ((-w, None), (-2 * w, -w)))
    return last >= FLAT_GAIN * before


def cure_result(before: Body, out: Body, sim, reason: str, steps: int, history: list, spec: Cure, zeta: float | None,
                seconds: float, phases: Phases | None = None, wholes: tuple | None = None) -> CureResult:
    """The result of a cure that ended with ``reason``; its max_force is the last check's
    elastic residual (the state the body is returned in); ``wholes``: the integrity before
    and after (default: found on the host)."""
    phases = phases or Phases()
    whole_before, whole_after = wholes or (integrity(before), integrity(out))
    # a body whose residual energy blew it apart is not a cured body (the thesis warns of
    # this at high O_max): say so, with the pieces, instead of returning it silently
    fragmented = whole_after.largest_fraction < 0.99 * whole_before.largest_fraction or \
        whole_after.components > whole_before.components + max(1, before.n // 1000)
    h = history[-1]
    warning = None
    if fragmented:
        warning = (f"the body came apart while curing: {whole_after.components} pieces (was "
                   f"{whole_before.components}), the largest holds {whole_after.largest_fraction:.1%} "
                   f"of the particles, {whole_after.isolated_particles} on their own. Its residual energy "
                   "(overlaps from the fill) exceeded what its bonds hold: lower fill.o_max, or raise the "
                   "damping (material.c_c / cure.background_damping)")
    elif reason == "stalled":
        warning = (f"the cure stopped falling at an elastic residual of {h['max_force']:.3g} k_c D0, above the "
                   f"rounding floor's allowance ({FLOOR_FACTOR:g} x cure.force_tolerance {spec.force_tolerance:g}): "
                   "float32 cannot hold this body at balance; cure with precision = 'float64' (or 'auto')")
    elif reason == "step_limit":
        warning = (f"the body is not at rest after {steps} steps (cure.max_steps): its elastic residual is "
                   f"{h['max_force']:.3g} k_c D0 (cure.force_tolerance {spec.force_tolerance:g}), its kinetic "
                   f"energy {h['kinetic_per_particle']:.3g} per particle (cure.ke_tolerance "
                   f"{spec.ke_tolerance:g}): raise cure.max_steps, or cure with method = 'fire'")
    u = sim.units
    return CureResult(cured=reason in ("tolerance", "rounding_floor") and not fragmented, reason=reason,
                      fragmented=bool(fragmented), integrity_before=whole_before, integrity=whole_after,
                      warning=warning, steps=steps, periods=steps * sim.dt / (2 * math.pi),
                      kinetic_per_particle=h["kinetic_per_particle"], max_speed=h["max_speed"],
                      seconds=seconds, accelerator=spec.accelerator if spec.method == "damped" else "none",
                      background_damping=zeta if spec.accelerator == "background" else None,
                      dt=sim.dt / u.omega0, dt_limited_by=sim.dt_limited_by, units=u.as_dict(), history=history,
                      method=spec.method, max_force=h["max_force"], phases=dict(phases.seconds))


# ---- the cure as a pipeline stage (grfsim.stages.STAGES) ------------------------------------------
def run_cure(job) -> None:
    res = job.result
    body, res.cure = cure(res.body, job.scene.cure, ticker=job.ticker("cure"), **job.kw)
    res.bodies["cure"] = body


def write_cure(f, res) -> None:
    """/cure: the cured body, the result's fields as attributes, the history as datasets."""
    g = f.create_group("cure")
    write_body(g.create_group("particles"), res.bodies["cure"])
    write_attrs(g, {k: v for k, v in res.cure.to_dict().items() if k != "history"})
    hg = g.create_group("history")
    for k, v in res.cure.history_arrays().items():
        hg.create_dataset(k, data=v)


def cure_steps(scene, inputs) -> dict:
    c = scene.cure
    return {"cure": Steps(float(c.max_steps), "cure.max_steps", samples=c.max_steps / c.check_every)}


def cure_line(res) -> str:
    c = res.cure
    return f"{c.reason} after {c.steps} steps ({c.periods:.1f} periods)"


def cure_summary(res) -> dict:
    return {k: getattr(res.cure, k) for k in ("reason", "steps", "periods", "cured", "fragmented", "warning")}
