"""Errors grfsim raises on purpose: each names the field or setting to change."""


class GrfsimError(Exception):
    """Base class of grfsim's own errors."""


class InputError(GrfsimError, ValueError):
    """Bad input: names the field and the limit it broke."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")

    def __reduce__(self):  # picklable across worker processes
        return (type(self), (self.field, self.message))


class RunStopped(GrfsimError, RuntimeError):
    """A run stopped by the guard: at which step, why, and what to change."""

    verb = "stopped"

    def __init__(self, step: int, reason: str, advice: str):
        self.step = step
        self.reason = reason
        self.advice = advice
        super().__init__(f"{self.verb} at step {step}: {reason}. {advice}")

    def __reduce__(self):  # picklable across worker processes
        return (type(self), (self.step, self.reason, self.advice))


class InstabilityError(RunStopped):
    """A run went numerically unstable; says at which step, the likely cause, and what to change."""

    verb = "unstable"


class CollapseError(RunStopped):
    """The body collapsed under its own attraction: the model, not the step, has no
    equilibrium for this packing.  Not an ``InstabilityError``: the integration is sound
    (the collapse comes at the same physical time at every step, and the energy only falls),
    so a smaller step does not help; says at which step, the likely cause and what to change."""

    verb = "collapsed"


class LimitError(InputError):
    """A job would do (or has started to do) more work than a limit allows: names the field
    that sets the work, the estimate and the limit."""

    def __init__(self, field: str, message: str, estimate: float | None = None, limit: float | None = None):
        self.estimate = estimate
        self.limit = limit
        super().__init__(field, message)

    def __reduce__(self):  # picklable across worker processes
        return (type(self), (self.field, self.message, self.estimate, self.limit))


class TimeLimitError(GrfsimError, RuntimeError):
    """A job ran past its wall-time limit (``Limits.max_seconds``) and was stopped."""

    def __init__(self, seconds: float, limit: float):
        self.seconds = seconds
        self.limit = limit
        super().__init__(f"the job ran {seconds:.0f} s, past its wall-time limit of {limit:g} s "
                         "(max_seconds, GRFSIM_MAX_JOB_SECONDS): make it smaller, or ask for a longer limit")

    def __reduce__(self):  # picklable across worker processes
        return (type(self), (self.seconds, self.limit))
