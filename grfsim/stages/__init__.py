"""The pipeline's stages, each a function from plain data to typed results:
scene spec -> fill -> body -> cure -> cut -> specimens -> [settle -> linear response] ->
test -> curves (-> isotropy report, ``grfsim.isotropy``).  ``driver.Ticker`` is what they
share while they run: progress, the job's stop check, limits and clock.

``STAGES``: each stage declared once (``protocol.Stage``), in the pipeline's order; the
pipeline, the job's HDF5, the estimate, the command line and the service loop over it."""
from .compression import (CURVE_FIELDS, QUASI_STATIC_TRANSITS, THESIS_DAMPING_RATIO, CompressionResult, Settled,
                          SpecimenCurves, compression_test, loading_duration, loading_walls, read_test, run_test, settle,
                          side_by_side, test_line, test_steps, test_summary, thesis_damping, write_test, zero_strain)
from .cure import CureResult, cure, cure_line, cure_steps, cure_summary, run_cure, slowest_mode_damping, wave_speed
from .cure import write_cure
from .cut import cut, cut_line, read_cut, run_cut, subset, write_cut
from .driver import Meter, Ticker
from .fill import fill, fill_line, fill_summary, run_fill, write_fill
from .linear import LinearReport, balance, linear, linear_steps, linear_summary, run_linear, write_linear
from .protocol import EstimateInputs, Job, Stage, Steps, always
from .report import run_isotropy, write_isotropy
from .secants import beside_dynamic
from .together import (compression_together, cure_jobs, cure_together, linear_jobs, settle_together,
                       test_jobs)


def _settles(scene) -> list:
    return [("settle", 1.5)] if scene.test.settles else []


STAGES = (
    # the fill's group is written for a body given in too (its statistics only where it ran)
    Stage("fill", always, run_fill, write=write_fill, phases=lambda s: [("fill", 1.0)], line=fill_line,
          summary=fill_summary),
    Stage("cure", lambda s: s.cure is not None, run_cure, record="cure", write=write_cure, steps=cure_steps,
          together=cure_jobs, phases=lambda s: [("cure", 3.0)], line=cure_line, summary=cure_summary),
    Stage("cut", lambda s: s.cut is not None, run_cut, record="specimens", write=write_cut, line=cut_line,
          read=read_cut),
    Stage("linear", lambda s: s.linear is not None, run_linear, record="linear", write=write_linear,
          steps=linear_steps, together=linear_jobs, phases=lambda s: [("settle", 1.5)], summary=linear_summary),
    Stage("test", lambda s: s.test is not None, run_test, record="test", write=write_test, steps=test_steps,
          together=test_jobs, phases=lambda s: _settles(s) + [("test", 4.0)], line=test_line, summary=test_summary,
          read=read_test),
    # the isotropy report needs only specimens: the fabric without a test, the deviation with one
    Stage("isotropy", lambda s: s.cut is not None, run_isotropy, record="isotropy", write=write_isotropy),
)
BY_NAME = {s.name: s for s in STAGES}

__all__ = ["BY_NAME", "CURVE_FIELDS", "QUASI_STATIC_TRANSITS", "STAGES", "THESIS_DAMPING_RATIO", "CompressionResult",
           "CureResult", "EstimateInputs", "Job", "LinearReport", "Meter", "Settled", "SpecimenCurves", "Stage", "Steps", "Ticker",
           "balance", "beside_dynamic", "compression_test", "compression_together", "cure", "cure_together", "cut",
           "fill", "linear", "loading_duration", "loading_walls", "settle", "settle_together", "side_by_side",
           "slowest_mode_damping", "subset", "thesis_damping", "wave_speed", "zero_strain"]
