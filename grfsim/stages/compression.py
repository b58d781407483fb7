"""The compression test (SPEC section 5): each specimen between its own two rigid walls, all
specimens side by side in one simulation."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..body import Body
from ..engine import Simulation, Wall
from ..engine.ensemble import concat
from ..engine.layers import LayerMeans
from ..engine.sampling import sampled_run
from ..h5body import write_attrs
from ..isotropy import angle_key
from ..log import note
from ..scene import Cure, Integrator, Test
from ..units import units_for
from .cure import CureResult, cure, slowest_mode_damping, wave_speed
from .driver import Ticker
from .platens import GluedPlatens
from .protocol import Steps
from .secants import beside_dynamic

QUASI_STATIC_TRANSITS = 40  # the test lasts this many compression-wave transits of the specimen
THESIS_DAMPING_RATIO = 150.0  # the thesis code's damping (several hundred at cure), halved at test
STRAIN_LAYER = 0.2  # the strain is measured on the top and bottom 20% of particles (the thesis code's)
CURVE_FIELDS = ("strain", "strain_raw", "strain_wall", "stress", "lateral_strain", "poisson_ratio", "time")


@dataclass
class SpecimenCurves:
    """One specimen's test, one row per sample (arrays (samples,)).

    strain: from the mean height of the top and bottom 20% of particles, zeroed where it
    first turns positive (SPEC section 5); strain_raw: before zeroing; strain_wall: the walls'
    closure over the specimen's height; stress: mean wall force / width (3D: / area), user
    units; lateral_strain: of the left and right 20%; poisson_ratio: lateral / axial (NaN
    while the strain is not positive); time: user units.  angle (degrees), n (particles)."""

    angle: float
    n: int
    strain: np.ndarray
    strain_raw: np.ndarray
    strain_wall: np.ndarray
    stress: np.ndarray
    lateral_strain: np.ndarray
    poisson_ratio: np.ndarray
    time: np.ndarray

    def to_dict(self) -> dict:
        return {"angle": self.angle, "n": self.n, **{k: getattr(self, k) for k in CURVE_FIELDS}}


@dataclass
class CompressionResult:
    """A compression test: the curves per specimen and how the test ran.

    protocol; steps, sample_every; relax: the settle before the walls came in (or None);
    seconds (wall time); duration (user time of the loading); wall_speed: each specimen's
    bottom wall speed (user units); kinetic_to_work_max / _final and kinetic_to_elastic_max /
    _final: kinetic energy over the walls' work and over the stored elastic energy (second
    half of the test; quasi-static when small); units {D0, m0, omega0}; dt (user time),
    dt_limited_by; particle_steps_per_s; platen: "walls" or "glued" (``Test.platen``)."""

    specimens: list[SpecimenCurves]
    protocol: str
    steps: int
    sample_every: int
    relax: CureResult | None
    seconds: float
    duration: float
    wall_speed: list
    kinetic_to_work_max: float
    kinetic_to_work_final: float
    kinetic_to_elastic_max: float
    kinetic_to_elastic_final: float
    units: dict
    dt: float
    dt_limited_by: str
    particle_steps_per_s: float
    platen: str = "walls"

    def curve(self, angle) -> SpecimenCurves:
        """The curves of the specimen at ``angle`` degrees (``result.test.curve(30)``)."""
        from ..frames import curve

        return curve(self, angle)

    @property
    def curves(self) -> dict[float, SpecimenCurves]:
        """The specimens' curves keyed by angle (degrees)."""
        return {float(c.angle): c for c in self.specimens}

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["specimens"] = [c.to_dict() for c in self.specimens]
        d["relax"] = None if self.relax is None else self.relax.to_dict()
        return d


def thesis_damping(body: Body, ratio: float) -> Body:
    """The thesis code's heavy damping: c = 2 ratio sqrt(k m_mid) (a pair damping ratio ~ ratio)."""
    mid = body.n // 2
    m = float(body.masses()[mid])
    cc = 2 * ratio * math.sqrt(float(np.atleast_1d(body.k_c)[mid if np.ndim(body.k_c) else 0]) * m)
    ct = 2 * ratio * math.sqrt(float(np.atleast_1d(body.k_t)[mid if np.ndim(body.k_t) else 0]) * m)
    return replace(body, c_c=cc, c_t=ct, meta=dict(body.meta))


