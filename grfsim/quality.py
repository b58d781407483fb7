"""Quality gates: a job that ran to its end but whose result is not what its stages promise.

Each gate reads a diagnostic the stages already record and returns a sentence saying what
went wrong, by how much and what to change; ``warnings(result)`` collects them for a
pipeline ``Result`` (its ``warnings``: in the stress-strain JSON, the HDF5's root attribute
``warnings``, on stderr; the command line then exits 3 unless ``--accept-warnings``; the job
service ends such a job ``succeeded_with_warnings``).

- The cure did not bring the body to rest (``CureResult.cured`` False, or its ``warning``):
  the stages after it consumed a moving body.
- A quasi-static test was not quasi-static: in its second half the kinetic energy reached
  over QS_KINETIC_TO_ELASTIC times the elastic energy the test stored
  (``kinetic_to_elastic_max``).  The reference quasi-static jobs stay well under it
  (``examples/tiny.toml`` 0.2, ``grfsim paper --scale small`` at most 18: a damped GRF body
  dissipates most of the walls' work, so its stored energy is small); a periodic body's
  test whose walls outran it read 102.  The thesis's protocol is dynamic by design and is
  not gated.  (The kinetic energy over the walls' work is reported beside it; small
  specimens reach 0.16 quasi-statically, so it gates nothing.)
- A body's elastic tensor read one soft spot more than the body: holding the most
  non-affine 1% of the free particles affine moves its isotropy index by over half of
  itself (``grfsim.linear.soft_spot``); the warning gives both indices.
- A fill to a size distribution missed it: the Kolmogorov distance between the placed
  particles' number distribution and the target's over DISTRIBUTION_KS.
"""
from __future__ import annotations

import math

QS_KINETIC_TO_ELASTIC = 50.0
DISTRIBUTION_KS = 0.1


def cure_warning(cure, later: list[str] | tuple = ()) -> str | None:
    """The cure's result not at rest (or come apart); ``later``: the stages that used it."""
    if cure is None or (cure.cured and not cure.warning):
        return None
    used = f"; the {', '.join(later)} stage{'s' if len(later) > 1 else ''} used a body not at rest" if later else ""
    if cure.warning:  # the cure's own words: the pieces, or the residual at the step limit
        return f"cure: {cure.warning}{used}"
    return (f"cure: the body is not at rest ({cure.reason} after {cure.steps} steps, elastic residual "
            f"{cure.max_force:.3g} k_c D0, kinetic energy per particle {cure.kinetic_per_particle:.3g} m0 "
            f"(D0 omega0)^2){used}; raise cure.max_steps")


def quasi_static_warning(test) -> str | None:
    """A quasi-static test whose kinetic energy was not small (None for the thesis protocol)."""
    if test is None or test.protocol != "quasi_static":
        return None
    if _finite(test.kinetic_to_elastic_max) <= QS_KINETIC_TO_ELASTIC:
        return None
    return (f"test: the quasi-static test was not quasi-static: in its second half the kinetic energy reached "
            f"{test.kinetic_to_elastic_max:.3g} times the elastic energy stored (at most {QS_KINETIC_TO_ELASTIC:g}; "
            f"{test.kinetic_to_work_max:.3g} of the walls' work): its curves carry inertia; settle the specimens "
            f"(test.settle), cure the body or lower test.wall_speed")


def tensor_warning(linear) -> str | None:
    """A linear stage whose body tensor is dominated by one soft spot."""
    t = getattr(linear, "tensor", None) if linear is not None else None
    spot = getattr(t, "soft_spot", None) if t is not None else None
    if spot is None or not spot.flagged:
        return None
    where = ", ".join(f"{c:.4g}" for c in spot.centre)
    k = spot.least_normal_stiffness
    edge = "" if k is None or not k < 0 else \
        f" (a pair there is on a band's descending edge: normal stiffness {k:.3g} k_c)"
    return (f"linear: the body's elastic tensor reads one soft spot more than the body: {spot.particles} free "
            f"particles around ({where}), radius {spot.radius:.3g}{edge}, carry {spot.share:.0%} of its "
            f"solves' non-affine displacement, and with them held affine its isotropy index is "
            f"{100 * spot.isotropy_index_held:.3g}% against {100 * t.isotropy_index:.3g}% as measured: the index "
            f"measures that spot more than the fabric; compare bodies by the held index, or measure a larger body")


def fill_warning(stats) -> str | None:
    """A fill to a size distribution that did not reach it."""
    d = getattr(stats, "distribution", None) if stats is not None else None
    if not d:
        return None
    ks = d.get("ks_number", math.nan)
    if _finite(ks) <= DISTRIBUTION_KS:
        return None
    return (f"fill: the fill missed its size distribution: {d['placed']} of {d['sequence']} particles placed, "
            f"Kolmogorov distance {ks:.3g} from the target (at most {DISTRIBUTION_KS:g}); raise "
            f"fill.max_rejections or fill.o_max, or make the region larger")


def _finite(x) -> float:
    """NaN (a ratio with nothing to divide by) passes a gate; an infinite ratio does not."""
    return -math.inf if x is None or x != x else float(x)


def warnings(result) -> list[str]:
    """Every gate's warning for a pipeline ``Result``, in the order of the stages."""
    later = [s for s in result.scene.stages if s in ("cut", "linear", "test")]
    out = [fill_warning(result.fill), cure_warning(result.cure, later), tensor_warning(result.linear),
           quasi_static_warning(result.test)]
    return [w for w in out if w]
