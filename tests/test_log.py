"""Runs that say what they do (issue 33): off a terminal the command line writes a line per
stage and about every 10 s of work (stage, steps, the stage's measure, rate) to stderr through
the stdlib logging module; --log FILE appends them to a file; --quiet keeps stderr quiet."""
import io
import json
import logging
import re
import subprocess
import sys
from pathlib import Path

from grfsim import log

ROOT = Path(__file__).resolve().parents[1]
GRF = {"dimension": 2, "device": "cpu", "fill": {"method": "grf", "region": {"shape": "disk", "radius": 6.0},
                                                  "alpha": 0.999, "o_max": 0.2, "max_rejections": 200}}


class Clock:
    t = 0.0

    def __call__(self):
        return self.t


def test_stage_log_lines(caplog):
    clock = Clock()
    sl = log.StageLog(logger=logging.getLogger("grfsim.test"), every=10.0, clock=clock)
    with caplog.at_level(logging.INFO, logger="grfsim.test"):
        sl("cure", 0, 1000)
        log.note(kinetic_per_particle=2.5e-6)
        for step in range(100, 1001, 100):  # a tick every 3 s of work
            clock.t += 3.0
            sl("cure", step, 1000)
        log.note(strain=0.004)  # the next stage's first sample, before its first tick
        clock.t += 5.0
        sl("test", 10, 500)
        sl.close()
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0] == "cure: started (1000 steps)"
    assert lines[1] == "cure: 400 of 1000 steps (40%) in 12.0 s, 33.3 steps/s, kinetic per particle 2.5e-06"
    assert lines[2] == "cure: 800 of 1000 steps (80%) in 24.0 s, 33.3 steps/s, kinetic per particle 2.5e-06"
    assert lines[3] == "cure: done, 1000 steps in 30.0 s, 33.3 steps/s, kinetic per particle 2.5e-06"
    assert lines[4] == "test: started (500 steps)"
    assert lines[5] == "test: done, 10 steps in 0.0 s, strain 0.004"  # the cure's measure not carried over
    assert len(lines) == 6


def test_a_stage_of_several_runs_logs_their_steps_summed(caplog):
    """The linear stage's settle, then its FIRE balances, tick one stage with counts that
    start again: the end line sums them (4,400 + 4 steps), not the last run's 4."""
    clock = Clock()
    sl = log.StageLog(logger=logging.getLogger("grfsim.test"), every=10.0, clock=clock)
    with caplog.at_level(logging.INFO, logger="grfsim.test"):
        sl("settle", 0, 200000)
        for step, dt in ((2200, 6.0), (4400, 6.0), (0, 1.0), (4, 0.5)):
            clock.t += dt
            sl("settle", step, 200000)
        sl.close()
    lines = [r.getMessage() for r in caplog.records]
    assert lines == ["settle: started (200000 steps)", "settle: 4400 of 200000 steps (2%) in 12.0 s, 367 steps/s",
                     "settle: done, 4404 steps over 2 runs in 13.5 s, 326 steps/s"]


def test_configure_writes_off_a_terminal_and_to_a_file(tmp_path):
    class Tty(io.StringIO):
        def isatty(self):
            return True

    try:
        off, on = io.StringIO(), Tty()
        assert log.configure(stream=off)
        log.LOGGER.info("one")
        assert not log.configure(stream=on)  # on a terminal the bars show progress
        log.LOGGER.info("two")
        assert log.configure(stream=off, quiet=True, log_file=str(tmp_path / "f.log"))
        log.LOGGER.info("three")
        assert off.getvalue().endswith("grfsim: one\n") and on.getvalue() == ""
        assert (tmp_path / "f.log").read_text().endswith("grfsim: three\n")
    finally:
        log.reset()
    assert not log.LOGGER.handlers


def test_cli_fill_logs_off_a_terminal(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(GRF))
    cmd = [sys.executable, "-m", "grfsim.cli", "fill", str(path), "--log", str(tmp_path / "run.log")]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)  # stderr a pipe: not a terminal
    assert p.returncode == 0, p.stderr
    stamp = r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d grfsim: "
    assert re.search(stamp + r"fill: started \(200 rejections\)\n", p.stderr), p.stderr
    assert re.search(stamp + r"fill: done, \d+ rejections in [\d.]+ s, [\d.e+]+ rejections/s\n", p.stderr)
    assert (tmp_path / "run.log").read_text() == p.stderr
    q = subprocess.run(cmd[:-2] + ["--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert q.returncode == 0 and q.stderr == "" and "grf fill on cpu" in q.stdout


def test_paper_bodies_log_with_their_name(tmp_path):
    """grfsim paper's workers (spawned processes) set the command line's handlers up again
    from the job and prefix each line with the body's name."""
    from grfsim.experiments.paper_body import body_log

    assert body_log({"name": "cp", "log": None}) is None
    try:
        log.reset()
        sl = body_log({"name": "grf_seed1", "log": {"quiet": True, "log_file": str(tmp_path / "p.log")}})
        sl("cure", 0, 100)
        sl.close()
    finally:
        log.reset()
    lines = (tmp_path / "p.log").read_text().splitlines()
    assert lines[0].endswith("grfsim: grf_seed1: cure: started (100 steps)")
    assert "grf_seed1: cure: done, 0 steps" in lines[1]