def side_by_side(specimens: list[Body]) -> tuple[Body, np.ndarray]:
    """One body holding the specimens in a row along x, far enough apart not to interact.
    Returns it and the particle offsets of each specimen."""
    reach = 4.0 * max(float(np.max(s.attraction_radii())) for s in specimens) + 1.0
    x_off, parts = 0.0, []
    for s in specimens:
        p = s.position.copy()
        p[:, 0] += x_off - float(np.min(p[:, 0] - s.radius))
        x_off = float(np.max(p[:, 0] + s.radius)) + reach
        parts.append(p)
    body = concat([s.with_state(p, s.velocity) for s, p in zip(specimens, parts)])
    return body, np.cumsum([0] + [s.n for s in specimens])


def loading_duration(spec: Test, body: Body, heights) -> float:
    """How long the walls take to reach ``spec.strain`` (user time units): from the wall
    speed if given; the thesis code's 6.7% in 5 periods; or 40 compression-wave transits of
    the mean specimen height (quasi-static)."""
    u0 = units_for(body)
    if spec.wall_speed is not None:
        return spec.strain * float(np.mean(heights)) / (2.0 * spec.wall_speed * u0.velocity)
    if spec.protocol == "thesis":
        return (spec.strain / (2 * 10.0 / 300.0)) * 5 * 2 * math.pi / u0.omega0
    return QUASI_STATIC_TRANSITS * float(np.mean(heights)) / wave_speed(body)


def loading_walls(body: Body, y_bot: float, y_top: float, strain: float, duration: float) -> list:
    """The two rigid walls of one specimen (bottom moving up, top down) that close by
    ``strain`` of its height y_top - y_bot in ``duration``, damped with the body's largest c_c."""
    vw = strain * (y_top - y_bot) / (2.0 * duration)  # the specimen reaches the target strain at the end
    up = np.eye(body.dim)[1]
    c_wall = float(np.max(body.c_c))
    return [Wall(point=up * y_bot, normal=up, velocity=up * vw, damping=c_wall),
            Wall(point=up * y_top, normal=-up, velocity=-up * vw, damping=c_wall)]


@dataclass
class SpecimenFrame:
    """A specimen's reference, as the test starts (settled): its extent along y, the area the
    stress is taken over (its width, 3D: width x depth, including radii: the settle moves the
    cut surfaces, and the linear stage takes the same), the particles the strains are
    measured on (bottom, top, left, right 20%) and their reference spans (height, width)."""

    y_bot: float
    y_top: float
    layers: dict
    ref: tuple
    area: float = float("nan")

    @classmethod
    def of(cls, p: np.ndarray, s: Body) -> "SpecimenFrame":
        y_bot, y_top = float(np.min(p[:, 1] - s.radius)), float(np.max(p[:, 1] + s.radius))
        span = [float(np.max(p[:, a] + s.radius) - np.min(p[:, a] - s.radius)) for a in range(s.dim)]
        area = span[0] if s.dim == 2 else span[0] * span[2]
        q = max(1, int(round(STRAIN_LAYER * s.n)))
        # stable: a lattice has rows of equal y, and an unstable sort orders ties by the CPU's SIMD path
        order_y, order_x = np.argsort(p[:, 1], kind="stable"), np.argsort(p[:, 0], kind="stable")
        L = {"bottom": order_y[:q], "top": order_y[-q:], "left": order_x[:q], "right": order_x[-q:]}
        ref = (p[L["top"], 1].mean() - p[L["bottom"], 1].mean(), p[L["right"], 0].mean() - p[L["left"], 0].mean())
        return cls(y_bot, y_top, L, ref, area)


