"""bench/delta_fits.py, the size study's statistics, on data whose answer is known: a power
law with log-normal scatter, the same with a floor, and two lines that cross."""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "bench"))
import delta_fits as fits  # noqa: E402

SIZES = np.repeat([1e3, 5e3, 2e4, 1e5], 6)


def _power(rng, b=-0.5, noise=0.15, floor=0.0):
    return (10.0 * (SIZES / 1e3) ** b + floor) * np.exp(rng.normal(0.0, noise, SIZES.size))


def test_the_exponents_interval_covers_the_true_exponent_at_the_stated_rate(monkeypatch):
    monkeypatch.setattr(fits, "BOOT", 400)  # enough for a 95% percentile; the test stays fast
    rng = np.random.default_rng(0)
    hits_t = hits_b = 0
    trials = 40
    for _ in range(trials):
        pl = fits.power_law(SIZES, _power(rng))
        lo, hi = pl["exponent_ci95_t"]
        hits_t += lo <= -0.5 <= hi
        lo, hi = pl["exponent_ci95_boot"]
        hits_b += lo <= -0.5 <= hi
    # 95% intervals: over 40 trials expect ~38; fewer than 33 would be a 1-in-1000 event
    assert hits_t >= 33 and hits_b >= 31


def test_a_plain_power_law_does_not_level_off_and_a_floored_one_does(monkeypatch):
    monkeypatch.setattr(fits, "FLOOR_BOOT", 100)
    monkeypatch.setattr(fits, "BOOT", 400)
    rng = np.random.default_rng(1)
    y = _power(rng)
    pl = fits.power_law(SIZES, y)
    assert pl["lack_of_fit_p"] > 0.01
    assert not fits.floor(SIZES, y, pl)["levels_off"]
    y = _power(rng, b=-1.0, noise=0.05, floor=3.0)
    pl = fits.power_law(SIZES, y)
    fl = fits.floor(SIZES, y, pl)
    assert pl["lack_of_fit_p"] < 1e-3 and fl["levels_off"]
    assert abs(fl["floor"] - 3.0) < 0.5 and fl["floor_ci95_boot"][0] <= 3.0 <= fl["floor_ci95_boot"][1] + 0.3


def test_the_crossing_is_found_where_the_lines_meet_and_not_outside_the_range():
    rng = np.random.default_rng(2)
    pl = fits.power_law(SIZES, _power(rng, noise=0.05))
    cp_n = [1e3, 5e3, 2e4, 1e5]
    c = fits.crossing(pl, cp_n, [10.0 * (1e4 / 1e3) ** -0.5] * 4)  # flat CP through GRF's value at 1e4
    assert c["status"] == "within the measured range" and abs(np.log(c["n"] / 1e4)) < 0.3
    assert c["n_ci95_boot"][0] < 1e4 < c["n_ci95_boot"][1]
    c = fits.crossing(pl, cp_n, [0.1] * 4)  # CP far below GRF everywhere
    assert c["status"] == "not within the measured range" and c["grf_above_cp_throughout"]


def test_grf_against_cp_at_one_size():
    v = fits.versus_cp([5.0, 6.0, 7.0], 4.0)
    assert v["diff_mean"] == 2.0 and v["diff_ci95"][0] < 2.0 < v["diff_ci95"][1]
    assert abs(v["diff_se"] - 1.0 / np.sqrt(3)) < 1e-12
