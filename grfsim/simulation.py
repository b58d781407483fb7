"""The engine's public names, also importable from here (the engine is ``grfsim.engine``)."""
from .device import init_warp, resolve_device
from .engine import Diagnostics, Simulation, Wall, band_slope_bound, band_slope_ratio, network_damping_rate
from .engine.guard import gyration_radius as _gyration_radius

__all__ = ["Diagnostics", "Simulation", "Wall", "band_slope_bound", "band_slope_ratio", "init_warp",
           "network_damping_rate", "resolve_device"]
