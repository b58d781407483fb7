"""The engine: a ``Simulation`` composed of a ``State`` (state.py), a ``NeighborList``
(neighbors.py), an integrator (integrate.py: RK2, velocity Verlet, FIRE), the step rule (timestep.py), walls (walls.py),
diagnostics (diagnostics.py) and the stability guard (guard.py).  Its kernels live in
``grfsim.kernels``."""
from .diagnostics import Diagnostics
from .guard import gyration_radius
from .simulation import Simulation
from .integrate import METHODS, FireParameters
from .timestep import band_slope_bound, band_slope_ratio, choose_dt, network_damping_rate, network_frequency
from .walls import Wall

__all__ = ["METHODS", "Diagnostics", "FireParameters", "Simulation", "Wall", "band_slope_bound", "band_slope_ratio",
           "choose_dt", "gyration_radius", "network_damping_rate", "network_frequency"]
