"""Several bodies in one simulation, each in its own time.

A small body's step on a GPU is bound by launches, not by arithmetic: the kernels of four
bodies of ~5,000 particles take about as long as one body's.  An ``Ensemble`` steps its
bodies together with one launch per kernel, while each body keeps what it would have alone:
its step (``choose_dt`` on that body), its clock and walls, its drag, its samples, and a
stop of its own (``hold``: its step set to 0, the body stands still to the bit while the
others go on).  The bodies may overlap in space: no pair is listed across two.

Each body is non-dimensional in its own units (its D0, m0, omega0: every value a kernel
reads is the one its solo run reads).  What is shared is the order in which a particle's
pair forces are summed (the cell order of all bodies together, rebuilt when any body needs
it) and the order of the diagnostics' sums: a body's trajectory matches its solo run to
that rounding, not to the bit (docs/design.md, "Bodies together", gives the measured
differences).
"""
from __future__ import annotations


import numpy as np
import warp as wp

from ..body import Body
from ..errors import InputError
from ..units import Units, units_for
from . import integrators, network, setup, timestep
from .diagnostics import Diagnostics, measure_rows, sample
from .guard import Guard
from .simulation import Simulation


def concat(bodies: list[Body]) -> Body:
    """One body holding ``bodies`` in order (positions as given; a material field one scalar
    for all stays one)."""
    base = bodies[0]

    def cat(name):
        vals = [getattr(b, name) for b in bodies]
        if all(np.ndim(v) == 0 and v == vals[0] for v in vals):
            return vals[0]
        return np.concatenate([np.broadcast_to(v, (b.n,)) for v, b in zip(vals, bodies)])

    ratios = {b.attraction_ratio for b in bodies}
    if len(ratios) > 1:
        raise InputError("bodies", "an ensemble's bodies need one attraction rule (the same attraction_ratio)")
    law = {(b.law, b.restitution, b.overlap) for b in bodies}
    if len(law) > 1:
        raise InputError("bodies", "the bodies need one contact law (the same law, restitution and overlap)")
    return Body(position=np.vstack([b.position for b in bodies]), velocity=np.vstack([b.velocity for b in bodies]),
                radius=np.concatenate([b.radius for b in bodies]), mass=cat("mass"), k_c=cat("k_c"), k_t=cat("k_t"),
                c_c=cat("c_c"), c_t=cat("c_t"), beta=cat("beta"), attraction_ratio=base.attraction_ratio,
                attraction_radius=None if base.attraction_radius is None else
                np.concatenate([b.attraction_radii() for b in bodies]),
                **{**base.law_fields(), "youngs_modulus": cat("youngs_modulus"), "poisson_ratio": cat("poisson_ratio")})


