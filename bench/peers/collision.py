"""The reference problem both codes are measured on: two equal particles colliding head on
under a compression-only linear spring-dashpot, whose exact answer is the damped oscillator.

Along the line of centres the overlap delta = r_i + r_j - D obeys, while delta > 0,
    delta'' + 2 zeta omega delta' + omega^2 delta = 0,   delta(0) = 0, delta'(0) = v0,
omega = sqrt(k / m_eff), m_eff = m / 2, zeta = c / (2 sqrt(k m_eff)), k and c the pair's
constants (grfsim's k_c / 2 and c_c / 2; LAMMPS's k_n and eta_n0).  Underdamped, the
contact lasts pi / omega_d and the particles leave at the restitution
e = exp(-zeta pi / sqrt(1 - zeta^2)); at zeta >= 1 (the scene's critical damping) delta
stays positive and the contact never ends.  The particles start ``gap`` apart and approach
at v0; the run ends one undamped period 2 pi / omega after contact begins.

Contact begins and ends inside a step, and the law is discontinuous there in both codes
(the dashpot force jumps between 0 and c v): the error each jump leaves depends on where in
its step it falls (for a trapezoid-like integrator it is ~ c v dt (phase - 1/2), first
order in dt, zero on average over phases), so at one dt the error moves by a factor of ten
and more with the phases.  Each error is therefore the mean (and the largest) over
SAMPLES: contact onset at the phase's fraction of the second step, and the step stretched
by a few per cent (which moves the phase at which contact ends).  It is what a body's
contacts meet: they begin and end at random phases.
"""
from __future__ import annotations

import inspect
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from grfsim import BandedForce, Body, Simulation

import lammps_io


@dataclass(frozen=True)
class Pair:
    """Two equal particles: radius r, mass m, pair stiffness k and damping c (user units),
    approach speed v0 and initial surface gap."""

    r: float
    m: float
    k: float
    c: float
    v0: float
    gap: float

    @property
    def omega(self) -> float:
        return math.sqrt(self.k / (self.m / 2))

    @property
    def zeta(self) -> float:
        return self.c / (2.0 * math.sqrt(self.k * self.m / 2))

    @property
    def t_contact(self) -> float:
        return self.gap / self.v0

    @property
    def t_end(self) -> float:
        return self.t_contact + 2.0 * math.pi / self.omega

    def overlap(self, tau: np.ndarray) -> np.ndarray:
        """Exact overlap delta at time tau after contact began (free flight after it ends)."""
        w, z, u = self.omega, self.zeta, self.v0
        tau = np.asarray(tau, np.float64)
        if z < 1.0:
            wd = w * math.sqrt(1.0 - z * z)
            tc = math.pi / wd
            inside = u / wd * np.exp(-z * w * tau) * np.sin(wd * tau)
            exit_rate = -u * math.exp(-z * w * tc)  # d delta / d tau as the contact ends
            return np.where(tau <= tc, inside, exit_rate * (tau - tc))
        if z == 1.0:
            return u * tau * np.exp(-w * tau)
        s = w * math.sqrt(z * z - 1.0)
        s1, s2 = -z * w + s, -z * w - s
        return u / (s1 - s2) * (np.exp(s1 * tau) - np.exp(s2 * tau))

    def gap_at(self, t: np.ndarray) -> np.ndarray:
        """Exact surface gap D - 2r (negative: overlap) at time t."""
        t = np.asarray(t, np.float64)
        tau = t - self.t_contact
        return np.where(tau < 0, -self.v0 * tau, -self.overlap(np.maximum(tau, 0.0)))

    @property
    def delta_max(self) -> float:
        tau = np.linspace(0.0, 2.0 * math.pi / self.omega, 20001)
        return float(np.max(self.overlap(tau)))

    @property
    def restitution(self) -> float | None:
        z = self.zeta
        return math.exp(-math.pi * z / math.sqrt(1.0 - z * z)) if z < 1.0 else None

    @property
    def contact_duration(self) -> float | None:
        z = self.zeta
        return math.pi / (self.omega * math.sqrt(1.0 - z * z)) if z < 1.0 else None

    def start(self):
        """Initial positions (2, 2) and velocities (2, 2): centres on the x axis."""
        h = self.r + self.gap / 2
        return np.array([[-h, 0.0], [h, 0.0]]), np.array([[self.v0 / 2, 0.0], [-self.v0 / 2, 0.0]])


