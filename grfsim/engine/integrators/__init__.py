"""The time integrators, one ``Method`` per method registered by name (registry.py): RK2
(Heun, the default: rk2.py), velocity Verlet (verlet.py) and FIRE (velocity Verlet with
FIRE's mixing, a minimiser: fire.py).  Each holds its kernels (for full lists and for each
pair once) and its host stepper (``Stepper``: the replay of recorded steps or captured
graphs, stepper.py).  A new method is one module here and its line below."""
from . import fire, rk2, verlet
from .fire import Fire, FireParameters
from .registry import METHODS, Method, Start, choices, get, names, register
from .rk2 import RK2
from .stepper import Stepper
from .verlet import Kick, VelocityVerlet

RK2_METHOD = register(rk2.METHOD)
VELOCITY_VERLET = register(verlet.METHOD)
FIRE = register(fire.METHOD)

__all__ = ["FIRE", "METHODS", "RK2", "RK2_METHOD", "VELOCITY_VERLET", "Fire", "FireParameters", "Kick", "Method",
           "Start", "Stepper", "VelocityVerlet", "choices", "get", "names", "register"]
