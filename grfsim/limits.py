"""Bounds on one job's work: checked before any work (``grfsim.estimate``) and again while it
runs (the stages refuse a step count, a particle count or a run time over its bound).

``None`` means unbounded (the Python API's default); the job service and the CLI set every
field (``GRFSIM_MAX_*``)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    max_particles: int | None = None  # particles in any body of the job
    max_steps: int | None = None  # steps of any one stage (cure, settle, test)
    max_trials: int | None = None  # fill trials (accepted + rejected)
    max_bytes: int | None = None  # device memory of the largest simulation
    max_seconds: float | None = None  # wall time of the whole job
