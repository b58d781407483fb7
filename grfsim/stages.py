"""The pipeline's stages, each a function from plain data to plain data:
scene spec -> fill -> body -> cure -> cut -> specimens -> test -> curves -> isotropy report."""
from __future__ import annotations

import math

import numpy as np

from .body import Body
from .errors import InputError
from .fill import Fill, close_pack, grf, make_body
from .regions import make_region
from .scene import Cure, Cut, Integrator, Scene, Test


def fill(scene: Scene, device: str | None = None, progress=None) -> tuple[Fill, Body]:
    """Run the scene's fill (GRF or close pack) and derive the body's properties."""
    spec = scene.fill
    if spec.method == "body":
        raise ValueError("fill.method 'body' has no fill to run: load the body instead")
    region = make_region(spec.region.model_dump())
    if spec.method == "grf":
        f = grf(region, spec.r1, spec.alpha, spec.o_max, spec.max_rejections, scene.seed,
                rejection_count=spec.rejection_count, sampling=spec.sampling,
                device=device or scene.device, progress=progress)
    else:
        f = close_pack(region, radius=spec.radius, count=spec.count)
    m = scene.material
    body = make_body(f, density=m.density, k_c=m.k_c, k_t=m.k_t, c_c=m.c_c, c_t=m.c_t, beta=m.beta,
                     attraction_ratio=m.attraction_ratio, stiffness_law=m.stiffness_law,
                     r_ref=getattr(spec, "r1", None))
    return f, body


