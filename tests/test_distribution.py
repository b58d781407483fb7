"""A fill to a target size distribution: the radius sequence (its quantiles against the
target), exactness against a one-at-a-time loop with that sequence (free and periodic
regions), the fill's end at the sequence's end, and the report of what was reached."""
import math

import numpy as np
import pytest
from scipy.special import ndtr

from grfsim import InputError
from grfsim.fill import grf
from grfsim.fill.distribution import SizeDistribution, report
from grfsim.regions import make_region
from grf_reference import reference_grf


def reference_sequence_grf(region, radii, o_max, M, seed, rejection_count="total", periodic=False):
    """The one-at-a-time loop with a radius sequence: (positions, radii, rejections before
    each, total rejections, k at the end, trials)."""
    ref = reference_grf(region, o_max, M, seed, radii=radii, rejection_count=rejection_count, periodic=periodic)
    return ref.position, ref.radius, ref.rejections_before, ref.rejections, ref.k_final, ref.trials


LOGNORMAL = SizeDistribution("lognormal", median=0.5, sigma=0.25, count=120)


def test_lognormal_sequence_is_the_targets_quantiles():
    """r_i = exp(mu + sigma Phi^-1((N - i + 1/2) / N)): decreasing, its number CDF within
    1 / (2 N) of the target's everywhere (Kolmogorov), median and deciles the target's to
    within one step of the sequence; by volume, the volume law's median is the one given."""
    seq = LOGNORMAL.sequence(100.0, 2).first(10**6)
    assert len(seq) == 120 and np.all(np.diff(seq) <= 0)
    rep = report(LOGNORMAL, seq, 120, 2, 100.0)
    assert rep["complete"] and rep["ks_number"] <= 0.5 / 120 + 1e-12
    for name, row in rep["quantiles"]["number"].items():
        q = int(name[1:]) / 100
        assert abs(ndtr((math.log(row["achieved"]) - math.log(0.5)) / 0.25) - q) <= 1.0 / 120
    vol = SizeDistribution("lognormal", by="volume", median=0.5, sigma=0.25, count=4000)
    r = vol.sequence(1.0, 3).first(4000)
    w = r**3
    c = np.cumsum(w[::-1]) / w.sum()
    assert abs(r[::-1][np.searchsorted(c, 0.5)] / 0.5 - 1) < 2e-3  # the volume median
    assert abs(np.median(r) / (0.5 * math.exp(-3 * 0.25**2)) - 1) < 2e-3  # the number median


def test_table_counts_by_number_and_by_volume():
    """Classes by largest remainders: by number N p_k; by volume p_k ~ f_k / r_k^d."""
    t = SizeDistribution("table", radii=(0.3, 1.0, 0.6), fractions=(2, 1, 1), count=101)
    seq = t.sequence(1.0, 2).first(200)
    assert np.all(np.diff(seq) <= 0) and len(seq) == 101
    counts = {r: int(np.sum(seq == r)) for r in (1.0, 0.6, 0.3)}
    assert counts == {1.0: 25, 0.6: 25, 0.3: 51}  # 25.25, 25.25, 50.5: the remainders go to 0.3
    v = SizeDistribution("table", by="volume", radii=(1.0, 0.5), fractions=(1, 1), count=90)
    sv = v.sequence(1.0, 3).first(90)
    assert int(np.sum(sv == 1.0)) == 10 and int(np.sum(sv == 0.5)) == 80  # shares 1 : 8
    rep = report(v, sv, 90, 3, 1e3)
    assert rep["ks_number"] < 1e-12
    assert rep["quantiles"]["volume"]["d50"]["achieved"] == rep["quantiles"]["volume"]["d50"]["target"]


def test_packing_fraction_sets_the_length():
    d = SizeDistribution("lognormal", median=0.5, sigma=0.3, packing_fraction=0.4)
    n = len(d.sequence(200.0, 2))
    r = d.sequence(200.0, 2).first(n)
    assert abs(math.pi * np.sum(r**2) / 200.0 - 0.4) < 0.02  # the sequence's own fraction


