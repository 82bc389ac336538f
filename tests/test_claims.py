"""Tests of dipbalance.claims (and its workflow adapter) on synthetic data only.

The synthetic study is built so that every claimed quantity is known by
construction: each set's mean curve is the human curve plus fixed offsets
(its per-trial noise comes in +/- pairs, so the mean over trials is exactly
the designed curve), which puts the paper's numbers exactly where the paper
says they are.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pandas as pd
import pytest
from human_reference import CENTERS, COMPARISON, HUMAN
from report_helpers import file_access

from dipbalance.claims import (
    CLAIMS,
    CSV_COLUMNS,
    Bounds,
    Context,
    Measure,
    Settings,
    SinglePendulum,
    Study,
    TrialSet,
    compare_replicates,
    evaluate,
    judge,
    load_paper,
)
from dipbalance.claims.claims import linear_slope, window_mean
from dipbalance.claims.evidence import (
    _resampled_curves,
    bootstrap_evidence,
    closed_form_evidence,
    set_generator,
    trial_curves,
)
from dipbalance.core.stats import band_stats, compare_curve, crossing_frequency
from dipbalance.core.study import pset_id
from dipbalance.report.reproduction import render_markdown

LOW = (CENTERS > 1.2 + 1e-9) & (CENTERS < 2.6 - 1e-9)
HIGH = (CENTERS > 3.0 + 1e-9) & (CENTERS < 8.0 - 1e-9)
BEST = (1e6, 0.3, 0.9)
MODELS = ("table1", "authors_code")


def report_section(**kw) -> dict:
    """The config's ``report`` section as the workflow passes it: ``kw`` with the schema's defaults filled in."""
    from pathlib import Path

    from dipbalance.pipeline.config import load_schema, normalise_config

    schema = load_schema(Path(__file__).parents[1] / "workflow" / "schemas" / "config.schema.yaml")
    return normalise_config({"report": kw}, schema)["report"]


def settings(**kw) -> Settings:
    """Settings from the schema's defaults; ``kw`` overrides fields."""
    from dataclasses import replace

    return replace(Settings.from_mapping(report_section()), **kw)


FAST = settings(bootstrap=400, bootstrap_seed=11)


def designed(low=0.0, high=0.0, extra=None, curve=None):
    """Human curve + ``low`` over 1.3-2.5 Hz + ``high`` over 3.1-7.9 Hz (+ ``extra``: {band: offset})."""
    y = HUMAN.copy() if curve is None else np.asarray(curve, dtype=float).copy()
    if curve is None:
        y[LOW] += low
        y[HIGH] += high
    for f, d in (extra or {}).items():
        y[np.isclose(CENTERS, f)] += d
    return y


