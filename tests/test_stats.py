"""Tests of dipbalance.core.stats against hand formulas, planted outliers, the band
windows of the paper and the published human data (Boehm et al. 2019)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from human_reference import CENTERS, HUMAN
from human_reference import COMPARISON as COMP
from scipy import stats as sps

from dipbalance.core.bands import band_centers
from dipbalance.core.stats import (
    asymptote,
    average_difference,
    band_stats,
    compare_curve,
    crossing_frequency,
    drop_outliers,
    mean_ci,
    window_mask,
)


def test_centers_agree():
    np.testing.assert_array_equal(band_centers(), CENTERS)
    assert len(HUMAN) == len(CENTERS)


def test_band_stats_ci_and_t_test_by_hand(rng):
    x = rng.normal(1.1, 0.2, size=(40, 6))
    bs = band_stats(x, reference=1.0)
    n = 40
    mean = x.sum(axis=0) / n
    sd = np.sqrt(((x - mean) ** 2).sum(axis=0) / (n - 1))
    tcrit = sps.t.ppf(0.975, n - 1)
    np.testing.assert_array_equal(bs.n, np.full(6, 40))
    np.testing.assert_allclose(bs.mean, mean, rtol=1e-13)
    np.testing.assert_allclose(bs.sd, sd, rtol=1e-12)
    np.testing.assert_allclose(bs.ci_low, mean - tcrit * sd / math.sqrt(n), rtol=1e-12)
    np.testing.assert_allclose(bs.ci_high, mean + tcrit * sd / math.sqrt(n), rtol=1e-12)
    t = (mean - 1.0) / (sd / math.sqrt(n))
    np.testing.assert_allclose(bs.t_stat, t, rtol=1e-10)
    np.testing.assert_allclose(bs.p_value, 2 * sps.t.sf(np.abs(t), n - 1), rtol=1e-8)
    # another confidence level
    bs90 = band_stats(x, confidence=0.90)
    np.testing.assert_allclose(bs90.ci_high - bs90.mean, sps.t.ppf(0.95, n - 1) * sd / math.sqrt(n), rtol=1e-12)


def test_band_stats_omits_nan(rng):
    x = rng.normal(1.0, 0.1, size=(10, 3))
    x[2, 1] = np.nan
    bs = band_stats(x)
    np.testing.assert_array_equal(bs.n, [10, 9, 10])
    col = np.delete(x[:, 1], 2)
    assert bs.mean[1] == pytest.approx(col.mean(), rel=1e-13)
    assert bs.sd[1] == pytest.approx(col.std(ddof=1), rel=1e-12)
    half = sps.t.ppf(0.975, 8) * col.std(ddof=1) / 3.0
    assert bs.ci_high[1] - bs.mean[1] == pytest.approx(half, rel=1e-12)
    t = (col.mean() - 1.0) / (col.std(ddof=1) / 3.0)
    assert bs.t_stat[1] == pytest.approx(t, rel=1e-10)


def test_drop_outliers_removes_planted_outlier_only(rng):
    x = rng.normal(0.8, 0.05, size=(40, 5))
    clean = x.copy()
    sd_others = np.delete(x[:, 3], 17).std(ddof=1)
    x[17, 3] = np.delete(x[:, 3], 17).mean() + 10 * sd_others
    out = drop_outliers(x, 3.0)
    assert np.isnan(out[17, 3])
    mask = np.isnan(out)
    assert mask.sum() == 1
    np.testing.assert_array_equal(out[~mask], x[~mask])
    # None keeps everything and returns a copy
    kept = drop_outliers(x, None)
    np.testing.assert_array_equal(kept, x)
    assert kept is not x
    # clean normal data (40 draws): nothing beyond 4 SD
    assert not np.isnan(drop_outliers(clean, 4.0)).any()
    # band_stats with the outlier rule sees n - 1 trials in that band
    bs = band_stats(x, outlier_sd=3.0)
    np.testing.assert_array_equal(bs.n, [40, 40, 40, 39, 40])
    assert bs.mean[3] == pytest.approx(np.delete(x[:, 3], 17).mean(), rel=1e-13)


def test_window_mask():
    m1 = window_mask(CENTERS, 1.2, 2.6)
    assert m1.sum() == 7
    np.testing.assert_allclose(CENTERS[m1], [1.3, 1.5, 1.7, 1.9, 2.1, 2.3, 2.5], atol=1e-12)
    m2 = window_mask(CENTERS, 3.0, 8.0)
    assert m2.sum() == 25
    assert CENTERS[m2][0] == pytest.approx(3.1) and CENTERS[m2][-1] == pytest.approx(7.9)
    # strict interior: a centre exactly on an edge is excluded
    assert window_mask(CENTERS, 1.3, 2.5).sum() == 5


def test_mean_ci_by_hand():
    v = np.array([1.0, 2.0, 4.0, 7.0])
    mean, sd = 3.5, np.sqrt(((v - 3.5) ** 2).sum() / 3)
    m, h = mean_ci(v, "t")
    assert m == pytest.approx(mean) and h == pytest.approx(sps.t.ppf(0.975, 3) * sd / 2, rel=1e-12)
    m, h = mean_ci(v, "normal")
    assert h == pytest.approx(1.959963984540054 * sd / 2, rel=1e-12)


def test_human_asymptote():
    x = HUMAN[13:]  # 3.1 ... 7.9 Hz: 25 bands
    assert len(x) == 25
    sd = x.std(ddof=1)
    mean_n, half_n = asymptote(HUMAN, CENTERS, 3.0, 8.0, ci_method="normal")
    mean_t, half_t = asymptote(HUMAN, CENTERS, 3.0, 8.0, ci_method="t")
    assert round(mean_n, 3) == 0.479 and round(mean_t, 3) == 0.479
    assert mean_n == pytest.approx(x.mean(), rel=1e-14)
    assert half_n == pytest.approx(1.96 * sd / 5, rel=1e-4)  # ~0.0275
    assert half_t == pytest.approx(sps.t.ppf(0.975, 24) * sd / 5, rel=1e-12)  # ~0.0289
    # The paper prints 0.028. Neither rule gives 0.028 exactly: the normal rule rounds
    # to 0.027 and the t rule to 0.029; both lie in [0.027, 0.029].
    for h in (half_n, half_t):
        assert 0.027 <= h <= 0.029


def test_average_difference_sign_convention():
    sim = np.linspace(2.0, 0.5, 38)
    d = 0.01 * np.arange(38) - 0.1
    human = sim - d  # sim - human = d
    mask = (CENTERS > 1.2) & (CENTERS < 2.6)
    m, h = average_difference(sim, human, CENTERS, 1.2, 2.6)
    assert m == pytest.approx(d[mask].mean(), rel=1e-12)
    assert h == pytest.approx(sps.t.ppf(0.975, 6) * d[mask].std(ddof=1) / math.sqrt(7), rel=1e-10)
    m2, h2 = average_difference(sim, human, CENTERS, 1.2, 2.6, sign="human_minus_sim")
    assert m2 == pytest.approx(-d[mask].mean(), rel=1e-12) and h2 == pytest.approx(h, rel=1e-12)
    # simulation above the human curve -> positive (as the paper's reported values)
    assert average_difference(human + 0.245, human, CENTERS, 1.2, 2.6)[0] == pytest.approx(0.245)


def test_crossing_frequency_linear_curve():
    # crosses 1 at f = 1.95 exactly; first band below is 2.1, linear interpolation exact
    curve = 1.0 + 0.8 * (1.95 - CENTERS)
    first, interp = crossing_frequency(curve, CENTERS)
    assert first == pytest.approx(2.1)
    assert interp == pytest.approx(1.95, abs=1e-12)


def test_crossing_frequency_decreasing_exponential():
    curve = 0.4 + 2.0 * np.exp(-CENTERS / 1.2)
    f_true = 1.2 * math.log(2.0 / 0.6)  # 1.4448 Hz
    first, interp = crossing_frequency(curve, CENTERS)
    assert first == pytest.approx(1.5)
    c13, c15 = 0.4 + 2 * math.exp(-1.3 / 1.2), 0.4 + 2 * math.exp(-1.5 / 1.2)
    assert interp == pytest.approx(1.3 + (c13 - 1.0) * 0.2 / (c13 - c15), rel=1e-12)
    assert abs(interp - f_true) < 0.01
    # other level
    first2, _ = crossing_frequency(curve, CENTERS, level=0.5)
    assert 1.2 * math.log(2.0 / 0.1) == pytest.approx(3.595, abs=1e-3)  # true crossing
    assert first2 == pytest.approx(3.7)


def test_crossing_frequency_edge_cases():
    never = np.full(38, 1.5)
    f, fi = crossing_frequency(never, CENTERS)
    assert math.isnan(f) and math.isnan(fi)
    below = np.full(38, 0.5)
    f, fi = crossing_frequency(below, CENTERS)
    assert f == pytest.approx(0.5) and math.isnan(fi)
    # the human curve crosses the CoM height in the paper's 1.2-2.6 Hz range
    f, fi = crossing_frequency(HUMAN, CENTERS)
    assert 1.2 < fi < f < 2.6


def test_crossing_frequency_of_a_stack_of_lines_is_exact():
    """A straight line 1 + s (f0 - f) crosses 1 at f0 exactly, whatever the band it falls in; each row of a
    stack gets its own crossing."""
    f0 = np.linspace(0.61, 7.7, 40)
    curves = 1.0 + 0.3 * (f0[:, None] - CENTERS[None, :])
    first, interp = crossing_frequency(curves, CENTERS)
    np.testing.assert_allclose(interp, f0, rtol=0, atol=1e-12)
    # the first band below: the smallest centre above f0
    np.testing.assert_array_equal(first, [CENTERS[CENTERS > x][0] for x in f0])


def test_crossing_frequency_of_a_stack_is_that_of_each_row_and_has_nan_cases():
    rng = np.random.default_rng(1)
    curves = np.vstack([HUMAN + rng.normal(0, 0.05, HUMAN.size) for _ in range(30)])
    first, interp = crossing_frequency(curves, CENTERS)
    rows = [crossing_frequency(c, CENTERS) for c in curves]
    np.testing.assert_array_equal(first, [r[0] for r in rows])
    np.testing.assert_array_equal(interp, [r[1] for r in rows])
    first, interp = crossing_frequency(np.stack([np.full(38, 1.2), np.full(38, 0.8)]), CENTERS)
    assert np.isnan(first[0]) and np.isnan(interp[0])  # never below
    assert first[1] == CENTERS[0] and np.isnan(interp[1])  # starts below: no band above to interpolate from


def _synthetic_curve():
    """A curve crossing 1 at exactly 1.95 Hz (linear there), flat at 0.45 above 3 Hz, and
    planted differences from the human curve: +0.1 on the 7 low-window bands 1.3 ... 2.5
    except 1.9 Hz (+0.17), -0.05 on the 25 high-window bands except 7.9 Hz (+0.2)."""
    f = CENTERS
    curve = np.where(f < 3.0 - 1e-9, 1.0 + 0.8 * (1.95 - f), 0.45)
    human = curve.copy()
    low = [1.3, 1.5, 1.7, 1.9, 2.1, 2.3, 2.5]
    d_low = np.array([0.1, 0.1, 0.1, 0.17, 0.1, 0.1, 0.1])
    high = np.round(3.1 + 0.2 * np.arange(25), 9)
    d_high = np.full(25, -0.05)
    d_high[-1] = 0.2
    for fs_, ds in ((low, d_low), (high, d_high)):
        for fc, d in zip(fs_, ds):
            human[np.isclose(f, fc)] = curve[np.isclose(f, fc)] - d  # sim - human = d
    return curve, human, d_low, d_high


def test_compare_curve_on_planted_curve():
    curve, human, d_low, d_high = _synthetic_curve()
    row = compare_curve(curve, human, CENTERS, COMP)
    t6, t24 = sps.t.ppf(0.975, 6), sps.t.ppf(0.975, 24)
    assert row["diff_low_mean"] == pytest.approx(d_low.mean(), rel=1e-12)  # 0.11
    assert row["diff_low_mean"] == pytest.approx(0.11, abs=1e-12)
    assert row["diff_low_ci95"] == pytest.approx(t6 * d_low.std(ddof=1) / math.sqrt(7), rel=1e-10)
    assert row["diff_high_mean"] == pytest.approx((24 * -0.05 + 0.2) / 25, rel=1e-12)  # -0.04
    assert row["diff_high_ci95"] == pytest.approx(t24 * d_high.std(ddof=1) / 5, rel=1e-10)
    assert row["asymptote_mean"] == pytest.approx(0.45, abs=1e-14)
    assert row["asymptote_ci95"] == pytest.approx(0.0, abs=1e-14)  # flat curve: no spread
    assert row["crossing_hz"] == pytest.approx(2.1)
    assert row["crossing_interp_hz"] == pytest.approx(1.95, abs=1e-12)
    # the other sign and the normal CI rule
    other = compare_curve(curve, human, CENTERS, {**COMP, "sign": "human_minus_sim", "ci_method": "normal"})
    assert other["diff_low_mean"] == pytest.approx(-0.11, abs=1e-12)
    assert other["diff_high_mean"] == pytest.approx(0.04, abs=1e-12)
    assert other["diff_low_ci95"] == pytest.approx(sps.norm.ppf(0.975) * d_low.std(ddof=1) / math.sqrt(7), rel=1e-10)
    # without a human curve the differences are NaN, the curve's own metrics remain
    alone = compare_curve(curve, None, CENTERS, COMP)
    assert all(math.isnan(alone[k]) for k in ("diff_low_mean", "diff_low_ci95", "diff_high_mean", "diff_high_ci95"))
    assert alone["asymptote_mean"] == row["asymptote_mean"] and alone["crossing_hz"] == row["crossing_hz"]
    # other windows
    narrow = compare_curve(curve, human, CENTERS, {**COMP, "low_window": [1.6, 2.0], "high_window": [7.6, 8.0]})
    assert narrow["diff_low_mean"] == pytest.approx((0.1 + 0.17) / 2, abs=1e-12)  # 1.7 and 1.9 Hz
    assert narrow["diff_high_mean"] == pytest.approx((-0.05 + 0.2) / 2, abs=1e-12)  # 7.7 and 7.9 Hz


def test_compare_curve_human_row():
    row = compare_curve(HUMAN, None, CENTERS, COMP)
    assert round(row["asymptote_mean"], 3) == 0.479
    assert 1.2 < row["crossing_interp_hz"] < row["crossing_hz"] < 2.6