# ---- cure -----------------------------------------------------------------------------------------
def cure(body: Body, spec: Cure, *, integrator: Integrator | None = None, device: str | None = "auto",
         precision: str = "float32", progress=None) -> tuple[Body, dict]:
    """Integrate with no external force until the kinetic energy per particle and the
    largest speed are under their tolerances (non-dimensional: m0 (D0 omega0)^2 and D0 omega0),
    or the step limit.  ``accelerator='background'`` adds a drag -gamma v on absolute velocity,
    gamma = 2 zeta_b omega0: it damps the slow, long-wavelength modes that pair damping barely
    touches, and vanishes at rest, so the equilibrium is the same."""
    import time

    from .simulation import Simulation
    from .units import units_for

    integrator = integrator or Integrator()
    u = units_for(body)
    zeta = slowest_mode_damping(body) if spec.background_damping == "auto" else float(spec.background_damping)
    drag = 2.0 * zeta * u.omega0 if spec.accelerator == "background" else None
    sim = Simulation(body, device=device, precision=precision, steps_per_period=integrator.steps_per_period,
                     skin=integrator.skin, drag=drag)
    u = sim.units
    t0 = time.perf_counter()
    history = []
    reason = "step_limit"
    done = 0
    d = sim.diagnostics()
    while True:
        ke = d.kinetic / body.n / (u.m0 * u.velocity**2)
        vmax = d.max_speed / u.velocity
        history.append({"step": done, "kinetic_per_particle": ke, "max_speed": vmax, "elastic": d.elastic})
        # a body at rest but out of balance is not cured: judge only after it has moved
        if done > 0 and ke < spec.ke_tolerance and vmax < spec.speed_tolerance:
            reason = "tolerance"
            break
        # float32 rounding leaves a floor of speed noise: at rest to the precision available when
        # the energy has met its tolerance and the speed has stopped falling within 10x of its own
        if (done > 0 and ke < spec.ke_tolerance and vmax < 10 * spec.speed_tolerance and len(history) > 5
                and min(h["max_speed"] for h in history[-6:-1]) <= vmax * 1.05):
            reason = "rounding_floor"
            break
        if done >= spec.max_steps:
            break
        n = min(spec.check_every, spec.max_steps - done)
        sim.step(n)
        done += n
        d = sim.diagnostics()
        sim.check(d)
        if progress:
            progress(done, spec.max_steps)
    out = sim.to_body()
    # a body whose residual energy blew it apart is not a cured body (the thesis warns of
    # this at high O_max): say so, with the pieces, instead of returning it silently
    from .isotropy import integrity

    whole_before, whole_after = integrity(body), integrity(out)
    fragmented = whole_after["largest_fraction"] < 0.99 * whole_before["largest_fraction"] or \
        whole_after["components"] > whole_before["components"] + max(1, body.n // 1000)
    result = {"cured": reason in ("tolerance", "rounding_floor") and not fragmented, "reason": reason,
              "fragmented": bool(fragmented), "integrity_before": whole_before, "integrity": whole_after,
              "warning": (f"the body came apart while curing: {whole_after['components']} pieces (was "
                          f"{whole_before['components']}), the largest holds {whole_after['largest_fraction']:.1%} "
                          f"of the particles, {whole_after['isolated_particles']} on their own. Its residual energy "
                          "(overlaps from the fill) exceeded what its bonds hold: lower fill.o_max, or raise the "
                          "damping (material.c_c / cure.background_damping)") if fragmented else None,
              "steps": done,
              "periods": done * sim.dt / (2 * math.pi), "kinetic_per_particle": history[-1]["kinetic_per_particle"],
              "max_speed": history[-1]["max_speed"], "seconds": time.perf_counter() - t0,
              "accelerator": spec.accelerator,
              "background_damping": zeta if spec.accelerator == "background" else None,
              "dt": sim.dt / u.omega0, "dt_limited_by": sim.dt_limited_by,
              "units": u.as_dict(), "history": history}
    return out, result


# ---- cut ------------------------------------------------------------------------------------------
def cut(body: Body, spec: Cut) -> list[Body]:
    """Specimens: rotate the body by each angle about its (mass) centroid and keep the
    particles whose centres lie in a width x height rectangle (3D: x depth box) centred there.
    Specimen coordinates are the rotated ones, centred at the origin (load along y)."""
    m = body.masses()
    c = (body.position * m[:, None]).sum(axis=0) / m.sum()
    p = body.position - c
    hw, hh = spec.width / 2, spec.height / 2
    reach = 4.0 * float(np.max(body.radius))  # the corner check's: a centre within two diameters
    # every angle's box and corner checks lie inside this circle about the centroid: the
    # rows outside it are left out once, not at every angle
    lim = math.hypot(hw, hh) + 2.0 * reach
    near = np.nonzero(p[:, 0] ** 2 + p[:, 1] ** 2 <= lim * lim)[0]
    pn = p[near]
    out = []
    for ang in spec.angles:
        th = math.radians(ang)
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        # a cheap elementwise rotation picks the rows that can matter (in the box, or near a
        # corner, with a margin far above rounding); only those are rotated exactly (1e8-
        # particle bodies: the full rotation and corner distances took most of the cut)
        ax = np.abs(rot[0, 0] * pn[:, 0] + rot[0, 1] * pn[:, 1])
        ay = np.abs(rot[1, 0] * pn[:, 0] + rot[1, 1] * pn[:, 1])
        tol = 1e-9 * (1.0 + hw + hh + reach)
        box = (ax <= hw + tol) & (ay <= hh + tol)
        corner = (np.abs(ax - hw) <= reach + tol) & (np.abs(ay - hh) <= reach + tol)
        del ax, ay
        rows = near[box | corner]
        q = p[rows].copy()
        q[:, :2] = p[rows, :2] @ rot.T
        keep = (np.abs(q[:, 0]) <= hw) & (np.abs(q[:, 1]) <= hh)
        if body.dim == 3:
            depth = spec.depth if spec.depth is not None else spec.width
            keep &= np.abs(q[:, 2]) <= depth / 2
        _check_fits(q, reach, spec, ang, p)
        idx = rows[keep]
        if idx.size < 2:
            raise InputError("cut.width", f"the {ang} degree specimen holds {int(idx.size)} particles: "
                                          "cut.width and cut.height must fit inside the body")
        v = body.velocity[idx].copy()
        v[:, :2] = body.velocity[idx, :2] @ rot.T
        sel = np.zeros(body.n, dtype=bool)
        sel[idx] = True
        out.append(subset(body, sel, q[keep], v, {"angle": float(ang), "source_index": idx}))
    return out


def _check_fits(q: np.ndarray, reach: float, spec: Cut, ang: float, p: np.ndarray) -> None:
    """A specimen is a full rectangle only if the body covers its corners: each corner needs
    a particle centre within two largest diameters (``q``: at least every rotated centre that
    near; ``p``: the body's centred positions, for the message)."""
    hw, hh = spec.width / 2, spec.height / 2
    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        d = np.hypot(q[:, 0] - sx * hw, q[:, 1] - sy * hh)
        if d.size == 0 or float(d.min()) > reach:
            extent = np.ptp(p[:, :2], axis=0)
            raise InputError("cut.width", f"the {ang:g} degree specimen's corner ({sx * hw:g}, {sy * hh:g}) lies "
                                          f"outside the body (it spans about {extent[0]:.4g} x {extent[1]:.4g}): "
                                          "make cut.width and cut.height smaller")


def subset(body: Body, keep: np.ndarray, position: np.ndarray, velocity: np.ndarray, meta: dict) -> Body:
    def pick(v):
        return v if np.ndim(v) == 0 else np.asarray(v)[keep]

    return Body(position=position, velocity=velocity, radius=body.radius[keep], mass=pick(body.mass),
                k_c=pick(body.k_c), k_t=pick(body.k_t), c_c=pick(body.c_c), c_t=pick(body.c_t),
                beta=pick(body.beta), attraction_ratio=body.attraction_ratio,
                attraction_radius=None if body.attraction_radius is None else body.attraction_radius[keep],
                meta=meta)


# ---- compression test -------------------------------------------------------------------------------
def wave_speed(body: Body) -> float:
    """A compression wave's speed, ~ spacing * sqrt(k_pair / m) (user units)."""
    k = float(np.mean(body.k_c)) / 2.0
    m = float(np.mean(body.masses()))
    return 2.0 * float(np.mean(body.radius)) * math.sqrt(k / m)


def slowest_mode_damping(body: Body) -> float:
    """The background damping ratio (in omega0) that about critically damps the body's
    slowest elastic mode: zeta = (pi / 2) c / (L omega0), c the compression-wave speed, L the
    body's longest side.  A drag gamma damps a mode of frequency omega at rate gamma / 2
    while omega > gamma / 2, but only at omega^2 / gamma once overdamped: a drag fit for small
    bodies overdamps a large body's slow modes, and its cure then takes ~L^2 steps instead
    of ~L.  A free rod's slowest mode is pi c / L; a disk's, bending and shearing, lies
    lower: the factor pi / 2 is where bench/cure.py found the fewest steps to cure at 1x
    and 4x the thesis's body (bench/RESULTS.md), and the 1 / L is the theory's."""
    from .units import units_for

    extent = float(np.max(np.ptp(body.position, axis=0))) + 2.0 * float(np.max(body.radius))
    return 0.5 * math.pi * wave_speed(body) / (extent * units_for(body).omega0)


def _thesis_damping(body: Body, ratio: float) -> Body:
    """The thesis code's heavy damping: c = 2 ratio sqrt(k m_mid) (a pair damping ratio ~ ratio)."""
    mid = body.n // 2
    m = float(body.masses()[mid])
    cc = 2 * ratio * math.sqrt(float(np.atleast_1d(body.k_c)[mid if np.ndim(body.k_c) else 0]) * m)
    ct = 2 * ratio * math.sqrt(float(np.atleast_1d(body.k_t)[mid if np.ndim(body.k_t) else 0]) * m)
    from dataclasses import replace
    return replace(body, c_c=cc, c_t=ct, meta=dict(body.meta))


QUASI_STATIC_TRANSITS = 40  # the test lasts this many compression-wave transits of the specimen
THESIS_DAMPING_RATIO = 150.0  # the thesis code's damping (several hundred at cure), halved at test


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
    base = specimens[0]

    def cat(name):
        vals = [getattr(s, name) for s in specimens]
        if all(np.ndim(v) == 0 and v == vals[0] for v in vals):
            return vals[0]
        return np.concatenate([np.broadcast_to(v, (s.n,)) for v, s in zip(vals, specimens)])

    body = Body(position=np.vstack(parts), velocity=np.vstack([s.velocity for s in specimens]),
                radius=np.concatenate([s.radius for s in specimens]), mass=cat("mass"), k_c=cat("k_c"),
                k_t=cat("k_t"), c_c=cat("c_c"), c_t=cat("c_t"), beta=cat("beta"),
                attraction_ratio=base.attraction_ratio,
                attraction_radius=None if base.attraction_radius is None else
                np.concatenate([s.attraction_radii() for s in specimens]))
    return body, np.cumsum([0] + [s.n for s in specimens])


def loading_duration(spec: Test, body: Body, heights) -> float:
    """How long the walls take to reach ``spec.strain`` (user time units): from the wall
    speed if given; the thesis code's 6.7% in 5 periods; or 40 compression-wave transits of
    the mean specimen height (quasi-static)."""
    from .units import units_for

    u0 = units_for(body)
    if spec.wall_speed is not None:
        return spec.strain * float(np.mean(heights)) / (2.0 * spec.wall_speed * u0.velocity)
    if spec.protocol == "thesis":
        return (spec.strain / (2 * 10.0 / 300.0)) * 5 * 2 * math.pi / u0.omega0
    return QUASI_STATIC_TRANSITS * float(np.mean(heights)) / wave_speed(body)


def loading_walls(body: Body, y_bot: float, y_top: float, strain: float, duration: float) -> list:
    """The two rigid walls of one specimen (bottom moving up, top down) that close by
    ``strain`` of its height y_top - y_bot in ``duration``, damped with the body's largest c_c."""
    from .simulation import Wall

    vw = strain * (y_top - y_bot) / (2.0 * duration)  # the specimen reaches the target strain at the end
    up = np.eye(body.dim)[1]
    c_wall = float(np.max(body.c_c))
    return [Wall(point=up * y_bot, normal=up, velocity=up * vw, damping=c_wall),
            Wall(point=up * y_top, normal=-up, velocity=-up * vw, damping=c_wall)]


def compression_test(specimens: list[Body], spec: Test, *, integrator: Integrator | None = None,
                     device: str | None = "auto", precision: str = "float32", relax: Cure | None = None,
                     progress=None) -> dict:
    """Uniaxial compression of all specimens side by side in one simulation, each between its
    own two rigid walls (bottom moving up, top moving down) to ``spec.strain``.

    quasi_static: the walls move at strain * c / (2 * 40) each, c the compression-wave speed,
    so the test lasts 40 wave transits of the specimen (the kinetic-to-work ratio reported
    shows how quasi-static it was).  thesis: the thesis code's protocol, walls closing 6.7%
    in 5 periods of the stiffest pair with damping 150 x critical.
    Returns per-specimen curves (20%-particle strain, wall strain, stress, lateral strain,
    Poisson's ratio) and run statistics."""
    import time

    from .simulation import Simulation
    from .units import units_for

    integrator = integrator or Integrator()
    if spec.protocol == "thesis":
        specimens = [_thesis_damping(s, THESIS_DAMPING_RATIO) for s in specimens]
    body, offsets = side_by_side(specimens)
    relax_result = None
    if relax is None and spec.settles:
        relax = Cure()
    if relax is not None and relax.background_damping == "auto":
        # the specimens sit side by side but move alone: the largest one's slowest mode counts
        relax = relax.model_copy(update={"background_damping": min(slowest_mode_damping(s) for s in specimens)})
    if relax is not None:
        # the cut frees the specimens' surfaces: let them settle before the walls come in
        body, relax_result = cure(body, relax, integrator=integrator, device=device, precision=precision)
    heights, info, walls = [], [], []
    for g, s in enumerate(specimens):
        p = body.position[offsets[g]:offsets[g + 1]]
        r = s.radius
        y_bot, y_top = float(np.min(p[:, 1] - r)), float(np.max(p[:, 1] + r))
        heights.append(y_top - y_bot)
        q = max(1, int(round(0.2 * s.n)))
        order_y, order_x = np.argsort(p[:, 1]), np.argsort(p[:, 0])
        I = {"bottom": order_y[:q], "top": order_y[-q:], "left": order_x[:q], "right": order_x[-q:],
             "y_bot": y_bot, "y_top": y_top}
        I["ref"] = (p[I["top"], 1].mean() - p[I["bottom"], 1].mean(), p[I["right"], 0].mean() - p[I["left"], 0].mean())
        info.append(I)
    groups = np.concatenate([np.full(s.n, g, dtype=np.int32) for g, s in enumerate(specimens)])
    duration = loading_duration(spec, body, heights)
    for g in range(len(specimens)):
        walls += loading_walls(body, info[g]["y_bot"], info[g]["y_top"], spec.strain, duration)
    sim = Simulation(body, walls=walls, wall_groups=groups, device=device, precision=precision,
                     steps_per_period=integrator.steps_per_period, skin=integrator.skin)
    t_end = duration * sim.units.omega0  # non-dimensional
    steps = int(math.ceil(t_end / sim.dt))
    dt_now = sim.dt
    every = max(1, steps // spec.samples)
    area = [(_width(s) if body.dim == 2 else _width(s) * _depth(s)) for s in specimens]
    curves = [{k: [] for k in ("strain", "strain_wall", "stress", "lateral_strain", "poisson_ratio", "time")}
              for _ in specimens]
    work, ke_ratio, ke_el = 0.0, [], []
    elastic0 = sim.diagnostics().elastic
    t0 = time.perf_counter()
    done, last_t = 0, 0.0
    while done < steps:
        n = min(every, steps - done)
        # the stress is the wall force of the sample's last step, paired with that step's strain
        # (an average over the whole interval would lag the strain by half a sample)
        if n > 1:
            sim.step(n - 1)
        sim.reset_wall_forces()
        sim.step(1)
        done += n
        if sim.dt != dt_now:
            # the step was shortened (the damping bound, refreshed as the specimens densify):
            # run to the same end time, not the same number of steps
            dt_now = sim.dt
            steps = done + max(0, int(math.ceil((t_end - sim.t) / sim.dt)))
        d = sim.diagnostics()
        sim.check(d)
        x = sim.positions()
        wf = np.asarray(d.wall_forces)
        dt_s = d.time - last_t
        last_t = d.time
        for g, s in enumerate(specimens):
            xs = x[offsets[g]:offsets[g + 1]]
            I = info[g]
            ytop, ybot = xs[I["top"], 1].mean(), xs[I["bottom"], 1].mean()
            xl, xr = xs[I["left"], 0].mean(), xs[I["right"], 0].mean()
            eps = 1.0 - (ytop - ybot) / I["ref"][0]
            lat = (xr - xl - I["ref"][1]) / (I["ref"][1] if I["ref"][1] > 0 else _width(s))
            closure = 2.0 * walls[2 * g].velocity[1] * d.time
            fb, ft = wf[2 * g][1], wf[2 * g + 1][1]  # force ON the walls: bottom pushed down (<0), top up (>0)
            stress = 0.5 * (ft - fb) / area[g]
            c = curves[g]
            c["strain"].append(eps)
            c["strain_wall"].append(closure / heights[g])
            c["stress"].append(stress)
            c["lateral_strain"].append(lat)
            c["poisson_ratio"].append(lat / eps if eps > 0 else float("nan"))
            c["time"].append(d.time)
            work += (-fb * walls[2 * g].velocity[1] + ft * walls[2 * g].velocity[1]) * dt_s
        ke_ratio.append(d.kinetic / work if work > 0 else float("nan"))
        # the elastic energy is a potential (bonds hold negative energy): take what the test stored
        stored = d.elastic - elastic0
        ke_el.append(d.kinetic / stored if stored > 0 else float("nan"))
        if progress:
            progress(done, steps)
    seconds = time.perf_counter() - t0
    half = np.asarray(ke_ratio[len(ke_ratio) // 2:], dtype=float)
    el = np.asarray(ke_el[len(ke_el) // 2:], dtype=float)
    out = []
    for g, s in enumerate(specimens):
        c = {k: np.asarray(v) for k, v in curves[g].items()}
        c["strain_raw"] = c["strain"]
        c["strain"] = zero_strain(c["strain_raw"])
        c["angle"] = s.meta.get("angle", float(g))
        c["n"] = s.n
        out.append(c)
    return {"specimens": out, "protocol": spec.protocol, "steps": steps, "sample_every": every, "relax": relax_result,
            "seconds": seconds, "duration": duration, "wall_speed": [w.velocity[1] for w in walls[::2]],
            # quasi-static when the kinetic energy is a small part of the work the walls did
            # and of the elastic energy stored (second half of the test: the first has little work)
            "kinetic_to_work_max": _nanmax(half), "kinetic_to_work_final": float(ke_ratio[-1]),
            "kinetic_to_elastic_max": _nanmax(el), "kinetic_to_elastic_final": float(ke_el[-1]),
            "units": units_for(body).as_dict(),
            "dt": sim.dt / sim.units.omega0, "dt_limited_by": sim.dt_limited_by,
            "particle_steps_per_s": body.n * steps / seconds}


def _width(s: Body) -> float:
    return float(np.max(s.position[:, 0] + s.radius) - np.min(s.position[:, 0] - s.radius))


def _depth(s: Body) -> float:
    return float(np.max(s.position[:, 2] + s.radius) - np.min(s.position[:, 2] - s.radius))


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
