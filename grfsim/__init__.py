"""grfsim: graduated random fill bodies and the Boscovich banded force for DEM, on Warp."""
from .bands import Band, BandedForce, Edge
from .body import Body
from .errors import GrfsimError, InputError, InstabilityError
from .simulation import Diagnostics, Simulation, Wall, resolve_device
from .units import Units, units_for

__version__ = "0.1.0"
__all__ = ["Band", "BandedForce", "Body", "Diagnostics", "Edge", "GrfsimError", "InputError", "InstabilityError",
           "Simulation", "Units", "Wall", "resolve_device", "units_for", "__version__"]