@dataclass
class CurveRecorder:
    """Curves and energy ratios, sample by sample."""

    specimens: list
    offsets: np.ndarray
    frames: list
    walls: list
    elastic0: float
    curves: list = field(default_factory=list)
    work: float = 0.0
    last_t: float = 0.0
    ke_work: list = field(default_factory=list)
    ke_elastic: list = field(default_factory=list)

    def __post_init__(self):
        self.curves = [{k: [] for k in CURVE_FIELDS if k != "strain_raw"} for _ in self.specimens]
        self.area = [F.area for F in self.frames]

    platens: "GluedPlatens | None" = None

    LAYERS = (("bottom", 1), ("top", 1), ("left", 0), ("right", 0))  # a specimen's strain layers, their axes

    def layer_sets(self, base: int = 0) -> list:
        """Each specimen's strain layers (bottom, top, left, right) as ``engine.LayerMeans``
        sets: (indices in the simulation's order, the body starting at ``base``, axis)."""
        return [(base + self.offsets[g] + F.layers[name], axis) for g, F in enumerate(self.frames)
                for name, axis in self.LAYERS]

    def sample(self, d, means: np.ndarray, sim=None) -> None:
        """``means``: (4 x specimens,) the layers' mean coordinates now, user units, in
        ``layer_sets``'s order (``LayerMeans.means``)."""
        means = np.asarray(means, dtype=np.float64)
        if means.shape != (4 * len(self.specimens),):
            raise ValueError(f"CurveRecorder.sample takes the {4 * len(self.specimens)} strain layers' means "
                             f"(LayerMeans.means, in layer_sets' order), got an array of shape {means.shape}")
        # glued: the body's force on each platen layer, summed, stands in for the force on a wall
        wf = np.asarray(d.wall_forces) if self.platens is None else self.platens.forces(sim.forces())
        kinetic = d.kinetic if self.platens is None else self.platens.kinetic(sim.velocities())
        dt_s = d.time - self.last_t
        self.last_t = d.time
        for g, s in enumerate(self.specimens):
            F = self.frames[g]
            ybot, ytop, xl, xr = means[4 * g: 4 * g + 4]
            eps = 1.0 - (ytop - ybot) / F.ref[0]
            lat = (xr - xl - F.ref[1]) / (F.ref[1] if F.ref[1] > 0 else _width(s))
            vw = self.walls[2 * g].velocity[1]
            closure = 2.0 * vw * d.time
            fb, ft = wf[2 * g][1], wf[2 * g + 1][1]  # force ON the walls: bottom pushed down (<0), top up (>0)
            c = self.curves[g]
            c["strain"].append(eps)
            c["strain_wall"].append(closure / (F.y_top - F.y_bot))
            c["stress"].append(0.5 * (ft - fb) / self.area[g])
            c["lateral_strain"].append(lat)
            c["poisson_ratio"].append(lat / eps if eps > 0 else float("nan"))
            c["time"].append(d.time)
            self.work += (-fb * vw + ft * vw) * dt_s
        self.ke_work.append(kinetic / self.work if self.work > 0 else float("nan"))
        # the elastic energy is a potential (bonds hold negative energy): take what the test stored
        stored = d.elastic - self.elastic0
        self.ke_elastic.append(kinetic / stored if stored > 0 else float("nan"))

    HOST = ("curves", "work", "last_t", "ke_work", "ke_elastic")

    def host_state(self) -> dict:
        """What the samples so far have recorded (a checkpoint's; JSON-able)."""
        return {k: getattr(self, k) for k in self.HOST}

    def load_host_state(self, host: dict) -> None:
        for k in self.HOST:
            setattr(self, k, host[k])

    def specimen_curves(self) -> list[SpecimenCurves]:
        out = []
        for g, s in enumerate(self.specimens):
            c = {k: np.asarray(v) for k, v in self.curves[g].items()}
            out.append(SpecimenCurves(angle=s.meta.get("angle", float(g)), n=s.n, strain=zero_strain(c["strain"]),
                                      strain_raw=c["strain"], **{k: c[k] for k in CURVE_FIELDS[2:]}))
        return out


