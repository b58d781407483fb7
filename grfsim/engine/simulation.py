"""The engine's facade: a ``Simulation`` holds a device, a state, the banded force as
generated kernels, walls, a neighbour list with its skin, an integrator (RK2, velocity
Verlet or FIRE) and the stability guard."""
from __future__ import annotations

import math
import time

import numpy as np
import warp as wp

from ..bands import BandedForce
from ..body import Body
from ..device import resolve_device
from ..errors import InputError
from ..integrity import Integrity
from ..kernels import engine_kernels
from ..kernels import fire as fire_kernels
from ..kernels.components import bond_pieces
from ..units import units_for
from . import network, readback, setup, timestep
from .diagnostics import Diagnostics, bytes_per_particle, measure
from .guard import Guard
from .integrators import FireParameters, Start
from .neighbors import NeighborList
from .sampling import sampled_run
from .state import State
from .walls import Wall, WallSet


# each pair's band chain evaluated once a force evaluation (kernels/pair_once.py): the same
# forces bit for bit as the full lists' two-sided sums, chosen per device by measurement
# (bench/RESULTS.md): 1.3-1.5x the particle-steps on the CPU, 0.75x on an H100 at 1.6e7
# particles (there the pair buffer's ~130 bytes per particle cost more than the arithmetic
# they save)
PAIR_ONCE = {"cpu": True, "cuda": False}
# ... except a small simulation on a GPU, under this many particles: its two-sided sums are a
# chain of band chains a thread with the GPU mostly idle, where each pair once spreads a
# particle's pairs over several threads (neighbors.pair_lanes_for).  H100, fb5ce89, one call:
# the thesis experiment together (simulations of 1.9e4-2.4e4 particles, 8 lanes) 12.1 s warm
# with two-sided sums, 9.9 s with each pair once (the tests' plain rate 3.4e8 -> 5.6e8
# particle-steps/s); scale 10 (its tests 2.4e5 particles, 1 lane) 54.0 s against 65.4 s;
# bench/step.py, RK2 step only: 1.1e4 particles 1.17x (4 lanes), 5.3e4 0.90x, 2.1e5 0.85x.
PAIR_ONCE_CUDA_BELOW = 40_000
# steps replayed from captured graphs where a simulation does not say: None, on CUDA only;
# True everywhere (Warp records CPU graphs too: the tests run whole jobs through them)
GRAPHS: bool | None = None
# ... except where every band edge is sharp (beta D0 at least this, the Hookean limit): the
# erf of nearly every pair is then cut to +-1, a pair costs a few multiplies, and evaluating
# it from both sides beats the buffer (bench/step.py --scene hookean, CPU, 2D, 10,000
# particles: the two-sided sums 1.10-1.11x each pair once at beta D0 = 1e5 and 1.23-1.27x at
# 1e7; each pair once 1.03-1.11x at 50 and 1e3, where a body at rest holds its contacts
# within the erf's width of the edge; bench/RESULTS.md)
SHARP_EDGES_BETA_D0 = 1e5
# Warp module options of the engine's kernels where a Simulation does not say (benchmarks:
# e.g. {"fast_math": True}, bench/accuracy.py --precision float32_fast)
KERNEL_OPTIONS: dict | None = None


def pair_once_default(device: str, beta_d0_min: float | None = None, erf_tails: str | None = None,
                      n: int | None = None) -> bool:
    """Whether a Simulation on ``device`` evaluates each pair once when not told
    (``beta_d0_min``: the body's least band sharpness, per D0; ``erf_tails``: as given to
    the Simulation, the sharp edges' erf cut unless 'none' or 'zero'; ``n``: its particles)."""
    if str(device).startswith("cuda"):
        return PAIR_ONCE["cuda"] or (n is not None and n < PAIR_ONCE_CUDA_BELOW)
    sharp = beta_d0_min is not None and beta_d0_min >= SHARP_EDGES_BETA_D0 and erf_tails in (None, "all")
    return PAIR_ONCE["cpu"] and not sharp


