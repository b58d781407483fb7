"""The stability guard: it stops a run that has gone numerically unstable
(``InstabilityError``) or whose body collapses under its own attraction (``CollapseError``),
saying at which step, the likely cause and what to change (docs/accuracy.md)."""
from __future__ import annotations

import math

import numpy as np

from ..errors import CollapseError, InstabilityError

# the guard calls a body collapsing when particles overlap by more than COLLAPSE_OVERLAP of
# r_i + r_j (a cured thesis body: 0.38; k_t = 0.45 k_c: 0.52) and it has shrunk to
# COLLAPSE_RG of its radius of gyration (thesis body: 0.965; k_t = 0.45 k_c: 0.89; a
# compression test to a few % strain changes it by well under 1%); see Guard.collapse
COLLAPSE_OVERLAP = 0.6
COLLAPSE_RG = 0.75
NO_PAIRS = 1e299  # min_gap above this: no pair was listed


def gyration_radius(x) -> float:
    """Radius of gyration of points (n, dim), unweighted."""
    x = np.asarray(x, np.float64)
    return float(np.sqrt(np.mean(np.sum((x - x.mean(axis=0)) ** 2, axis=1))))


class Guard:
    """Watches a simulation's diagnostics.  ``start`` records the first sample; ``check``
    each later one: a collapsing body, non-finite values, a particle jumping more than half a
    diameter in a step, or energy grown beyond the walls' work by more than
    ``energy_growth_tolerance`` of its scale.  Energies are non-dimensional inside."""

    def __init__(self, body, force, units, walls, steps_per_period: float, energy_growth_tolerance: float = 0.5):
        self.body, self.force, self.units, self.walls = body, force, units, walls
        self.steps_per_period = steps_per_period
        self.energy_growth_tolerance = energy_growth_tolerance
        self.wall_work = 0.0
        self._wall_velocity = None
        self.min_gap = NO_PAIRS

    def start(self, d, min_gap: float) -> None:
        self.min_gap = min_gap
        self.start_overlap = 1.0 - min_gap if min_gap < NO_PAIRS else 0.0
        self.start_rg = gyration_radius(self.body.position)
        self.E_ref = d.total / self.units.energy
        self.E_scale = (abs(d.kinetic) + abs(d.elastic)) / self.units.energy
        self.last = d

    def check(self, d, min_gap: float, dt: float, positions) -> None:
        """``positions()``: the body's positions now (a host copy, read only when deep
        overlaps make a collapse likely)."""
        u = self.units
        self.min_gap = min_gap
        collapse = self.collapse(d, dt, positions, blew_up=False)
        if collapse is not None:
            raise collapse
        if not all(math.isfinite(v) for v in (d.kinetic, d.elastic, d.max_speed)):
            self.unstable("energy or speed became non-finite", d.step, dt, d, positions)
        if d.max_speed / u.velocity * dt > 0.5:
            self.unstable(f"a particle moved {d.max_speed / u.velocity * dt:.2f} D0 in one step", d.step, dt, d,
                          positions)
        E = d.total / u.energy
        if self.walls:
            # work done by the walls on the particles since the last sample: -F_on_wall . v_wall dt
            dt_s = (d.step - self.last.step) * dt
            if self._wall_velocity is None:  # (non-dimensional, one row a wall)
                self._wall_velocity = np.array([w.velocity for w in self.walls]) / u.velocity
            n = min(len(d.wall_forces), len(self.walls))
            if n:
                f = np.asarray(d.wall_forces[:n], dtype=np.float64) / u.force
                self.wall_work += -float(np.sum(f * self._wall_velocity[:n])) * dt_s
        # energy may only fall (damping) or grow by the walls' work; allow a fraction of its scale
        expected = self.E_ref + self.wall_work
        scale = max(abs(expected), self.E_scale, self.body.n * 1e-6)
        if E > expected + self.energy_growth_tolerance * scale:
            self.unstable(f"energy grew from {self.E_ref * u.energy:.4g} to {d.total:.4g} "
                          f"with no external work to explain it", d.step, dt)
        self.last = d

    def unstable(self, what: str, step: int, dt: float, d=None, positions=None):
        """Raise: a collapse if the body is collapsing, else an instability with its likely causes."""
        collapse = self.collapse(d, dt, positions, blew_up=True) if d is not None else None
        if collapse is not None:
            raise collapse
        cause, advice = self.likely_causes(dt)
        raise InstabilityError(step, f"{what} (likely cause: {cause})", advice)

    def likely_causes(self, dt: float) -> tuple[str, str]:
        causes, advice = [], []
        if self.steps_per_period < 20:
            causes.append(f"steps per period ({self.steps_per_period:g}) too low for the stiffest pair")
            advice.append("raise integrator.steps_per_period (50 is the default)")
        edge = self._attraction_edge_steps(dt)
        if edge < 12:
            beta_d0 = float(np.max(np.asarray(self.body.beta, np.float64)))
            causes.append(f"the band is too sharp for the step (beta*D0 = {beta_d0:g}: the tensile band's "
                          f"edge is resolved by only {edge:.1f} steps per period)")
            advice.append("lower material.beta or raise integrator.steps_per_period")
        if self.start_overlap > 0.5:
            causes.append(f"overlapping particles at start (largest overlap {self.start_overlap:.0%} of r_i + r_j)")
            advice.append("start from a body with smaller overlaps (lower fill.o_max) or add damping")
        if not causes:
            causes.append("steps per period too low for the stiffest pair, or a band too sharp for the step")
            advice.append("raise integrator.steps_per_period or lower material.beta")
        return "; ".join(causes), "Change: " + "; ".join(advice) + "."

    def _attraction_edge_steps(self, dt: float) -> float:
        """Steps per period of the tensile band's edge at R_i + R_j, which turns k_t (R - r)
        into 0 over ~1/beta: an extra (negative) stiffness of about
        k_t (lam - 1)(r_i + r_j) beta / sqrt(pi)."""
        if not ("k_t" in self.force.fields and self.body.has_tension):
            return math.inf
        u, b = self.units, self.body
        beta = float(np.max(np.asarray(b.beta, np.float64))) / 2.0
        lam = float(np.max(b.attraction_radii() / b.radius))
        rs = 2 * float(np.max(b.radius)) / u.D0
        k_t = float(np.max(np.asarray(b.k_t, np.float64) / u.stiffness)) / 2.0
        k_edge = k_t * (lam - 1.0) * rs * beta / math.sqrt(math.pi)
        return 2 * math.pi / (math.sqrt(2 * k_edge) * dt) if k_edge > 0 else math.inf

    def collapse(self, d, dt: float, positions, blew_up: bool) -> CollapseError | None:
        """A body whose attraction outweighs its repulsion shrinks, pairs overlapping ever
        deeper: to a dense state no DEM material has, or until particles pass through each
        other and the step fails at any size.  Call it a collapse when particles overlap by
        more than COLLAPSE_OVERLAP of r_i + r_j (beyond the start's) and the body's radius of
        gyration has shrunk to COLLAPSE_RG of the start's, or to 0.9 with particles passing
        through each other (overlap > 0.9), or when the step already failed (``blew_up``)
        with the energy fallen since the start (a step too large makes energy; a collapse
        releases it)."""
        if self.min_gap >= NO_PAIRS:
            return None
        overlap = 1.0 - self.min_gap
        if overlap <= max(COLLAPSE_OVERLAP, self.start_overlap + 0.1):
            return None
        rg = gyration_radius(positions()) / self.start_rg  # host copy: rare, only this deep
        fell = math.isfinite(d.total) and d.total / self.units.energy < self.E_ref + self.wall_work
        if not (rg < COLLAPSE_RG or (rg < 0.9 and overlap > 0.9) or (blew_up and fell)):
            return None
        what = (f"the body is collapsing: it shrank to {rg:.0%} of its radius of gyration, particles overlapping "
                f"by up to {overlap:.0%} of r_i + r_j ({self.start_overlap:.0%} at the start), so the model holds "
                f"no sound equilibrium here and a smaller step does not help")
        causes, advice = self._collapse_causes()
        if causes:
            what += " (likely cause: " + "; ".join(causes) + ")"
        return CollapseError(d.step, what, "Change: " + ("; ".join(advice) or "lower the load") + ".")

    def _collapse_causes(self) -> tuple[list, list]:
        causes, advice = [], []
        b = self.body
        tension = "k_t" in self.force.fields and b.has_tension
        q = float(np.max(np.asarray(b.k_t) / np.asarray(b.k_c))) if tension else 0.0
        if q > 0.34:  # above the thesis's k_c / 3
            causes.append(f"the tensile band (k_t / k_c up to {q:.3g}) outweighs the repulsion")
            advice.append("lower material.k_t (the thesis's k_c / 3 holds; k_c / 2 collapses a GRF body, see "
                          "docs/accuracy.md) or material.attraction_ratio")
        k = np.asarray(b.k_c, np.float64)
        if k.size > 1 and float(k.max()) > 1e3 * float(k.min()):
            causes.append(f"a stiffness ratio of {float(k.max() / k.min()):.3g} between particles (pairs take the "
                          f"series stiffness, so stiff particles attract strongly but soft ones barely resist)")
            advice.append("narrow the stiffness range between particles")
        beta_d0 = b.least_beta()
        if beta_d0 < 20:
            causes.append(f"smooth band edges (beta D0 = {beta_d0:.3g}: the bands' tails attract well beyond contact)")
            advice.append("raise material.beta (50 / D0 is the default)")
        return causes, advice