def samples(count: int = 8) -> list[tuple[float, float]]:
    """(onset phase, step stretch) pairs: phases evenly spaced in (0, 1), stretches in
    [0.95, 1.05) from the golden-ratio sequence (so onset and end phases decorrelate)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    return [((j + 0.5) / count, 0.95 + 0.1 * ((0.5 + j * g) % 1.0)) for j in range(count)]


def at_phase(p: Pair, spp: float, phase: float) -> Pair:
    """The pair started so that contact begins ``phase`` of the way through step 2 at
    ``spp`` steps per undamped period (dt = 2 pi / (spp omega): grfsim's step for it)."""
    dt = 2.0 * math.pi / (spp * p.omega)
    return Pair(r=p.r, m=p.m, k=p.k, c=p.c, v0=p.v0, gap=p.v0 * dt * (1.0 + phase))


def has_method() -> bool:
    """Whether this grfsim's Simulation takes ``method`` (velocity Verlet beside RK2)."""
    return "method" in inspect.signature(Simulation).parameters


def grfsim_sim(p: Pair, spp: float, precision: str, beta: float, method: str = "rk2", skin: float = 0.3):
    x, v = p.start()
    body = Body(position=x, velocity=v, radius=p.r, mass=p.m, k_c=2 * p.k, k_t=0.0, c_c=2 * p.c, c_t=0.0,
                beta=beta, attraction_ratio=1.0)
    kw = {"method": method} if method != "rk2" else {}
    return Simulation(body, force=BandedForce.bilinear(tension=False), device="cpu", precision=precision,
                      steps_per_period=spp, skin=skin, **kw)


def run_grfsim(p: Pair, spp: float, precision: str, beta: float, method: str = "rk2") -> dict:
    """Gap and relative velocity at every step of grfsim's run."""
    sim = grfsim_sim(p, spp, precision, beta, method)
    dt = sim.dt / sim.units.omega0
    steps = int(math.ceil(p.t_end / dt))
    gap, vrel = [p.gap], [-p.v0]
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step(1)
        x, v = sim.positions(), sim.velocities()
        gap.append(x[1, 0] - x[0, 0] - 2 * p.r)
        vrel.append(v[1, 0] - v[0, 0])
    return {"t": np.arange(steps + 1) * dt, "gap": np.array(gap), "vrel": np.array(vrel), "dt": dt,
            "steps": steps, "wall_s": time.perf_counter() - t0, "dt_limited_by": sim.dt_limited_by}


def run_lammps(p: Pair, dt: float, lmp: str, pair_style: str = "granular", keep: str | None = None) -> dict:
    """Gap and relative velocity at every step of LAMMPS's run (velocity Verlet)."""
    x, v = p.start()
    steps = int(math.ceil(p.t_end / dt))
    damp = p.c if pair_style == "granular" else p.c / (p.m / 2)  # gran/hooke: per effective mass
    with lammps_io.Workdir(keep) as wd:
        lammps_io.write_data(os.path.join(wd, "pair.data"), x, np.full(2, p.r), np.full(2, p.m), v,
                             margin=4 * p.r)
        script = lammps_io.input_script("pair.data", k_n=p.k, damp=damp, dt=dt, skin=0.3 * 2 * p.r, runs=[steps],
                                        pair=pair_style, dump="pair.dump")
        out = lammps_io.run(lmp, script, wd)
        st, frames = lammps_io.read_dump(os.path.join(wd, "pair.dump"))
    gap = frames[:, 1, 0] - frames[:, 0, 0] - 2 * p.r
    vrel = frames[:, 1, 2] - frames[:, 0, 2]
    return {"t": st * dt, "gap": gap, "vrel": vrel, "dt": dt, "steps": steps, "version": out["version"]}


def _crossings(t: np.ndarray, g: np.ndarray):
    """Times the gap goes below zero and back above it (linear between steps); None if not."""
    inside = np.nonzero(g < 0)[0]
    if inside.size == 0:
        return None, None
    i0, i1 = inside[0], inside[-1]
    t_in = t[i0 - 1] + (t[i0] - t[i0 - 1]) * g[i0 - 1] / (g[i0 - 1] - g[i0])
    if i1 + 1 >= len(g):
        return float(t_in), None
    t_out = t[i1] + (t[i1 + 1] - t[i1]) * (-g[i1]) / (g[i1 + 1] - g[i1])
    return float(t_in), float(t_out)


def errors(p: Pair, run: dict) -> dict:
    """A run's errors against the exact solution (see the module docstring)."""
    exact = p.gap_at(run["t"])
    out = {"trajectory": float(np.max(np.abs(run["gap"] - exact)) / p.delta_max)}
    if p.zeta < 1.0:
        t_in, t_out = _crossings(run["t"], run["gap"])
        e_num = run["vrel"][-1] / p.v0
        out["restitution"] = abs(e_num / p.restitution - 1.0)
        out["restitution_value"] = float(e_num)
        if t_out is not None:
            out["contact_time"] = abs((t_out - t_in) / p.contact_duration - 1.0)
            out["contact_time_value"] = t_out - t_in
    return out


def spp_at(curve: list[tuple[float, float]], target: float) -> dict:
    """Steps per period at which an error curve [(spp, error), ...] meets ``target``:
    log-log interpolation between the two measured points that bracket it; beyond the
    measured range, extrapolated from the nearest two points if they converge (local order
    >= 0.8), else None (e.g. a float32 rounding floor above the target)."""
    pts = sorted((s, e) for s, e in curve if e > 0)
    for (s0, e0), (s1, e1) in zip(pts, pts[1:]):
        if e0 >= target >= e1:
            q = math.log(e0 / target) / math.log(e0 / e1)
            return {"spp": s0 * (s1 / s0) ** q, "extrapolated": False}
    if len(pts) < 2:
        return {"spp": None, "extrapolated": False, "note": "fewer than two points"}
    below = pts[0][1] < target  # met already at the smallest spp measured: extrapolate down
    (s0, e0), (s1, e1) = pts[:2] if below else pts[-2:]
    order = math.log(e0 / e1) / math.log(s1 / s0)
    if order < 0.8:
        return {"spp": None, "extrapolated": False,
                "note": f"not bracketed, local order {order:.2f} at the {'start' if below else 'end'}"}
    return {"spp": s1 * (e1 / target) ** (1.0 / order), "extrapolated": True, "local_order": order}


def order_of(curve: list[tuple[float, float]]) -> float | None:
    """Measured convergence order: log-log slope over the points, excluding a rounding floor
    (points below 1e-9 or after the error stops falling)."""
    pts = sorted(curve)
    keep = [pts[0]]
    for s, e in pts[1:]:
        if e < keep[-1][1] * 0.9 and e > 1e-9:
            keep.append((s, e))
        else:
            break
    if len(keep) < 2:
        return None
    ls = np.log([s for s, _ in keep])
    le = np.log([e for _, e in keep])
    return float(-np.polyfit(ls, le, 1)[0])