class Ensemble(Simulation):
    """``bodies`` advanced side by side, each as if alone (see the module's docstring).

    ``walls[b]``: body b's walls, ``wall_groups[b]``: its particles' wall groups (None: one
    group) as for a ``Simulation``; ``drags[b]``: its background drag rate (1/time, None for
    none).  Other parameters as ``Simulation``'s (RK2 or velocity Verlet).  Per body:
    ``offsets`` (its particles are offsets[b]:offsets[b + 1] of the whole), ``wall_slices``,
    ``body_dt`` (user time), ``body_steps``, ``times`` (user time), ``limited_by``."""

    def __init__(self, bodies: list[Body], *, walls: list | None = None, wall_groups: list | None = None,
                 drags: list | None = None, method: str = "rk2", **kw):
        if not bodies:
            raise InputError("bodies", "an ensemble needs at least one body")
        if integrators.get(method).device_step:
            runs = integrators.choices(n for n in integrators.names() if not integrators.get(n).device_step)
            raise InputError("integrator.method", f"an ensemble runs {runs} ({method}'s step is one for all its "
                                                  "particles, kept on the device)")
        nb = len(bodies)
        walls = list(walls) if walls is not None else [[] for _ in bodies]
        groups = list(wall_groups) if wall_groups is not None else [None] * nb
        drags = list(drags) if drags is not None else [None] * nb
        self.members, self.member_walls, self.member_drags = list(bodies), walls, drags
        self.offsets = np.cumsum([0] + [b.n for b in bodies])
        counts = np.cumsum([0] + [len(w) for w in walls])
        self.wall_slices = [slice(int(counts[b]), int(counts[b + 1])) for b in range(nb)]
        all_walls = [w for ws in walls for w in ws]
        all_groups = None
        if all_walls:
            all_groups = np.concatenate([(np.zeros(b.n, np.int32) if g is None else np.asarray(g, np.int32))
                                         + counts[k] // 2 for k, (b, g) in enumerate(zip(bodies, groups))])
        if any(b.cell is not None for b in bodies):
            raise InputError("bodies", "an ensemble's bodies are in free space (a periodic cell runs alone)")
        self.n_bodies = nb
        whole = concat(bodies)
        force = kw.get("force") or setup.default_force(whole)
        if any(not (x is None or isinstance(x, str)) for band in force.bands for x in (band.k, band.c)):
            raise InputError("force", "an ensemble's bands take their k and c from the material (each body's units)")
        drag = max([0.0] + [float(d) for d in drags if d is not None]) or None
        super().__init__(whole, walls=all_walls, wall_groups=all_groups, drag=drag, method=method, **kw)
        self.network_damping_rate = None  # the damping bound is each body's (rebuild)
        # each body's own stability guard, in its own units and step
        self.guards = [Guard(b, self.force, ub, w, self.steps_per_period, self.guard.energy_growth_tolerance)
                       for b, ub, w in zip(self.members, self.member_units, self.member_walls)]
        for g, d, gap in zip(self.guards, self.member_diagnostics(), self._min_gaps):
            g.start(d, gap)

    # ---- each body's step, alone -----------------------------------------------------------------
    def _choose_dt(self, body: Body, walls) -> timestep.StepChoice:
        """Each member's step as ``Simulation`` chooses it for that body alone; the whole's
        dt (for the skin rule and the guard) is the largest."""
        self.choices, self.member_units, self._pairs_bound = [], [], [None] * self.n_bodies
        defer = network.on_device(self)  # (each body's network bound then from the lists: _network_bound)
        for b, w, d in zip(self.members, self.member_walls, self.member_drags):
            ub = units_for(b, [x.stiffness for x in w], uses_tension="k_t" in self.force.fields)
            own_drag = 0.0 if d is None else float(d) / ub.omega0
            self.choices.append(timestep.choose_dt(b, self.force, ub, w, self.steps_per_period, own_drag,
                                                   defer_network=defer))
            self.member_units.append(ub)
        self._nd_dt = np.array([c.dt for c in self.choices])  # each in its own units, float64
        self.body_steps = np.zeros(self.n_bodies, dtype=np.int64)
        self._times = np.zeros(self.n_bodies)
        self.held = np.zeros(self.n_bodies, dtype=bool)
        return self._whole_choice(pending=any(c.network_pending for c in self.choices))

    def _whole_choice(self, pending: bool = False) -> timestep.StepChoice:
        big = max(range(self.n_bodies), key=lambda k: self._nd_dt[k])
        c = self.choices[big]
        return timestep.StepChoice(float(self._nd_dt[big]), c.limited_by, c.band_slope_ratio, None,
                                   network_pending=pending)

    def _network_bound(self, choice: timestep.StepChoice) -> timestep.StepChoice:
        """Each body's pending network bound from the shared lists (built), in its units."""
        for b, c in enumerate(self.choices):
            if c.network_pending:
                d = self.member_drags[b]
                own_drag = 0.0 if d is None else float(d) / self.member_units[b].omega0
                self.choices[b] = timestep.with_network(c, network.network_damping_rate(self, member=b) + own_drag)
                self._nd_dt[b] = self.choices[b].dt
        self._upload_dt()
        return self._whole_choice()

    def _member_of_particle(self) -> np.ndarray:
        return np.concatenate([np.full(b.n, k, np.int32) for k, b in enumerate(self.members)])

    def _particle_units(self) -> Units:
        """Each particle's body's units, (n,) arrays."""
        k = self._member_of_particle()

        def per(name):
            return np.array([getattr(u, name) for u in self.member_units])[k]
        return Units(D0=per("D0"), m0=per("m0"), omega0=per("omega0"))

    def _wall_units(self) -> list:
        return [u for u, w in zip(self.member_units, self.member_walls) for _ in w]

    def _attach_bodies(self) -> None:
        m, dev = self.state.mat, self.device
        m.body = wp.array(self._member_of_particle(), dtype=wp.int32, device=dev)
        self.state.has_bodies = True  # m.body travels with the cell sort
        m.body_dt = wp.array(self._nd_dt, dtype=wp.float64, device=dev)
        drag = [0.0 if d is None else float(d) / u.omega0 for d, u in zip(self.member_drags, self.member_units)]
        m.body_drag = wp.array(np.asarray(drag, dtype=self.state.np_dtype), dtype=self.k.scalar, device=dev)

    def _tick(self, dts: list) -> None:
        step = np.where(self.held, 0.0, self._nd_dt)
        for dt in dts:
            self.t += dt
            self._times += step  # each body's clock, the device's float64 additions
        self.body_steps += len(dts) * (~self.held)

    def hold(self, b: int) -> None:
        """Stop body b where it is: its step becomes 0 (its positions and velocities stay
        bitwise as they are, its clock and walls stop)."""
        self.held[b] = True
        self._upload_dt()

    def _upload_dt(self) -> None:
        wp.copy(self.state.mat.body_dt, wp.array(np.where(self.held, 0.0, self._nd_dt), dtype=wp.float64,
                                                 device=self.device))
        active = self._nd_dt[~self.held]
        # (the kernels read each body's step from the device: captured steps stay valid)
        self._dt = float(active.max()) if active.size else float(self._nd_dt.max())

    @property
    def body_dt(self) -> np.ndarray:
        """(n_bodies,) each body's step, user time."""
        return self._nd_dt / np.array([u.omega0 for u in self.member_units])

    @property
    def limited_by(self) -> list:
        """What set each body's step."""
        return [c.limited_by for c in self.choices]

    @property
    def times(self) -> np.ndarray:
        """(n_bodies,) each body's time, user units."""
        return self._times / np.array([u.omega0 for u in self.member_units])

    # ---- the damping bound, per body ---------------------------------------------------------------
    def _lists_built(self) -> None:
        """After a build: each damped body's damping bound taken again where its own listed
        pairs have grown by ``timestep.DAMPING_REFRESH_GROWTH`` (as its solo run does)."""
        super()._lists_built()
        pairs = self._member_pairs()
        for b, c in enumerate(self.choices):
            if c.network_damping_rate is None or self.held[b]:
                continue
            if self._pairs_bound[b] is None:
                self._pairs_bound[b] = timestep.DAMPING_REFRESH_GROWTH * pairs[b]
            elif pairs[b] > self._pairs_bound[b]:
                self._refresh(b)
                self._pairs_bound[b] = timestep.DAMPING_REFRESH_GROWTH * pairs[b]

    def _member_pairs(self) -> np.ndarray:
        counts = self.lists.struct.count.numpy()[: self.n]
        return np.bincount(self.state.mat.body.numpy(), weights=counts, minlength=self.n_bodies)

    def _refresh(self, b: int) -> None:
        ub, c = self.member_units[b], self.choices[b]
        d = self.member_drags[b]
        own_drag = 0.0 if d is None else float(d) / ub.omega0
        if network.on_device(self):  # (from the lists just built: no positions read back)
            dt, rate, shortened = timestep.shortened_for(network.network_damping_rate(self, member=b) + own_drag,
                                                         c.dt, c.network_damping_rate)
        else:
            dt, rate, shortened = timestep.refreshed_damping(self.member_bodies()[b], self.force, ub,
                                                             self.member_walls[b], own_drag, c.dt,
                                                             c.network_damping_rate)
        self.choices[b] = timestep.StepChoice(dt, "damping" if shortened else c.limited_by, c.band_slope_ratio, rate)
        self.damping_refreshes += 1
        if shortened:
            self._nd_dt[b] = dt
            self._upload_dt()

    # ---- each body's samples and state -------------------------------------------------------------
    def diagnostics(self) -> Diagnostics:
        """The whole's diagnostics, in the user's units: energies, momenta and contacts summed
        over the bodies, the largest speed, every wall's mean force; the time of body 0."""
        ds = self.member_diagnostics()
        return Diagnostics(step=self.step_count, time=ds[0].time, kinetic=sum(d.kinetic for d in ds),
                           elastic=sum(d.elastic for d in ds),
                           momentum=np.sum([d.momentum for d in ds], axis=0).tolist(),
                           max_speed=max(d.max_speed for d in ds), contacts=sum(d.contacts for d in ds),
                           wall_forces=[f for d in ds for f in d.wall_forces], rebuilds=self.lists.builds)

    def check(self, d: Diagnostics) -> None:
        """(The whole is checked body by body: ``check_members``.)"""

    def check_members(self, ds: list[Diagnostics], which=None) -> None:
        """Each moving body's guard (of ``which``, default all) on its sample ``ds``
        (raises InstabilityError or CollapseError)."""
        for b, d in zip(range(self.n_bodies) if which is None else which, ds):
            if not self.held[b]:
                def positions(b=b):
                    return self.member_positions()[b]
                self.guards[b].check(d, self._min_gaps[b], self.choices[b].dt, positions)

    def member_diagnostics(self, which=None) -> list[Diagnostics]:
        """A Diagnostics for each body of ``which`` (default all): its energies, speeds,
        contacts, time, steps and its walls' mean forces since their last sample (which
        starts their next), user units."""
        rows, self._min_gaps = measure_rows(self.state, self.lists, self.wall_set, self.clock, self.n_bodies)
        self._min_gap = min(self._min_gaps)
        return [sample(rows[b], self.member_units[b], self.dim, self._times[b], int(self.body_steps[b]),
                       self.wall_set.mean_forces(self.wall_slices[b]), self.lists.builds)
                for b in (range(self.n_bodies) if which is None else which)]

    def reset_member_walls(self, b: int) -> None:
        self.wall_set.reset(self.wall_slices[b])

    def member_positions(self) -> list[np.ndarray]:
        x = self.positions()
        return [x[self.offsets[b]:self.offsets[b + 1]] for b in range(self.n_bodies)]

    def member_bodies(self) -> list[Body]:
        """Each body at its state now."""
        x, v = self.positions(), self.velocities()
        return [b.with_state(x[self.offsets[k]:self.offsets[k + 1]], v[self.offsets[k]:self.offsets[k + 1]])
                for k, b in enumerate(self.members)]

    def member_forces(self, elastic: bool = False) -> list[np.ndarray]:
        f = self.forces(elastic)
        return [f[self.offsets[b]:self.offsets[b + 1]] for b in range(self.n_bodies)]