@pytest.mark.parametrize("spec,dist,o_max,M,seed,counting", [
    ({"shape": "rectangle", "min": [0, 0], "max": [14, 10]}, LOGNORMAL, 0.2, 3000, 1, "total"),
    ({"shape": "disk", "center": [0, 0], "radius": 7.0},
     SizeDistribution("table", radii=(1.0, 0.7, 0.4), fractions=(1, 1, 2), count=200), 0.1, 600, 2, "consecutive"),
    ({"shape": "box", "min": [0, 0, 0], "max": [5, 5, 5]},
     SizeDistribution("lognormal", by="volume", median=0.6, sigma=0.2, max_radius=0.8, count=150), 0.25, 800, 3,
     "total"),
], ids=["lognormal-rect", "table-disk", "lognormal-box"])
def test_distribution_fill_equals_one_at_a_time_loop(spec, dist, o_max, M, seed, counting):
    region = make_region(spec)
    seq = dist.sequence(region.measure, region.dim)
    radii = seq.first(len(seq))
    ref = reference_sequence_grf(region, radii, o_max, M, seed, counting)
    assert len(ref[1]) > 20
    for batch, accepts in ((None, 512), (37, 5), (1, 1), (4096, 300)):
        f = grf(region, None, None, o_max, M, seed, rejection_count=counting, device="cpu", batch=batch,
                batch_accepts=accepts, radii=seq)
        assert np.array_equal(f.position, ref[0]) and np.array_equal(f.radius, ref[1])
        assert np.array_equal(f.rejections_before, ref[2])
        if f.n == len(seq):  # ended at the sequence's end: the loop's counts there
            assert (f.stats.rejections, f.stats.k_final, f.stats.trials) == ref[3:]
    assert f.stats.alpha is None and f.stats.r1 == radii[0]


def test_a_fill_that_places_the_whole_sequence_ends_there():
    """A roomy region: every particle of the sequence is placed and the fill stops at its
    last one, whatever the batch shape (the batch would have gone on past it)."""
    region = make_region({"shape": "rectangle", "min": [0, 0], "max": [30, 30]})
    seq = LOGNORMAL.sequence(region.measure, 2)
    ref = reference_sequence_grf(region, seq.first(120), 0.2, 10_000, 5)
    assert len(ref[1]) == 120
    for batch in (None, 1, 50_000):
        f = grf(region, None, None, 0.2, 10_000, 5, device="cpu", batch=batch, radii=seq)
        assert f.n == 120 and np.array_equal(f.position, ref[0])
        assert (f.stats.rejections, f.stats.k_final, f.stats.trials) == ref[3:]


def test_periodic_distribution_fill_equals_the_loop():
    region = make_region({"shape": "periodic_box", "min": [0, 0], "max": [10, 12]})
    seq = SizeDistribution("lognormal", median=0.55, sigma=0.3, count=160).sequence(region.measure, 2)
    ref = reference_sequence_grf(region, seq.first(160), 0.25, 2000, 4, periodic=True)
    f = grf(region, None, None, 0.25, 2000, 4, device="cpu", radii=seq)
    assert np.array_equal(f.position, ref[0]) and np.array_equal(f.radius, ref[1])


@pytest.mark.parametrize("kw,field", [
    (dict(kind="lognormal", median=0.5, sigma=0.0, count=10), "fill.radii.sigma"),
    (dict(kind="lognormal", median=-1.0, sigma=0.2, count=10), "fill.radii.median"),
    (dict(kind="lognormal", median=0.5, sigma=0.2), "fill.radii.count"),
    (dict(kind="table", radii=(1.0, 1.0), fractions=(1, 1), count=10), "fill.radii.radii"),
    (dict(kind="table", radii=(1.0, 0.5), fractions=(0, 0), count=10), "fill.radii.fractions"),
    (dict(kind="lognormal", median=0.5, sigma=0.2, min_radius=0.6, max_radius=0.55, count=10),
     "fill.radii.max_radius"),
])
def test_bad_distributions_name_the_field(kw, field):
    with pytest.raises(InputError) as e:
        SizeDistribution(**kw)
    assert e.value.field == field


def test_a_rising_sequence_is_refused():
    with pytest.raises(InputError) as e:
        grf({"shape": "rectangle", "min": [0, 0], "max": [9, 9]}, None, None, 0.2, 10, 0, device="cpu",
            radii=np.array([0.5, 0.6]))
    assert e.value.field == "fill.radii"