def paired_trials(curve, rng, sd=0.04, n=40):
    """``n`` trials whose mean is exactly ``curve``: noise in +/- pairs."""
    e = rng.normal(0.0, sd, size=(n // 2, len(curve)))
    return curve + np.vstack([e, -e])


# (alpha, beta, sigma_r) -> designed mean curve: the paper's numbers, by construction
PAPER_CURVES = {
    (1e6, 0.3, 0.9): designed(-0.101, -0.011),  # best fit: crossing 1.5 Hz, asymptote 0.468
    (1e4, 0.3, 0.9): designed(curve=np.where(CENTERS < 3.8, 1.2, 0.9) - 0.01 * CENTERS),  # crossing 3.9 Hz
    (1e-4, 0.3, 0.9): designed(-0.3, 0.1),
    (1e6, 1.0, 0.9): designed(-0.282, -0.05, {1.1: -0.4}),  # crossing 1.1 Hz, |low| + 0.181
    (1e6, 2.0, 0.9): designed(-0.35, -0.06, {1.1: -0.4}),
    (1e6, 0.2, 0.9): designed(-0.024, -0.113),  # smallest |low| 0.024; |high| + 0.102
    (1e6, 0.1, 0.9): designed(-0.05, -0.303),  # |high| + 0.292
    (1e6, 0.3, 2.0): designed(-0.101, 0.245),  # diff_high 0.245 (+54.7 %)
    (1e6, 0.3, 0.5): designed(-0.101, -0.154),  # diff_high -0.154 (-30.6 %)
    (1e6, 0.3, 0.7): designed(curve=np.where(CENTERS < 3.0, HUMAN, 0.02)),  # below the sigma_r bounds
    (1e6, 0.3, 1.2): designed(curve=0.5 + 0.05 * CENTERS),  # increasing: not "decreasing"
}
C_SINGLE = 0.9


def make_study(
    curves=PAPER_CURVES, models=MODELS, seed=1, sd=0.04, n=40, outlier_sd=None, com=(0.965, 0.968), paired=True
):
    """The synthetic study; ``paired=False``: independent noise (the mean over trials varies from run to run)."""
    rng = np.random.default_rng(seed)
    sets = []
    for body in models:
        for (a, b, s), cf in curves.items():
            x = paired_trials(cf, rng, sd, n) if paired else cf + rng.normal(0.0, sd, size=(n, cf.size))
            sets.append(TrialSet(pset_id(body, a, b, s), body, a, b, s, x, cf, com, 0.967))
    f = np.round(np.arange(0.2, 8.0001, 0.05), 9)
    bounds = {(m, 1e6, 0.3): Bounds(f, np.full(f.size, 0.1), np.full(f.size, 0.95)) for m in models}
    ip = C_SINGLE + 0.1 + 1.0 / CENTERS**2
    single = SinglePendulum(
        C_SINGLE,
        1.05,
        np.array([1.0, 1e6]),
        CENTERS,
        np.vstack([ip, ip + 0.05]),
        np.full((2, CENTERS.size), 0.002),
        f,
        C_SINGLE + 0.1 + 1.0 / f**2,
    )
    return Study(CENTERS, HUMAN, tuple(sets), bounds, single, outlier_sd)


@pytest.fixture(scope="module")
def study():
    return make_study()


@pytest.fixture(scope="module")
def ctx():
    return Context.from_config(COMPARISON, dict(zip(("alpha", "beta", "sigma_r"), BEST, strict=True)))


@pytest.fixture(scope="module")
def rows(study, ctx):
    return evaluate(study, ctx, FAST, MODELS)


def row(rows, claim, quantity, body="table1"):
    hit = [r for r in rows if r.claim == claim and r.quantity == quantity and r.body_model == body]
    assert len(hit) == 1, (claim, quantity, body, [(r.claim, r.quantity) for r in rows])
    return hit[0]


# --------------------------------------------------------------------------- the paper's numbers


def test_paper_json_has_every_claim_with_its_source():
    p = load_paper()
    assert sorted(int(k) for k in p["claims"]) == list(range(1, 14))
    for k, entries in p["claims"].items():
        for name, e in entries.items():
            assert e.get("where"), (k, name)
    assert p["claims"]["3"]["sim_asymptote"]["value"] == 0.468
    assert p["design"]["trials_per_set"]["value"] == 40


def test_claim_table_is_one_registry_of_13():
    assert [c.number for c in CLAIMS] == list(range(1, 14))
    assert len({c.evaluate for c in CLAIMS}) == 13


# --------------------------------------------------------------------------- bootstrap machinery


def test_bootstrap_se_of_a_mean_of_normals_is_the_textbook_se():
    """Bootstrap SD of a band mean of n normals: s*sqrt((n-1)/n)/sqrt(n) within its own MC error."""
    n, B, sigma = 40, 4000, 0.2
    rng = np.random.default_rng(3)
    x = rng.normal(1.0, sigma, size=(n, 38))
    ev = bootstrap_evidence(Study(CENTERS, HUMAN, (TrialSet("s", "table1", 1.0, 1.0, 1.0, x),)), B, seed=5)
    boot_sd = ev.curves["s"].mean[1:].std(axis=0, ddof=1)
    plug_in = x.std(axis=0, ddof=1) * math.sqrt((n - 1) / n) / math.sqrt(n)
    mc = 1 / math.sqrt(2 * (B - 1))  # relative SD of an SD estimated from B replicates
    rel = boot_sd / plug_in - 1
    assert np.all(np.abs(rel) < 5 * mc)
    assert abs(rel.mean()) < 5 * mc / math.sqrt(38)
    # against sigma/sqrt(n) itself: add the sampling error of s^2 (38 independent bands, n - 1 df each)
    ratio = np.mean(boot_sd**2) / (sigma**2 / n)
    tol = 4 * math.sqrt(2 / (38 * (n - 1)) + 2 * mc**2 / 38)
    assert abs(ratio - (n - 1) / n) < tol


def test_bootstrap_se_of_the_asymptote_is_the_textbook_se():
    """The asymptote (mean over 25 bands of the mean curve) is a mean of per-trial window means."""
    n, B = 40, 4000
    rng = np.random.default_rng(4)
    x = rng.normal(0.5, 0.1, size=(n, 38)) + rng.normal(0, 0.05, size=(n, 1))  # correlated across bands
    ev = bootstrap_evidence(Study(CENTERS, HUMAN, (TrialSet("s", "table1", 1.0, 1.0, 1.0, x),)), B, seed=6)
    a = window_mean(ev.curves["s"].mean, CENTERS, (3.0, 8.0))
    per_trial = x[:, HIGH].mean(axis=1)
    textbook = per_trial.std(ddof=1) * math.sqrt((n - 1) / n) / math.sqrt(n)
    assert a[1:].std(ddof=1) == pytest.approx(textbook, rel=5 / math.sqrt(2 * (B - 1)))
    assert a[0] == pytest.approx(per_trial.mean(), rel=1e-12)


def test_fast_and_general_resampling_agree():
    rng = np.random.default_rng(7)
    x = rng.normal(1.0, 0.2, size=(12, 38))
    fast = _resampled_curves(x, 300, set_generator(9, "k"), None)
    idx = set_generator(9, "k").integers(0, 12, size=(300, 12))
    slow = trial_curves(x[idx])
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("outlier_sd", [None, 2.0])
def test_row_zero_is_the_band_statistics_of_the_data(outlier_sd):
    rng = np.random.default_rng(8)
    x = rng.normal(1.05, 0.2, size=(40, 38))
    x[3, 4] = np.nan
    x[5, 6] = 3.0
    ev = bootstrap_evidence(
        Study(CENTERS, HUMAN, (TrialSet("s", "table1", 1.0, 1.0, 1.0, x),), outlier_sd=outlier_sd), 50, seed=1
    )
    bs = band_stats(x, 1.0, outlier_sd)
    c = ev.curves["s"]
    np.testing.assert_allclose(c.mean[0], bs.mean, rtol=1e-13)
    np.testing.assert_allclose(c.sd[0], bs.sd, rtol=1e-12)
    np.testing.assert_array_equal(c.n[0], bs.n)
    np.testing.assert_allclose(c.p_value()[0], bs.p_value, rtol=1e-8)
    np.testing.assert_allclose(c.ci_half(0.95)[0], bs.ci_high - bs.mean, rtol=1e-10)


def test_bootstrap_is_seeded_and_a_sets_replicates_do_not_depend_on_other_sets(study):
    one = bootstrap_evidence(study, 100, seed=3)
    again = bootstrap_evidence(study, 100, seed=3)
    other = bootstrap_evidence(study, 100, seed=4)
    alone = bootstrap_evidence(Study(CENTERS, HUMAN, study.sets[:1]), 100, seed=3)
    pid = study.sets[0].pset
    np.testing.assert_array_equal(one.curves[pid].mean, again.curves[pid].mean)
    np.testing.assert_array_equal(one.curves[pid].mean, alone.curves[pid].mean)
    assert not np.array_equal(one.curves[pid].mean[1:], other.curves[pid].mean[1:])
    np.testing.assert_array_equal(one.curves[pid].mean[0], other.curves[pid].mean[0])


def test_vectorised_curve_quantities_match_core_stats():
    rng = np.random.default_rng(2)
    curves = 1.6 - 0.3 * CENTERS + rng.normal(0, 0.05, size=(20, 38))
    for y in curves:
        row_ = compare_curve(y, HUMAN, CENTERS, COMPARISON)
        assert crossing_frequency(y[None], CENTERS)[0][0] == pytest.approx(crossing_frequency(y, CENTERS)[0])
        assert window_mean(y[None], CENTERS, (3.0, 8.0))[0] == pytest.approx(row_["asymptote_mean"], rel=1e-13)
        assert linear_slope(y[None], CENTERS)[0] == pytest.approx(np.polyfit(CENTERS, y, 1)[0], rel=1e-10)
    assert math.isnan(crossing_frequency((CENTERS * 0 + 2.0)[None], CENTERS)[0][0])


# --------------------------------------------------------------------------- each claim, known by construction


def _interp(key, band: float) -> float:
    """Interpolated crossing of a designed curve whose first band below 1 is centred at ``band``: between the
    two bands around it, by hand."""
    c = PAPER_CURVES[key]
    i = int(np.flatnonzero(np.isclose(CENTERS, band))[0])
    assert c[i] < 1 <= c[i - 1]
    return CENTERS[i - 1] + (c[i - 1] - 1) / (c[i - 1] - c[i]) * 0.2


def test_claim_values_known_by_construction(rows):
    expect = {
        (3, "asymptote"): HUMAN[HIGH].mean() - 0.011,
        (4, "diff_low"): -0.101,
        (4, "diff_high"): -0.011,
        (5, "significant_bands"): 38,
        (6, "crossing_hz alpha=10000"): _interp((1e4, 0.3, 0.9), 3.9),
        (6, "crossing_hz alpha=1e+06"): _interp(BEST, 1.5),
        (7, "crossing_hz beta=1"): _interp((1e6, 1.0, 0.9), 1.1),
        (7, "crossing_hz beta=0.3"): _interp(BEST, 1.5),
        (8, "best_beta_low"): 0.2,
        (8, "abs_diff_low beta=0.2"): 0.024,
        (8, "worsen_high beta=0.2"): 0.102,
        (8, "worsen_high beta=0.1"): 0.292,
        (8, "worsen_low beta=1"): 0.181,
        (9, "asymptote_change sigma_r=2"): (HUMAN[HIGH].mean() + 0.245) / (HUMAN[HIGH].mean() - 0.011) - 1,
        (9, "asymptote_change sigma_r=0.5"): (HUMAN[HIGH].mean() - 0.154) / (HUMAN[HIGH].mean() - 0.011) - 1,
        (10, "diff_high sigma_r=2"): 0.245,
        (10, "diff_high sigma_r=0.5"): -0.154,
        (10, "diff_high sigma_r=0.9"): -0.011,
        (11, "min_ip_minus_c_m"): 0.1 + 1 / 7.9**2,
        (12, "max_bound_ratio"): 0.95,
        (12, "curves_inside_bounds"): 4,
        (13, "decreasing_sets"): len(PAPER_CURVES) - 1,
        (1, "com_z_min"): 0.965,
        (1, "com_z_max"): 0.968,
        (2, "asymptote"): HUMAN[HIGH].mean(),
    }
    for body in MODELS:
        for (c, q), v in expect.items():
            r = row(rows, c, q, body)
            assert r.ours == pytest.approx(v, abs=1e-12), (c, q)
            # the closed form is the designed curve: the same value
            if c not in (1, 11):
                assert r.closed_form == pytest.approx(v, abs=1e-12), (c, q)
    assert row(rows, 12, "curves_inside_bounds").paper == 5
    assert row(rows, 13, "decreasing_sets").paper == len(PAPER_CURVES)


def test_paper_numbers_placed_exactly_are_reproduced(rows):
    """Every number placed where the paper prints it gets outcome reproduced (the previous verdict too), except
    the designed failures: one σr curve outside the bounds and one increasing set (the closed form fails too:
    differs), and α 1e-4, whose designed curve does not cross near the misprint reading's 3.9 Hz."""
    failures = {"curves_inside_bounds", "decreasing_sets", "crossing_hz alpha=0.0001"}
    for r in rows:
        want = "differs" if r.quantity in failures else "reproduced"
        assert r.outcome == want, (r.claim, r.quantity, r.body_model, r.ours, r.paper_reading, r.p_tost)
        # previous rule: 54.7 % is not 55 %; it judged no paper value at α 1e-4
        previous = "n/a" if r.quantity == "crossing_hz alpha=0.0001" else want
        assert r.verdict == previous or r.claim == 9, (r.claim, r.quantity)
        assert r.agreement_kind == "bootstrap" and r.margin == r.margin or r.quantity_kind == "category"
    assert row(rows, 2, "asymptote").outcome == "reproduced"  # the real human curve: 0.479


def test_each_distinct_quantity_is_judged_once(rows):
    """Claim 3's asymptote, claim 4's and claim 10's (σr 0.9) 3-8 Hz differences differ by a constant: judged
    once, at claim 3; the best fit's crossing in claims 6 and 7 likewise. Holm runs over the rest."""
    for body in MODELS:
        assert row(rows, 4, "diff_high", body).restates == "claim 3 asymptote"
        assert row(rows, 10, "diff_high sigma_r=0.9", body).restates == "claim 3 asymptote"
        assert row(rows, 7, "crossing_hz beta=0.3", body).restates == "claim 6 crossing_hz alpha=1e+06"
        assert row(rows, 10, "diff_high sigma_r=2", body).restates == ""  # another set
        assert row(rows, 9, "asymptote_change sigma_r=2", body).restates == ""  # a ratio: not a shift
        for c, q in ((4, "diff_high"), (7, "crossing_hz beta=0.3")):
            assert math.isnan(row(rows, c, q, body).holm_p)
        assert row(rows, 4, "diff_high", body).stability == row(rows, 3, "asymptote", body).stability
    family = [r for r in rows if math.isfinite(r.holm_p)]
    assert all(r.quantity_kind == "continuous" and not r.restates for r in family)
    n = len(family)
    assert n == sum(1 for r in rows if r.quantity_kind == "continuous" and not r.restates and math.isfinite(r.p))
    low = min(family, key=lambda r: r.p)
    assert low.holm_p == pytest.approx(min(1.0, n * low.p), rel=1e-12)


def test_three_outcomes_from_the_margin_and_holm():
    """Equivalent within the margin: reproduced; far outside with a small SE: differs; a difference the SE cannot
    place (or a significant one inside the margin): inconclusive."""
    from dipbalance.claims.outcome import assess, outcome_of

    rng = np.random.default_rng(0)

    def out(shift, sd, factor=1.0):
        m = Measure("q", np.r_[0.5 + shift, 0.5 + shift + rng.normal(0, sd, 2000)], paper=0.5)
        a = assess(m, 0.5 + shift, sd, sd, math.nan, 0.02, 0.2)
        return str(outcome_of(a, m, [0.5 + shift], factor, 0.05)[0]), a

    assert out(0.012, 0.002)[0] == "reproduced"  # 0.012 + 1.645 * 0.0028 < 0.02
    assert out(0.05, 0.002)[0] == "differs"
    assert out(0.03, 0.02)[0] == "inconclusive"  # outside the margin, but the SE covers it
    assert out(0.019, 0.004)[0] == "inconclusive"  # significant (z 3.4) but inside the margin
    assert out(0.05, 0.012, factor=1.0)[0] == "differs"  # p 0.003
    assert out(0.05, 0.012, factor=40.0)[0] == "inconclusive"  # not after a family of 40
    _, a = out(0.0, 0.004)
    assert a.se == pytest.approx(math.hypot(0.004, math.hypot(0.004, 0.001 / math.sqrt(12))))  # + resolution


def test_crossing_is_read_continuously_with_the_band_resolution(rows):
    """The paper's 1.5 Hz (the first band below 1) is read as 1.4 Hz ± 0.2/√12; ours is interpolated."""
    r = row(rows, 6, "crossing_hz alpha=1e+06")
    assert r.paper == 1.5 and r.paper_reading == pytest.approx(1.4)
    assert r.paper_se >= 0.2 / math.sqrt(12) and r.margin == 0.2
    assert r.ours == pytest.approx(_interp(BEST, 1.5)) and r.quantity_kind == "continuous"
    assert "first band below 1: 1.5 Hz" in r.note


def test_misprint_row_gives_the_closed_form_evidence(rows):
    r = row(rows, 6, "crossing_hz alpha=0.0001")
    assert r.paper == 3.9 and "likely misprint" in r.note
    assert f"closed form at α 0.0001 {r.closed_form:.2f} Hz" in r.note and "α 10000" in r.note


def test_com_tolerance_is_measured_from_the_upright_height(ctx):
    """4.5 mm below the upright 0.967 m is within 5 mm (but 7.5 mm below the paper's rounded 0.97)."""
    rs = evaluate(make_study(models=("table1",), com=(0.9625, 0.968)), ctx, FAST, ("table1",), CLAIMS[0:1])
    r = row(rs, 1, "com_z_min")
    assert r.paper_reading == pytest.approx(0.967) and r.outcome == "reproduced"
    assert r.verdict == "differs"  # the previous rule measured from 0.97
    assert "-4.5 mm from the upright 0.9670 m" in r.finding and math.isnan(r.z)


def test_settings_come_from_the_schema_filled_section():
    s = settings()
    assert (s.level, s.margin_ip_ratio, s.margin_crossing_hz) == (0.05, 0.02, 0.2)
    with pytest.raises(KeyError):
        Settings.from_mapping({"bootstrap": 100})  # no silent defaults in code


def test_z_is_the_difference_over_both_studies_mc_error(rows):
    r = row(rows, 9, "asymptote_change sigma_r=0.5")
    # 40 trials, as the paper: its Monte Carlo SE is ours; its printed resolution (whole percent) adds 0.01/sqrt(12)
    assert r.paper_se == pytest.approx(math.hypot(r.mc_se, 0.01 / math.sqrt(12)), rel=1e-12)
    assert r.z == pytest.approx((r.ours - r.paper) / math.hypot(r.mc_se, r.paper_se), rel=1e-12)
    assert r.p == pytest.approx(2 * (1 - 0.5 * (1 + math.erf(abs(r.z) / math.sqrt(2)))), rel=1e-9)
    assert r.paper_pm != r.paper_pm or r.paper_pm > 0  # NaN or the paper's own ±


def test_paper_se_scales_to_the_papers_trial_count():
    m = Measure("q", np.r_[1.0, np.random.default_rng(0).normal(1.0, 0.1, 4000)], paper=1.0)
    at40 = judge(m, FAST, n_trials=40)
    at10 = judge(m, FAST, n_trials=10)
    assert at40.paper_se == pytest.approx(at40.mc_se)
    assert at10.paper_se == pytest.approx(at10.mc_se / 2)  # sqrt(10 / 40)


def test_sign_is_judged_not_either(study, ctx):
    """A best fit 0.101 *above* the human curve does not reproduce the paper's 0.101 (simulation - human -0.101)."""
    flipped = dict(PAPER_CURVES)
    flipped[BEST] = designed(+0.101, +0.011)
    rs = evaluate(make_study(flipped, ("table1",)), ctx, FAST, ("table1",), CLAIMS[3:4])
    assert {r.quantity: r.verdict for r in rs} == {"diff_low": "differs", "diff_high": "differs"}
    # the config's other sign convention flips the paper's value with ours
    ctx2 = Context.from_config({**COMPARISON, "sign": "human_minus_sim"}, ctx.best_fit)
    rs2 = evaluate(make_study(models=("table1",)), ctx2, FAST, ("table1",), CLAIMS[3:4])
    assert {r.quantity: (round(r.paper, 3), round(r.ours, 3), r.verdict) for r in rs2} == {
        "diff_low": (0.101, 0.101, "reproduced"),
        "diff_high": (0.011, 0.011, "reproduced"),
    }


def test_missing_set_is_not_applicable(ctx):
    curves = {k: v for k, v in PAPER_CURVES.items() if k != (1e4, 0.3, 0.9)}
    rs = evaluate(make_study(curves, ("table1",)), ctx, FAST, ("table1",), CLAIMS[5:6])
    r = row(rs, 6, "crossing_hz alpha=10000")
    assert r.verdict == "n/a" and "not run" in r.note


def test_a_band_at_the_com_is_not_significant_and_decides_the_verdict(ctx):
    curves = dict(PAPER_CURVES)
    best = designed(-0.101, -0.011)
    best[np.isclose(CENTERS, 1.5)] = 1.003  # 0.5 SE above the CoM at 40 trials
    curves[BEST] = best
    st = make_study(curves, ("table1",), sd=0.04)
    r = row(
        evaluate(st, ctx, settings(bootstrap=400, bootstrap_seed=2, stability=0.999), ("table1",), CLAIMS[4:5]),
        5,
        "significant_bands",
    )
    assert r.ours == 37
    assert r.closed_form == 38  # infinitely many trials: significant
    assert r.verdict == "differs"  # the previous rule
    # a category: no z; the exception named; finite-trial noise (the closed form holds): inconclusive
    assert r.outcome == "inconclusive" and math.isnan(r.z) and r.quantity_kind == "category"
    assert r.finding.startswith("37 of 38 significant; not significant: 1.5 Hz (p 0.")
    assert r.seed_dependent  # (stability threshold raised to 99.9 %)
    assert r.decides.startswith("1.5 Hz significant in") and ";" not in r.decides


def test_stability_near_the_boundary_is_seed_dependent():
    rng = np.random.default_rng(1)
    boot = rng.normal(0.0, 1.0, 4000)
    se = boot.std(ddof=1)
    on_edge = judge(Measure("q", np.r_[0.0, boot], paper=1.96 * math.sqrt(2) * se), FAST)
    far = judge(Measure("q", np.r_[0.0, boot], paper=10 * se), FAST)
    near = judge(Measure("q", np.r_[0.0, boot], paper=0.1 * se), FAST)
    assert 0.3 < on_edge.stability < 0.7 and on_edge.seed_dependent and "itself" in on_edge.decides
    assert far.verdict == "differs" and far.stability > 0.99 and not far.seed_dependent
    assert near.verdict == "reproduced" and near.stability > 0.99


def test_category_and_property_rules():
    cat = judge(
        Measure(
            "b", np.r_[0.2, np.repeat([0.2, 0.3], [300, 100])], paper=0.2, rule="category", discrete=True, decimals=1
        ),
        FAST,
    )
    assert (cat.verdict, cat.p, cat.stability) == ("reproduced", 0.75, 0.75) and cat.seed_dependent
    assert "0.2 in 75 %" in cat.decides
    above = judge(
        Measure("m", np.r_[0.1, np.full(100, 0.1) + np.linspace(-0.01, 0.01, 100)], rule="above", threshold=0.0), FAST
    )
    assert above.verdict == "reproduced" and above.z > 10
    within = judge(Measure("h", np.array([0.962]), paper=0.97, rule="within", threshold=0.005, mc="unavailable"), FAST)
    assert within.verdict == "differs" and math.isnan(within.mc_se) and math.isnan(within.stability)


def test_closed_form_evidence_has_no_sampling_error(study):
    cf = closed_form_evidence(study)
    c = cf.curves[study.sets[0].pset]
    assert c.exact and c.mean.shape == (1, 38)
    assert np.all(c.p_value() == 0.0) and np.all(c.ci_half() == 0.0)


# --------------------------------------------------------------------------- true replicates


def test_true_replicates_agree_with_the_bootstrap(ctx):
    base = make_study(models=("table1",), sd=0.05, seed=10, paired=False)
    runs = {"main": base.sets}
    for k in range(29):
        runs[k] = make_study(models=("table1",), sd=0.05, seed=100 + k, paired=False).sets
    rows_ = evaluate(base, ctx, settings(bootstrap=1000, bootstrap_seed=3), ("table1",))
    reps = compare_replicates(base, runs, rows_, ctx, settings(bootstrap=1000, bootstrap_seed=3), ("table1",))
    by = {(r.claim, r.quantity): r for r in reps}
    for key in [(3, "asymptote"), (4, "diff_low"), (4, "diff_high"), (10, "diff_high sigma_r=2")]:
        r = by[key]
        assert r.n_runs == 30 and r.consistent == "yes", r
        assert 0.6 < r.sd_over_se < 1.5
    assert by[(5, "significant_bands")].consistent == "discrete"  # a count
    assert by[(6, "crossing_hz alpha=10000")].consistent != "discrete"  # the interpolated crossing is continuous
    # runs with three times the noise: the bootstrap of the main run underestimates their spread
    noisy = {
        "main": base.sets,
        **{k: make_study(models=("table1",), sd=0.15, seed=200 + k, paired=False).sets for k in range(9)},
    }
    bad = {
        (r.claim, r.quantity): r
        for r in compare_replicates(base, noisy, rows_, ctx, settings(bootstrap=1000, bootstrap_seed=3), ("table1",))
    }
    assert bad[(3, "asymptote")].consistent == "no"


# --------------------------------------------------------------------------- report and speed


def test_markdown_has_every_claim_and_body_model(rows, ctx):
    md = render_markdown(rows, ctx, FAST, MODELS)
    table = [
        line
        for line in md.splitlines()
        if line.startswith("| ") and " | table1 | " in line or " | authors_code | " in line
    ]
    for c in range(1, 14):
        for m in MODELS:
            assert any(line.startswith(f"| {c} | {m} |") for line in table), (c, m)
    for word in (
        "## Headline",
        "closed form",
        "Monte Carlo SE",
        "Bootstrap agreement",
        "seed-dependent",
        "Holm",
        "TOST",
        "## What changed from the previous verdicts",
        "Bootstrap distributions",
        "Signs, as judged",
        "mean difference 1.2–2.6 Hz, simulation − human (`diff_low`)",
    ):
        assert word in md, word
    head = md.split("## Headline", 1)[1].split("\n## ", 1)[0]
    distinct = [r for r in rows if not r.restates and r.outcome != "n/a"]
    n = {o: sum(r.outcome == o for r in distinct) for o in ("reproduced", "differs", "inconclusive")}
    assert (
        f"{len(distinct)} distinct claimed quantities judged: {n['reproduced']} reproduced, {n['differs']} differ, "
        f"{n['inconclusive']} inconclusive"
    ) in head
    assert n["differs"] == 6  # 3 designed failures x 2 bodies
    # one kind of ± per table, said above it
    for title in ("## Results", "## The paper's printed ± (across bands)"):
        assert md.split(title, 1)[1].lstrip().startswith("± in this table:"), title
    # the human curve's own uncertainty: none in the source, said where the ± are explained
    assert "comes without a per-band spread" in md.split("## The paper's printed ± (across bands)", 1)[1]
    assert set(rows[0].csv()) == set(CSV_COLUMNS)


def test_markdown_opens_no_file(rows, ctx):
    expected = render_markdown(rows, ctx, FAST, MODELS)
    with file_access() as seen:
        md = render_markdown(rows, ctx, FAST, MODELS)
    assert not seen and md == expected


def test_forty_sets_two_thousand_replicates_in_well_under_a_minute(ctx):
    many = {(1e6, 0.3 + 0.01 * i, 0.9): designed(-0.1, -0.01 * i) for i in range(20)}
    many.update(PAPER_CURVES)
    st = make_study(many, MODELS)  # 62 sets
    t0 = time.process_time()
    rs = evaluate(st, ctx, settings(bootstrap=2000, bootstrap_seed=1), MODELS)
    dt = time.process_time() - t0
    assert len({r.claim for r in rs}) == 13
    assert dt < 30, f"{dt:.1f} s of CPU"


# --------------------------------------------------------------------------- the workflow adapter


def write_artifacts(tmp_path, st: Study):
    """The workflow's artifacts for a synthetic study, as the rules write them."""
    from dipbalance.io import write_table

    bands, summaries, comp = [], [], []
    tmp_path.mkdir(parents=True, exist_ok=True)
    human = tmp_path / "human.csv"
    human.write_text(
        "# synthetic copy\nf_center_hz,ip_ratio\n"
        + "".join(f"{f:g},{v}\n" for f, v in zip(CENTERS, HUMAN, strict=True))
    )
    curves = []
    for s in st.sets:
        n = s.n_trials
        base = {"pset": s.pset, "body_model": s.body_model, "alpha": s.alpha, "beta": s.beta, "sigma_r": s.sigma_r}
        df = pd.DataFrame(
            {
                **{k: [v] * (n * 38) for k, v in base.items()},
                "trial": np.repeat(np.arange(n), 38),
                "f_center_hz": np.tile(CENTERS, n),
                "ip_m": 0.967 * s.ratio.ravel(),
                "ip_ratio": s.ratio.ravel(),
                "com_height_m": 0.967,
            }
        )
        p = tmp_path / "ip" / s.pset / "bands.parquet"
        write_table(df, p)
        bands.append(p)
        bs = band_stats(s.ratio)
        summaries.append(
            pd.DataFrame(
                {
                    **base,
                    "f_center_hz": CENTERS,
                    "n_trials": bs.n,
                    "ip_ratio_mean": bs.mean,
                    "ip_ratio_sd": bs.sd,
                    "ip_ratio_ci95_low": bs.ci_low,
                    "ip_ratio_ci95_high": bs.ci_high,
                    "t_stat": bs.t_stat,
                    "p_value": bs.p_value,
                    "com_z_mean": 0.966,
                    "com_z_min": 0.965,
                    "com_z_max": 0.968,
                    "status": "ok",
                }
            )
        )
        comp.append({**base, **compare_curve(bs.mean, HUMAN, CENTERS, COMPARISON), "status": "ok"})
        curves.append(
            pd.DataFrame(
                {
                    **base,
                    "role": "set",
                    "kind": "band_weighted",
                    "f_hz": CENTERS,
                    "ip_m": 0.967 * s.closed_form,
                    "ip_ratio": s.closed_form,
                }
            )
        )
    for (body, a, b), bd in st.bounds.items():
        for role, v in (("bound_sigma_r_0", bd.sigma_r_0), ("bound_sigma_r_inf", bd.sigma_r_inf)):
            curves.append(
                pd.DataFrame(
                    {
                        "pset": "",
                        "body_model": body,
                        "alpha": a,
                        "beta": b,
                        "sigma_r": 0.0,
                        "role": role,
                        "kind": "pointwise",
                        "f_hz": bd.f_hz,
                        "ip_m": 0.967 * v,
                        "ip_ratio": v,
                    }
                )
            )
    sp = st.single
    app = [
        pd.DataFrame(
            {
                "kind": "simulated",
                "alpha": a,
                "f_hz": CENTERS,
                "ip_m": sp.ip_m[i],
                "ip_m_se": sp.ip_m_se[i],
                "ip_ratio": sp.ip_m[i] / sp.c,
                "n_trials": 8,
            }
        )
        for i, a in enumerate(sp.alphas)
    ]
    app.append(
        pd.DataFrame(
            {
                "kind": "closed_form",
                "alpha": np.nan,
                "f_hz": sp.closed_form_f_hz,
                "ip_m": sp.closed_form_ip_m,
                "ip_m_se": 0.0,
                "ip_ratio": sp.closed_form_ip_m / sp.c,
                "n_trials": 0,
            }
        )
    )
    paths = {
        "summary": tmp_path / "ip_summary.parquet",
        "curves": tmp_path / "ip_curves.parquet",
        "appendix1": tmp_path / "single.parquet",
        "comparison": tmp_path / "human_comparison.csv",
        "human": human,
    }
    write_table(pd.concat(summaries, ignore_index=True), paths["summary"])
    write_table(pd.concat(curves, ignore_index=True), paths["curves"])
    write_table(
        pd.concat(app, ignore_index=True),
        paths["appendix1"],
        metadata={"c": sp.c, "ip_high_frequency": sp.ip_high_frequency, "m": 70.0, "j": 1.0, "g": 9.81},
    )
    write_table(pd.DataFrame(comp), paths["comparison"])
    return paths, bands


def test_workflow_adapter_writes_report_and_claims_csv(tmp_path):
    from dipbalance.pipeline.job import Job
    from dipbalance.pipeline.report import reproduction_report

    st = make_study(models=("table1",))
    paths, bands = write_artifacts(tmp_path, st)
    rep_dir = tmp_path / "rep"
    rep_study = make_study(models=("table1",), seed=99, paired=False)
    rep_paths, rep_bands = write_artifacts(rep_dir, rep_study)
    out_md, out_csv, out_rep = tmp_path / "report" / "reproduction.md", tmp_path / "claims.csv", tmp_path / "rep.csv"
    params = {
        "analysis": {"f_min": 0.5, "f_max": 7.9, "f_step": 0.2, "outlier_sd": None},
        "comparison": COMPARISON,
        "figures": {"best_fit": {"alpha": 1e6, "beta": 0.3, "sigma_r": 0.9}},
        "fit": {"confirm": ["paper_procedure", "rmse"]},
        "report": report_section(bootstrap=200, bootstrap_seed=4, replicate_seeds=[7]),
    }
    inputs = {**paths, "bands": bands, "replicates": list(rep_bands)}
    rs = reproduction_report(Job(inputs, {"md": out_md, "claims": out_csv, "replicates": out_rep}, params))
    csv = pd.read_csv(out_csv)
    assert list(csv.columns) == list(CSV_COLUMNS)
    assert len(csv) == len(rs) and set(csv["claim"]) == set(range(1, 15)) - {14}
    assert set(csv["body_model"]) == {"table1"}
    assert row(rs, 3, "asymptote").ours == pytest.approx(HUMAN[HIGH].mean() - 0.011, abs=1e-12)
    md = out_md.read_text()
    assert "True replicates" in md and "## Results" in md
    assert len(pd.read_csv(out_rep)) > 10
    # with replicate runs the agreement is the share of runs (seeds) with the same outcome, beside their SD
    seeds = csv[csv["agreement_kind"] == "seeds"]
    reps = pd.read_csv(out_rep).set_index(["claim", "quantity"])
    assert len(seeds) > 10 and np.isfinite(seeds["seed_sd"]).all()
    for r in seeds.itertuples():
        assert r.stability == pytest.approx(reps.loc[(r.claim, r.quantity), "same_verdict"])
        assert r.seed_sd == pytest.approx(reps.loc[(r.claim, r.quantity), "replicate_sd"])
    assert set(csv["agreement_kind"]) == {"bootstrap", "seeds"}


def test_workflow_adapter_refuses_stale_bands(tmp_path):
    from dipbalance.core.errors import ArtifactError
    from dipbalance.io import write_table
    from dipbalance.pipeline.report import load_study

    st = make_study(models=("table1",))
    paths, bands = write_artifacts(tmp_path, st)
    df = pd.read_parquet(bands[0])
    df["ip_ratio"] += 0.01
    write_table(df, bands[0])
    with pytest.raises(ArtifactError, match="different runs"):
        load_study(
            paths["summary"],
            paths["curves"],
            paths["appendix1"],
            paths["human"],
            bands,
            {"f_min": 0.5, "f_max": 7.9, "f_step": 0.2, "outlier_sd": None},
        )


def test_paper_json_is_valid_json_package_data():
    from importlib import resources

    text = resources.files("dipbalance.claims").joinpath("paper.json").read_text()
    assert json.loads(text)["sign_convention"] == "sim_minus_human"


def test_restatements_keep_replicates_without_a_value_aligned():
    from dipbalance.claims.outcome import restatements

    v = np.r_[1.4, np.linspace(1.2, 1.6, 20), np.nan]
    keys = [("t", ("s",)), ("t", ("s",)), ("t", ("s",)), ("t", ("other",))]
    vals = [v, 0.479 - v, np.r_[v[:-1], 1.5], v]
    assert restatements(keys, vals) == {1: 0}  # NaN where the first has NaN; not a shift; not the same sets
