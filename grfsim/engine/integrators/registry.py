"""The integrators by name: one ``Method`` per method, holding its kernels and its stepper.

``kernels/engine.py`` asks a spec's method for its kernels (``spec.integrator.kernels``),
the ``Simulation`` for its stepper (``method.stepper``); the scene, the ensemble and the
cure ask the registry for names and traits.  Nothing else branches on a method's name."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ...errors import InputError

METHODS: dict = {}  # name -> Method, in the order registered


@dataclass(frozen=True, eq=False, repr=False)
class Method:
    """One integrator.

    ``kernels(spec, parts, kernel) -> dict``: its step kernels by name (``EngineKernels.steps``),
    for full lists or, where ``spec.pair_once``, beside the pair pass and the gathers that
    every method shares (``parts``: ``kernels.engine.StepParts``); ``stepper``: the host side,
    built as ``stepper(k, device, graphs, start)`` (``Start``).  Traits: ``device_step`` (its
    step lives on the device, ``m.body_dt[0]``: the kernels read it there, and an ensemble,
    whose bodies each keep their own step, cannot run it); ``minimiser`` (it goes to force
    balance on the undamped forces instead of following the dynamics: named by
    ``cure.method``, not ``integrator.method``); ``needs_omega_max`` (its constructor takes
    the network's highest frequency, for a step above the dynamic one)."""

    name: str
    kernels: Callable
    stepper: Callable
    device_step: bool = False
    minimiser: bool = False
    needs_omega_max: bool = False

    def __repr__(self) -> str:
        # a KernelSpec's repr names its Warp module (kernels/engine.module_name): the method
        # prints as its name, so a spec's module is named as it was when the field was a string
        return repr(self.name)


@dataclass(frozen=True)
class Start:
    """What a stepper is built from: the dynamic step dt (non-dimensional), the network's
    highest frequency (0 unless the method ``needs_omega_max``) and the method's own
    parameters (FIRE's ``FireParameters``; None: its defaults)."""

    dt: float
    omega_max: float = 0.0
    params: object = None


def register(method: Method) -> Method:
    if method.name in METHODS:
        raise ValueError(f"an integrator named {method.name!r} is registered already")
    METHODS[method.name] = method
    return method


def names(minimiser: bool | None = None) -> tuple:
    """The registered names (``minimiser``: only the minimisers, or only the dynamics)."""
    return tuple(n for n, m in METHODS.items() if minimiser is None or m.minimiser == minimiser)


def choices(allowed) -> str:
    """``'a', 'b' or 'c'``: the allowed names as a message lists them."""
    quoted = [repr(n) for n in allowed]
    return " or ".join(quoted) if len(quoted) < 3 else ", ".join(quoted[:-1]) + " or " + quoted[-1]


def get(name, field: str = "integrator.method", minimiser: bool | None = None) -> Method:
    """The method registered as ``name``; an InputError naming ``field`` and the allowed
    names where there is none (``minimiser`` as for ``names``)."""
    allowed = names(minimiser)
    if not isinstance(name, str) or name not in allowed:
        raise InputError(field, f"must be {choices(allowed)}, got {name!r}")
    return METHODS[name]