class Simulation:
    """Advance a body under the banded force (SPEC sections 1-3, 9).

    ``step(n)`` runs, step after step: the integrator's force evaluations and updates (RK2:
    two stages; velocity Verlet: a drift and a kick; with each pair once, a pair pass before
    each evaluation) and the device clock; then, when the
    skin rule's look is due, the motion since the last build; once a particle has moved half
    the skin the state is re-sorted by cell and the lists rebuilt, and a damped body whose
    lists have grown by ``timestep.DAMPING_REFRESH_GROWTH`` has its damping bound taken
    again (which may shorten dt).  ``run(steps, sample_every)`` adds, every sample, the
    diagnostics and the guard's check.  Results come back in the user's units and the
    body's particle order.

    Parameters: ``force`` (default: banded bilinear, with the tensile band when the body has
    one, damping when any damping constant is non-zero); ``walls`` and ``wall_groups``
    (particle i meets walls 2 g_i and 2 g_i + 1: specimens side by side); ``device`` ('auto',
    'cpu', 'cuda:N'); ``precision`` ('float32' | 'float64'); ``steps_per_period`` (dt_bar =
    2 pi / steps_per_period, before the bounds of ``timestep.choose_dt``); ``skin`` (the
    lists' buffer, in D0); ``drag`` (a background drag rate on absolute velocity, 1/time);
    ``graphs`` (replay steps from captured graphs; default on for CUDA); ``one_pass`` (lists
    in one grid query where the last counts allow; default on); ``erf_tails`` (which band
    edges skip erf where it rounds to +-1: 'all', 'zero' (the edge at D = 0) or 'none';
    default 'all' on the CPU, 'none' on CUDA, where a branch per edge diverges between
    threads and the cut measured no faster); ``kernel_options`` (Warp module options for
    the engine's kernels, e.g. ``{"fast_math": True}``: tuning; default ``KERNEL_OPTIONS``);
    ``method`` (a registered integrator, ``grfsim.engine.integrators``: 'rk2', the default
    and the thesis's; 'velocity_verlet'; 'fire', the minimiser); ``pair_once`` (each pair
    evaluated once a force evaluation into a pair buffer; default by device, ``PAIR_ONCE``:
    on the CPU, on CUDA only under ``PAIR_ONCE_CUDA_BELOW`` particles, nor where every band
    edge is sharp, ``SHARP_EDGES_BETA_D0``; False: from both sides of the full lists);
    ``fire`` (FIRE's rules, ``FireParameters``: Bitzek et al.'s by default).
    """

    def __init__(self, body: Body, *, force: BandedForce | None = None, walls: list[Wall] = (),
                 device: str | None = "auto", precision: str = "float32", steps_per_period: float = 50,
                 skin: float = 0.3, energy_growth_tolerance: float = 0.5, wall_groups: np.ndarray | None = None,
                 drag: float | None = None, graphs: bool | None = None, one_pass: bool | None = None,
                 erf_tails: str | None = None, kernel_options: dict | None = None, method: str = "rk2",
                 pair_once: bool | None = None, fire: FireParameters | None = None):
        setup.validate(precision, steps_per_period, skin, erf_tails, method)
        setup.check_walls(walls, body.dim)
        self.body, self.dim, self.precision = body, body.dim, precision
        self.steps_per_period, self.skin = float(steps_per_period), float(skin)
        self.device = resolve_device(device)
        if kernel_options is None:
            kernel_options = KERNEL_OPTIONS
        self.erf_tails, self.kernel_options = erf_tails, tuple(sorted((kernel_options or {}).items()))
        self.wall_groups = setup.wall_groups(wall_groups, body.n, len(walls))
        self.force = force or setup.default_force(body)
        self.units = u = units_for(body, [w.stiffness for w in walls], uses_tension="k_t" in self.force.fields)
        self.drag = 0.0 if drag is None else float(drag) / u.omega0
        t0 = time.perf_counter()
        choice = self._choose_dt(body, walls)
        step_choice = time.perf_counter() - t0
        self.method = method
        if pair_once is None:
            pair_once = pair_once_default(self.device, body.least_beta(), erf_tails, body.n)
        pu = self._particle_units()
        self.spec = setup.kernel_spec(body, self.force, pu, self.precision, walls, self.wall_groups is not None,
                                      self.drag > 0, erf_tails, self.kernel_options, self.device, method,
                                      bool(pair_once), bodies=self.n_bodies > 1)
        self.k = engine_kernels(self.spec)
        self.state = State(body, pu, self.k, self.device, precision, self.drag, self.wall_groups)
        self._attach_bodies()
        self.n = body.n
        self.walls = list(walls)
        self.wall_set = WallSet(self.walls, self.dim, self._wall_units(), self.k, self.device, self.state.np_dtype)
        self.lists = NeighborList(self.state, body, self.force, pu, self.skin, one_pass=True if one_pass is None
                                  else one_pass)
        # on a GPU, runs of steps between neighbour checks replay captured CUDA graphs (Warp
        # also records CPU graphs: the tests use that)
        t0 = time.perf_counter()
        if choice.network_pending:  # the dashpot network's bound from the lists (network.applies)
            self.lists.build(self.state, 0)
            choice = self._network_bound(choice)
        self.dt_limited_by, self.band_slope_ratio = choice.limited_by, choice.band_slope_ratio
        self.network_damping_rate, self.damping_refreshes, self._refresh_pairs = choice.network_damping_rate, 0, None
        integrator = self.spec.integrator
        omega = self._network_frequency() if integrator.needs_omega_max else 0.0
        # seconds of set-up work on the host: the step rule's bounds (with FIRE's stability bound)
        self.setup_seconds = {"step_choice": step_choice + time.perf_counter() - t0}
        if graphs is None:
            graphs = self.device.startswith("cuda") if GRAPHS is None else GRAPHS
        self.integrator = integrator.stepper(self.k, self.device, graphs, Start(choice.dt, omega, fire))
        self.state.sort_accelerations = self.integrator.keeps_acceleration
        self.wall_set.stages = self.integrator.stages  # (how a flush averages a step's evaluations)
        self._dt = choice.dt
        self.step_count, self.t = 0, 0.0  # t: non-dimensional, the host's copy of the device clock
        self.clock = wp.zeros(self.n_bodies, dtype=wp.float64, device=self.device)
        self.guard = Guard(body, self.force, u, self.walls, self.steps_per_period, energy_growth_tolerance)
        self._zero_v = self._partial = None  # elastic_residual's buffers
        self.skin_checks, self.rebuild_seconds = 0, 0.0  # the stepping loop's own work (loop_counts)
        if self.lists.builds == 0:
            self.rebuild()
        else:  # (the network's bound built them at these positions, on a GPU: not again)
            self._lists_built()
        self.integrator.prime(self.state, self.lists, self.wall_set.struct, self.clock)
        self.wall_set.reset()  # (priming evaluated the walls' force)
        d = self.diagnostics()
        self.guard.start(d, self._min_gap)

    n_bodies = 1  # an Ensemble's (engine/ensemble.py): its bodies, each in its own time

    def _choose_dt(self, body: Body, walls) -> timestep.StepChoice:
        """(the network's bound, where due, left for the lists where ``network.applies``)"""
        return timestep.choose_dt(body, self.force, self.units, walls, self.steps_per_period, self.drag,
                                  defer_network=network.applies(self))

    def _network_bound(self, choice: timestep.StepChoice) -> timestep.StepChoice:
        """``choice`` with the dashpot network's bound taken from the lists (built)."""
        return timestep.with_network(choice, network.network_damping_rate(self) + self.drag)

    def _attach_bodies(self) -> None:
        """(An Ensemble's bodies on the device.)"""

    def _particle_units(self):
        return self.units  # (an Ensemble's: each particle its body's)

    def _wall_units(self):
        return self.units

    def _tick(self, dts: list) -> None:
        for dt in dts:
            self.t += dt  # the device clock's additions, on the host (FIRE's: read at samples)

    # ---- the step -----------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        """The step, non-dimensional (user time: dt / units.omega0).  Setting it drops the
        captured graphs."""
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        self._dt = float(value)
        self.integrator.invalidate()

    def step(self, n_steps: int = 1) -> None:
        """Advance ``n_steps`` steps."""
        remaining = int(n_steps)
        while remaining > 0:
            # steps up to and including the next look at the motion run back to back
            m = min(remaining, self.lists.steps_to_check + 1)
            self._tick(self.integrator.advance(m, self.state, self.lists, self.wall_set.struct, self.clock,
                                               self._dt))
            self.step_count += m
            remaining -= m
            self.lists.steps_to_check -= m - 1
            self._skin_rule()  # after the step: a1 then holds this step's accelerations
        self.wall_set.accumulate(n_steps)

    def _skin_rule(self) -> None:
        if not self.lists.due():
            return
        self.skin_checks += 1
        disp, vmax, amax, device_dt = self.lists.motion(self.state)
        if not all(map(math.isfinite, (disp, vmax, amax))):
            self.guard.unstable("positions or velocities became non-finite", self.step_count, self._dt)
        if disp > 0.5 * self.skin:
            self.rebuild()
            disp = 0.0
        self.lists.schedule(disp, vmax, amax, *self.integrator.look_ahead(self._dt, device_dt))

    def rebuild(self) -> None:
        """Re-sort the state by cell and rebuild the lists now; bound the damping again if
        the lists have grown."""
        t0 = time.perf_counter()
        self.lists.build(self.state, self.step_count)
        if self.lists.reallocated:
            self.integrator.invalidate()  # captured steps point at the old lists
        # (its seconds end at the build's last read, of the lists' sizes and flags: what it
        # queues after that, the half lists' fill and the copy of the positions, is not
        # waited for, and lands in the steps' seconds)
        self.rebuild_seconds += time.perf_counter() - t0
        self._lists_built()

    def _lists_built(self) -> None:
        """After a build: the damping bound taken again where the listed pairs have grown."""
        if self.network_damping_rate is None:
            return
        pairs = self.n_pairs_listed
        if self._refresh_pairs is None:  # (the first build: FIRE's bound may have built the lists before)
            self._refresh_pairs = timestep.DAMPING_REFRESH_GROWTH * pairs
        elif pairs > self._refresh_pairs:
            if network.applies(self):  # (from the lists just built: no positions read back)
                dt, self.network_damping_rate, shortened = timestep.shortened_for(
                    network.network_damping_rate(self) + self.drag, self._dt, self.network_damping_rate)
            else:
                dt, self.network_damping_rate, shortened = timestep.refreshed_damping(
                    self.to_body(), self.force, self.units, self.walls, self.drag, self._dt,
                    self.network_damping_rate)
            self.damping_refreshes += 1
            self._refresh_pairs = timestep.DAMPING_REFRESH_GROWTH * pairs
            if shortened:
                self.dt, self.dt_limited_by = dt, "damping"

    def _network_frequency(self) -> float:
        """FIRE's stability bound's frequency: from the lists on the device where
        ``network.applies`` (the lists built for it first), else by the host's pair search."""
        if network.applies(self):
            if self.lists.builds == 0:
                self.lists.build(self.state, 0)
            return network.network_frequency(self)
        return timestep.network_frequency(self.body, self.units, self.force)

    def loop_counts(self) -> dict:
        """The stepping loop's own work so far: lists built (``rebuilds``) and their seconds,
        looks at the motion (``skin_checks``: each reads three maxima back) and CUDA graphs
        captured (``graph_captures``) and the host's seconds capturing them."""
        return {"rebuilds": self.lists.builds, "rebuild_seconds": self.rebuild_seconds,
                "skin_checks": self.skin_checks, "graph_captures": self.integrator.captures,
                "capture_seconds": self.integrator.capture_seconds}

    def run(self, steps: int, sample_every: int | None = None, progress=None, callback=None) -> list[Diagnostics]:
        """Run ``steps`` steps, sampling diagnostics every ``sample_every`` steps (checked by
        the guard). ``progress(done, total)`` and ``callback(diag)`` are optional."""
        if steps < 0:
            raise InputError("steps", f"must be >= 0, got {steps}")
        out = []

        def on_sample(d, done, total):
            out.append(d)
            if callback:
                callback(d)
            return total

        sampled_run(self, int(steps), int(sample_every or max(1, steps // 20)), on_sample, tick=progress)
        return out

    # ---- samples, the guard and results ---------------------------------------------------------
    def diagnostics(self) -> Diagnostics:
        if self.integrator.device_clock:
            self.t = float(readback.read(self, "_host_clock", self.clock)[0])
        d, self._min_gap = measure(self.state, self.lists, self.wall_set, self.clock, self.t, self.step_count)
        return d

    def check(self, d: Diagnostics) -> None:
        """The stability guard on sample ``d`` (raises InstabilityError or CollapseError)."""
        self.guard.check(d, self._min_gap, self._dt, self.unwrapped_positions)

    def reset_wall_forces(self) -> None:
        """Forget the wall forces summed so far: the next diagnostics() averages only the
        steps taken after this call."""
        self.wall_set.reset()

    def positions(self) -> np.ndarray:
        """(n, dim) positions in the user's length unit, the body's particle order."""
        return self.state.positions()

    def velocities(self) -> np.ndarray:
        return self.state.velocities()

    def unwrapped_positions(self) -> np.ndarray:
        """(n, dim) positions with the periodic cell's crossings undone (continuous in time:
        displacements are differences of these); ``positions()`` keeps them in the cell."""
        return self.state.unwrapped_positions()

    def forces(self, elastic: bool = False) -> np.ndarray:
        """(n, dim) total force on each particle at the current state (pairs, walls and the
        drag; ``elastic``: at zero velocity, so without dashpots or drag), in the user's force
        unit and the body's particle order."""
        a = self._accelerations(elastic)
        u = self.state.units
        return self.state.unsort(a, u.D0 * u.omega0**2) * self.body.masses()[:, None]

    def _accelerations(self, elastic: bool) -> wp.array:
        """The accelerations now (on the device, sorted order; ``elastic``: at zero velocity)."""
        if elastic and self._zero_v is None:
            self._zero_v = wp.zeros_like(self.state.v)
        saved = wp.clone(self.wall_set.struct.force)  # the evaluation adds to the walls' force sums: keep them
        a = self.integrator.accelerations(self.state, self.lists, self.wall_set.struct, self.clock,
                                          V=self._zero_v if elastic else None)
        wp.copy(self.wall_set.struct.force, saved)
        return a

    def elastic_residual(self) -> float:
        """The largest |F_i| of the elastic forces at the current positions (the pairs and
        walls at zero velocity: no dashpot, no drag), non-dimensional (m0 D0 omega0^2): how
        far the body is from force balance, whatever its velocities.  One force evaluation
        and a block reduction on the device; the host reads one value a block."""
        a = self._accelerations(elastic=True)
        nb = fire_kernels.blocks(self.n, self.device)
        if self._partial is None:
            self._partial = wp.zeros(nb, dtype=wp.float64, device=self.device)
        tb = fire_kernels.block_size(self.device)
        wp.launch(self.k.force_partials, (nb, tb), inputs=[a, self.state.mat, self.n, tb, self._partial],
                  block_dim=tb, device=self.device)
        return math.sqrt(float(np.max(self._partial.numpy()))) if self.n else 0.0

    def bonded_pairs(self, slack: float = 1.0 + 1e-9) -> tuple[np.ndarray, np.ndarray]:
        """The pairs (i < j, the body's particle order) with D < slack (R_i + R_j), R the
        attraction radii: the bond graph ``grfsim.integrity`` counts the pieces of, found
        in the lists on the device (the host reads one flag a list entry).  The lists hold
        every pair within reach (the attraction range, the band's tail and the skin)."""
        owner = self._bond_flags(slack).numpy()
        keep = owner > 0
        ids = self.state.ids.numpy()
        i, j = ids[owner[keep] - 1], ids[self.lists.struct.nbr.numpy()[keep]]
        return np.minimum(i, j), np.maximum(i, j)

    def integrity(self, slack: float = 1.0 + 1e-9) -> Integrity:
        """``grfsim.integrity.integrity`` of the body as it stands, its bond graph's pieces
        counted on the device (``kernels.components``): the host reads one flag a round
        of the labelling and three counts, nothing over the particles or the bonds."""
        pieces, largest, isolated = bond_pieces(self._bond_flags(slack), self.lists.struct.nbr, self.n, self.device)
        return Integrity(components=pieces, largest_fraction=largest / self.n if self.n else 0.0,
                         isolated_particles=isolated)

    def _bond_flags(self, slack: float) -> wp.array:
        """``bond_flags`` over the lists: i + 1 (sorted order) at each entry (i, j > i) that
        is a bond, else 0."""
        lists, dev = self.lists.struct, self.device
        flags = wp.zeros(lists.nbr.shape[0], dtype=wp.int32, device=dev)  # (room no list uses stays 0)
        wp.launch(self.k.bond_flags, self.n, inputs=[self.state.x, lists, self.state.mat, self.k.scalar(slack), flags],
                  device=dev)
        return flags

    def to_body(self) -> Body:
        return self.body.with_state(self.positions(), self.velocities())

    @property
    def time(self) -> float:
        return self.t / self.units.omega0

    @property
    def effective_steps_per_period(self) -> float:
        return 2.0 * math.pi / self._dt

    @property
    def n_pairs_listed(self) -> int:
        return self.lists.pairs_listed()

    @property
    def rebuilds(self) -> int:
        return self.lists.builds

    @property
    def graphs(self) -> bool:
        return self.integrator.graphs

    @graphs.setter
    def graphs(self, on: bool) -> None:
        self.integrator.graphs = bool(on)

    def bytes_per_particle(self) -> float:
        return bytes_per_particle(self.state, self.lists)
