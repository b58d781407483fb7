"""Log lines of a run (stdlib ``logging``, logger ``grfsim``) for where no progress bar is
drawn: a stderr that is not a terminal (nohup, a batch job, CI) and ``--log FILE``.

``StageLog`` is a progress callback ``(stage, done, total)`` like the command line's bars:
it writes a line when a stage starts, one about every ``EVERY_SECONDS`` of its work (the
steps, the rate, and the stage's own measure: the cure's kinetic energy, the test's strain)
and one when it ends.  The stages report that measure with ``note(...)`` from the samples
they take anyway (no extra work, nothing read from the device for the log).
"""
from __future__ import annotations

import logging
import sys
import time

LOGGER = logging.getLogger("grfsim")
EVERY_SECONDS = 10.0
# what a stage's done/total count (the fill's progress is its rejection count, k of M)
UNITS = {"fill": "rejections"}
_notes: dict[str, tuple[float, int]] = {}  # name -> (value, when: a count of note calls)
_count_notes = [0]
_HANDLER_TAG = "_grfsim_cli"


def note(**values) -> None:
    """The running stage's latest measures (e.g. ``strain=0.012``), shown on its next line."""
    _count_notes[0] += 1
    for k, v in values.items():
        _notes[k] = (v, _count_notes[0])


def configure(*, quiet: bool = False, log_file: str | None = None, stream=None, on_terminal: bool = False) -> bool:
    """The command line's handlers: ``stream`` (stderr) when it is not a terminal (there the
    bars show progress; ``on_terminal``: a command without bars logs there too) and not
    ``quiet``, and ``log_file`` (appended) always.
    Returns whether any handler writes.  Calling it again replaces the handlers it added."""
    stream = sys.stderr if stream is None else stream
    reset()
    fmt = logging.Formatter("%(asctime)s grfsim: %(message)s", "%Y-%m-%dT%H:%M:%S")
    handlers = []
    if not quiet and (on_terminal or not _isatty(stream)):
        handlers.append(logging.StreamHandler(stream))
    if log_file:
        handlers.append(logging.FileHandler(log_file, mode="a", encoding="utf-8"))
    for h in handlers:
        setattr(h, _HANDLER_TAG, True)
        h.setFormatter(fmt)
        LOGGER.addHandler(h)
    LOGGER.setLevel(logging.INFO)
    LOGGER.propagate = False  # the command line's lines once, not again through a root handler
    return bool(handlers)


def reset() -> None:
    """Remove the handlers ``configure`` added (the command line's, when it returns)."""
    for h in [h for h in LOGGER.handlers if getattr(h, _HANDLER_TAG, False)]:
        LOGGER.removeHandler(h)
        h.close()
    LOGGER.propagate = True


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class StageLog:
    """``progress(stage, done, total)`` that logs each stage's start, a line every ``every``
    seconds of work and its end (``close()`` ends the last).  ``prefix`` names the body
    where several run (``grfsim paper``).  A stage that runs several times (its count
    starting again: the linear stage's settle and balances) is logged with its steps summed
    over its runs."""

    def __init__(self, logger: logging.Logger = LOGGER, every: float = EVERY_SECONDS, clock=time.monotonic,
                 prefix: str = ""):
        self.logger, self.every, self.clock, self.prefix = logger, every, clock, prefix
        self.stage = None
        self.seen = _count_notes[0]  # measures noted before this log began are not its stages'

    def __call__(self, stage: str, done: int, total: int) -> None:
        now = self.clock()
        if stage != self.stage:
            self.close()
            # the new stage's measures: those noted since the last stage's last tick
            self.since = self.seen
            self.stage, self.t0, self.last, self.first = stage, now, now, done
            self.runs, self.before, self.raw = 1, 0, done
            self.logger.info("%s%s: started (%s %s)", self.prefix, stage, _count(total), UNITS.get(stage, "steps"))
        elif done < self.raw:  # the stage's next run (the linear stage's settle, then its balances)
            self.runs, self.before = self.runs + 1, self.before + self.raw
        self.raw = done
        self.done, self.total, self.t_done, self.seen = self.before + done, total, now, _count_notes[0]
        self.notes = {k: v for k, (v, when) in _notes.items() if when > self.since}
        if now - self.last >= self.every:
            self.last = now
            self.logger.info("%s%s", self.prefix, self._line(now))

    def _line(self, now: float, ended: bool = False) -> str:
        unit = UNITS.get(self.stage, "steps")
        secs = now - self.t0
        rate = f", {(self.done - self.first) / secs:.3g} {unit}/s" if secs > 0 else ""
        of = "" if ended or self.runs > 1 else f" of {_count(self.total)}"
        pct = f" ({100 * self.done / self.total:.0f}%)" if self.total and not ended and self.runs == 1 else ""
        runs = f" over {self.runs} runs" if self.runs > 1 else ""
        head = f"{self.stage}: {'done, ' if ended else ''}{self.done}{of} {unit}{runs}{pct}"
        tail = "".join(f", {k.replace('_', ' ')} {v:.4g}" for k, v in self.notes.items())
        return f"{head} in {secs:.1f} s{rate}{tail}"

    def close(self) -> None:
        """Log the running stage's end, as of its last tick (nothing when none ran)."""
        if self.stage is not None:
            self.logger.info("%s%s", self.prefix, self._line(self.t_done, ended=True))
            self.stage = None


def _count(total) -> str:
    return "?" if total is None else str(int(total))


def both(*callbacks):
    """One progress callback calling each of ``callbacks`` that is not None (or None)."""
    cbs = [c for c in callbacks if c is not None]
    if not cbs:
        return None

    def update(stage, done, total):
        for c in cbs:
            c(stage, done, total)
    return update
