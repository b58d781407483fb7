"""The one sampled-run loop: intervals of steps, each ending in a sample (the diagnostics,
checked by the guard).  ``Simulation.run``, the cure and the compression test all run it."""
from __future__ import annotations


def sampled_run(sim, total: int, every: int, on_sample, *, advance=None, tick=None,
                last_step_alone: bool = False, start: int = 0, observe=None) -> int:
    """Step ``sim`` in intervals of ``every`` steps up to ``total``.

    After each interval: ``d = sim.diagnostics()``, ``sim.check(d)``, then
    ``total = on_sample(d, done, total)``, which may stop the run early (return ``done``) or
    re-plan it (the compression test, when dt shortens); then ``tick(done, total)``.
    ``advance(sim, n, done, total)`` takes the interval's steps (default ``sim.step(n)``).
    ``last_step_alone``: the interval's last step is taken on its own after the walls' force
    sums are reset, so the sample's wall forces are that step's.  ``start``: the steps already
    taken (a run resumed from a checkpoint taken at that sample); ``observe(sim, d, done,
    total)``: after on_sample, the run's files (``grfsim.runfiles``: trajectory frames and
    checkpoints, which read the state and change nothing).  Returns the steps taken."""
    advance = advance or (lambda s, n, done, tot: s.step(n))
    done = int(start)
    while done < total:
        n = min(every, total - done)
        if last_step_alone:
            if n > 1:
                advance(sim, n - 1, done, total)
            sim.reset_wall_forces()
            advance(sim, 1, done + n - 1, total)  # (through advance: every step is counted where steps are)
        else:
            advance(sim, n, done, total)
        done += n
        d = sim.diagnostics()
        sim.check(d)
        total = on_sample(d, done, total)
        if observe is not None:
            observe(sim, d, done, total)
        if tick is not None:
            tick(done, total)
    return done
