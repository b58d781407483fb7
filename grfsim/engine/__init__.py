"""The engine: a ``Simulation`` composed of a ``State`` (state.py), a ``NeighborList``
(neighbors.py), an integrator (integrators/: RK2, velocity Verlet, FIRE, registered by
name), the step rule (timestep.py), walls (walls.py), diagnostics (diagnostics.py) and the
stability guard (guard.py).  Its kernels live in ``grfsim.kernels``."""
from .diagnostics import Diagnostics
from .guard import gyration_radius
from .simulation import Simulation
from .integrators import FireParameters
from .timestep import band_slope_bound, band_slope_ratio, choose_dt, network_damping_rate, network_frequency
from .walls import Wall

__all__ = ["Diagnostics", "FireParameters", "Simulation", "Wall", "band_slope_bound", "band_slope_ratio",
           "choose_dt", "gyration_radius", "network_damping_rate", "network_frequency"]
