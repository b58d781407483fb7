"""grfsim: graduated random fill bodies and the Boscovich banded force for DEM, on Warp.

    scene = grfsim.Scene.from_file("examples/tiny.toml")
    result = grfsim.run(scene, device="cpu")   # fill -> cure -> cut -> [linear] -> test -> isotropy
    result.isotropic_deviation                 # {"0": ..., "45": ..., ...} in percent

Each stage is also a function on plain data: ``fill(scene)``, ``cure(body, spec)``,
``cut(body, spec)``, ``test(specimens, spec)`` (``grfsim.stages``); the linear response:
``linear_response(body)``, ``specimen_stiffness(specimen)`` (``grfsim.linear``)."""
from .version import __version__  # noqa: E402

from .bands import Band, BandedForce, Edge  # noqa: E402
from .body import Body  # noqa: E402
from .errors import CollapseError, GrfsimError, InputError, InstabilityError  # noqa: E402
from .device import resolve_device  # noqa: E402
from .engine import Diagnostics, Simulation, Wall  # noqa: E402
from .units import Units, units_for  # noqa: E402
from .scene import Scene  # noqa: E402
from .pipeline import Result, run  # noqa: E402
from .stages import cure, cut  # noqa: E402
from .stages import compression_test as test  # noqa: E402
from .stages import fill  # noqa: E402  (the stage; the module stays importable as grfsim.fill)
from .linear import linear_isotropic_deviation, linear_response, specimen_stiffness  # noqa: E402

__all__ = ["Band", "BandedForce", "Body", "CollapseError", "Diagnostics", "Edge", "GrfsimError", "InputError", "InstabilityError",
           "Result", "Scene", "Simulation", "Units", "Wall", "cure", "cut", "fill", "resolve_device", "run", "test",
           "units_for", "linear_isotropic_deviation", "linear_response", "specimen_stiffness", "__version__"]