@dataclass
class Settled:
    """Specimens side by side (one body, specimen g's particles at offsets[g]:offsets[g + 1])
    after the settle that lets the cut's freed surfaces come to rest, with the cure's result."""

    body: Body
    offsets: np.ndarray
    result: CureResult | None
    specimens: list

    def split(self) -> list[Body]:
        """Each specimen at its settled state (in the side-by-side frame: shifted along x)."""
        out = []
        for g, s in enumerate(self.specimens):
            one = self.body.take(np.arange(self.offsets[g], self.offsets[g + 1]))
            one.meta = dict(s.meta)
            out.append(one)
        return out


def settle(specimens: list[Body], relax: Cure | None = None, *, integrator: Integrator | None = None,
           device: str | None = "auto", precision: str = "float32", ticker: Ticker | None = None) -> Settled:
    """The specimens side by side, cured by ``relax`` (default: the cure's defaults, its
    background damping for the largest specimen's slowest mode)."""
    body, offsets = side_by_side(specimens)
    relax = resolve_damping(relax or Cure(), specimens)
    body, result = cure(body, relax, integrator=integrator, device=device, precision=precision,
                        ticker=ticker or Ticker())
    return Settled(body, offsets, result, list(specimens))


def compression_test(specimens: list[Body], spec: Test, *, integrator: Integrator | None = None,
                     device: str | None = "auto", precision: str = "float32", relax: Cure | None = None,
                     progress=None, ticker: Ticker | None = None, settle_ticker: Ticker | None = None,
                     settled: Settled | None = None) -> CompressionResult:
    """Uniaxial compression of all specimens side by side in one simulation, each between its
    own two rigid walls (bottom moving up, top moving down) to ``spec.strain``.

    quasi_static: the walls move at strain * c / (2 * 40) each, c the compression-wave speed,
    so the test lasts 40 wave transits of the specimen (the kinetic-to-work ratio reported
    shows how quasi-static it was), after the cut specimens settle to rest (``relax``, default
    the cure's defaults).  thesis: the thesis code's protocol, walls closing 6.7% in 5
    periods of the stiffest pair with damping 150 x critical, no settling.  ``settled``: the
    specimens already settled by ``settle`` (a quasi-static test uses them instead of its own
    settle; the thesis protocol, whose damping differs, ignores them).  ``spec.platen =
    "glued"``: no walls; the linear stage's platen layers move at the walls' speeds in every
    direction (``GluedPlatens``) and the stress is their reaction, so the curve's slope at
    small strain is the glued linear stiffness (docs/linear_response.md)."""
    integrator = integrator or Integrator()
    ticker = ticker or Ticker(progress)
    if spec.protocol == "thesis":
        specimens = [thesis_damping(s, THESIS_DAMPING_RATIO) for s in specimens]
        settled = None
    relax = _settle_spec(relax, spec, specimens)
    if relax is None:
        body, offsets = side_by_side(specimens)
        relax_result = None
    else:
        # the cut frees the specimens' surfaces: let them settle before the walls come in
        settled = settled or settle(specimens, relax, integrator=integrator, device=device, precision=precision,
                                    ticker=settle_ticker or ticker.for_stage(None))
        body, offsets, relax_result = settled.body, settled.offsets, settled.result
    frames = [SpecimenFrame.of(body.position[offsets[g]:offsets[g + 1]], s) for g, s in enumerate(specimens)]
    duration = loading_duration(spec, body, [F.y_top - F.y_bot for F in frames])
    walls = [w for F in frames for w in loading_walls(body, F.y_bot, F.y_top, spec.strain, duration)]
    platens = None
    if spec.platen == "glued":  # no walls: the layers move at the walls' speeds
        body, platens = GluedPlatens.glue(body, offsets, walls)
    groups = np.concatenate([np.full(s.n, g, dtype=np.int32) for g, s in enumerate(specimens)])
    sim = Simulation(body, walls=walls if platens is None else [], wall_groups=groups if platens is None else None,
                     device=device, precision=precision, steps_per_period=integrator.steps_per_period,
                     skin=integrator.skin, method=integrator.method)
    t_end = duration * sim.units.omega0  # non-dimensional
    steps = int(math.ceil(t_end / sim.dt))
    ticker.check_steps("test", steps, f"the {spec.protocol} test")
    every = max(1, steps // spec.samples)
    rec = CurveRecorder(specimens, offsets, frames, walls, sim.diagnostics().elastic, platens=platens)
    t0 = time.perf_counter()
    sampler = _sampler(sim, rec, LayerMeans(sim, rec.layer_sets(), [sim.units.D0] * 4 * len(frames)), t_end, ticker)
    files = ticker.stage_files("test", sim, lambda: {"recorder": rec.host_state(), "dt": sampler.state["dt"]})
    start, steps = _resumed(files, rec, sampler, steps)
    steps = sampled_run(sim, steps, every, sampler, advance=ticker.advance, tick=ticker.tick, last_step_alone=True,
                        start=start, observe=files and files.observe)
    result = compression_result(spec, sim, body, rec, steps, every, relax_result, duration, walls,
                                time.perf_counter() - t0)
    ticker.done_with(sim)  # (the breakdown's plain step rate: after the result is taken)
    return result


def _resumed(files, rec: CurveRecorder, sampler, total: int) -> tuple[int, int]:
    """(steps done, steps planned): the test's state at the run folder's checkpoint (the
    recorder's curves and sums, the sampler's dt, the simulation put back), or a fresh start."""
    host = files.resumed() if files is not None else None
    if files is not None:
        files.extras = lambda: {"stress": [c["stress"][-1] if c["stress"] else float("nan") for c in rec.curves]}
    if host is None:
        if files is not None:
            files.begin()
        return 0, total
    rec.load_host_state(host["stage"]["recorder"])
    sampler.state["dt"] = host["stage"]["dt"]
    return host["done"], host["total"]


def _settle_spec(relax: Cure | None, spec: Test, specimens: list[Body]) -> Cure | None:
    if relax is None and spec.settles:
        relax = Cure()
    return None if relax is None else resolve_damping(relax, specimens)


def resolve_damping(relax: Cure, specimens: list[Body]) -> Cure:
    if relax.background_damping == "auto":
        # the specimens sit side by side but move alone: the largest one's slowest mode counts
        relax = relax.model_copy(update={"background_damping": min(slowest_mode_damping(s) for s in specimens)})
    return relax


def _sampler(sim, rec: CurveRecorder, layers: LayerMeans, t_end: float, ticker: Ticker):
    """The test's on_sample: record the sample; where the engine shortened dt (the damping
    bound refreshed as the specimens densify) run to the same end time, not the same number
    of steps."""
    state = {"dt": sim.dt}

    def on_sample(d, done, total):
        if sim.dt != state["dt"]:
            state["dt"] = sim.dt
            total = done + max(0, int(math.ceil((t_end - sim.t) / sim.dt)))
            ticker.check_steps("test", total, "the test, with its step shortened,")
        rec.sample(d, layers.means(), sim)
        note(strain=float(np.mean([c["strain"][-1] for c in rec.curves])))  # for the log lines (grfsim.log)
        return total

    on_sample.state = state  # (a checkpoint's)
    return on_sample


def compression_result(spec: Test, sim, body: Body, rec: CurveRecorder, steps: int, every: int, relax_result,
                       duration: float, walls: list, seconds: float) -> CompressionResult:
    half = np.asarray(rec.ke_work[len(rec.ke_work) // 2:], dtype=float)
    el = np.asarray(rec.ke_elastic[len(rec.ke_elastic) // 2:], dtype=float)
    return CompressionResult(
        specimens=rec.specimen_curves(), protocol=spec.protocol, steps=steps, sample_every=every, relax=relax_result,
        seconds=seconds, duration=duration, wall_speed=[w.velocity[1] for w in walls[::2]],
        # quasi-static when the kinetic energy is a small part of the work the walls did
        # and of the elastic energy stored (second half of the test: the first has little work)
        kinetic_to_work_max=_nanmax(half), kinetic_to_work_final=float(rec.ke_work[-1]),
        kinetic_to_elastic_max=_nanmax(el), kinetic_to_elastic_final=float(rec.ke_elastic[-1]),
        units=units_for(body).as_dict(), dt=sim.dt / sim.units.omega0, dt_limited_by=sim.dt_limited_by,
        particle_steps_per_s=body.n * steps / seconds, platen=spec.platen)


def _width(s: Body) -> float:
    return float(np.max(s.position[:, 0] + s.radius) - np.min(s.position[:, 0] - s.radius))


def _nanmax(a: np.ndarray) -> float:
    return float(np.nanmax(a)) if a.size and np.isfinite(a).any() else float("nan")


def zero_strain(strain: np.ndarray) -> np.ndarray:
    """SPEC section 5: the specimens first expand as the cut releases residual stress; the
    strain is zeroed where it first turns positive after that expansion (samples before it
    come out negative and are left out of the isotropic deviation)."""
    e = np.asarray(strain, dtype=np.float64)
    i_min = int(np.argmin(e)) if e.size else 0
    pos = np.nonzero(e[i_min:] > 0)[0]
    if e.size == 0 or e[i_min] >= 0 or pos.size == 0:
        return e.copy()
    i0 = i_min + int(pos[0])
    return e - e[i0]


# ---- the test as a pipeline stage (grfsim.stages.STAGES) ------------------------------------------
def run_test(job) -> None:
    """The test of the cut specimens (from the linear stage's settle where it ran); with a
    linear stage, the dynamic secants beside the linear stiffness."""
    scene, res = job.scene, job.result
    res.test = compression_test(res.specimens, scene.test, ticker=job.ticker("test"),
                                settle_ticker=job.ticker("settle"), settled=res.settled, **job.kw)
    if res.linear is not None and res.linear.specimens:
        beside_dynamic(res.linear, res.test, scene.test.strain)


def write_test(f, res) -> None:
    """/test: the result's fields as attributes; /test/<angle>: each specimen's curves."""
    test = res.test
    tg = f.create_group("test")
    write_attrs(tg, {k: v for k, v in test.to_dict().items() if k not in ("specimens", "relax")})
    for c in test.specimens:
        one = tg.create_group(angle_key(c.angle))
        one.attrs["angle"] = float(c.angle)
        one.attrs["n"] = int(c.n)
        for k in CURVE_FIELDS:
            one.create_dataset(k, data=np.asarray(getattr(c, k), dtype=np.float64))


def read_test(f, name: str, out: dict) -> None:
    """/test back: each specimen's curves by angle key, as ``out['test'][key]``."""
    for k in f.get("test", {}):
        out["test"][k] = {d: f["test"][k][d][()] for d in f["test"][k]}


def test_steps(scene, inputs) -> dict:
    """The settle before a quasi-static test (a default cure's limit) and the test's loading
    at the engine's step (``inputs.test_steps``); unbounded without a stand-in body."""
    if scene.cut is None:
        return {}
    c, samples = Cure(), scene.test.samples
    out = {"settle": Steps(float(c.max_steps), "test.settle", samples=c.max_steps / c.check_every)} \
        if scene.test.settles else {}
    if not inputs.usable:
        return {**out, "test": Steps(math.inf, "fill", samples=samples)}
    total, inputs.dt = inputs.test_steps(scene, inputs.proxy)
    return {**out, "test": Steps(total, "test.wall_speed" if scene.test.wall_speed is not None
                                 else "integrator.steps_per_period", samples=samples)}


def test_line(res) -> str:
    t = res.test
    return (f"{t.protocol}, {t.steps} steps, kinetic/work <= {t.kinetic_to_work_max:.3g}, "
            f"kinetic/elastic <= {t.kinetic_to_elastic_max:.3g}")


def test_summary(res) -> dict:
    return {k: getattr(res.test, k) for k in ("protocol", "steps", "kinetic_to_work_max", "kinetic_to_elastic_max")}
