"""Tests of the test-retest reliability study (dipbalance.core.reliability, core.sway, fit.reliability,
pipeline.reliability): the ICCs against Shrout & Fleiss' (1979) worked example, Spearman-Brown and the MDC
against their defining properties and closed forms, the bootstrap intervals' coverage on simulated data with a
known ICC, the mean CoP velocity of signals with a known path, per-record fits of closed-form curves with known
parameters, the tables on simulated records with a known ICC, bad input named in one line; and (marker workflow)
the tiny study's artifacts."""

from __future__ import annotations

import contextlib
import copy
import math

import numpy as np
import pandas as pd
import pytest
import yaml
from workflow_helpers import ROOT

from dipbalance.core.bands import SpectralSettings
from dipbalance.core.errors import ConfigError, RecordingError
from dipbalance.core.recordings import RecordingSettings
from dipbalance.core.reliability import (
    bootstrap_indices,
    icc,
    mdc95,
    mean_squares,
    reliability,
    sem,
    spearman_brown,
    trials_needed,
)
from dipbalance.core.sway import mean_cop_velocity
from dipbalance.fit.engine import FitProblem, grid_search, refine
from dipbalance.fit.model import FitGrid
from dipbalance.fit.recordings import PARAMS, REFINEMENT, SCORING, FitSettings, GroupBody, fit_curve, recording_model
from dipbalance.fit.reliability import (
    FIT_COLUMNS,
    LegRecord,
    ReliabilitySettings,
    record_fits,
    reliability_tables,
    shortest_length,
)
from dipbalance.io import read_table
from dipbalance.pipeline import recordings as recordings_stage
from dipbalance.pipeline import reliability as stage
from dipbalance.pipeline.config import check_config
from dipbalance.pipeline.job import Job
from dipbalance.report.reliability import reliability_markdown

SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
TINY = yaml.safe_load((ROOT / "config/test/tiny.yaml").read_text())

# Shrout & Fleiss (1979), Psychol Bull 86:420, Table 2: four judges' ratings of six targets.
SF_RATINGS = np.array([[9, 2, 5, 8], [6, 1, 3, 2], [8, 4, 6, 8], [7, 1, 2, 6], [10, 5, 6, 9], [6, 2, 4, 7]], float)
# Their Table 3 (printed to two decimals): the mean squares and the six coefficients.
SF_MEAN_SQUARES = {"BMS": 11.24, "WMS": 6.26, "JMS": 32.49, "EMS": 1.02}
SF_ICC = {"1": (0.17, 0.44), "A,1": (0.29, 0.62), "C,1": (0.71, 0.91)}  # (single judge, mean of 4)


# ============================================================================ the coefficients
def test_mean_squares_and_iccs_are_shrout_and_fleiss_worked_example():
    ms = mean_squares(SF_RATINGS)
    got = {"BMS": ms.msr, "WMS": ms.msw, "JMS": ms.msc, "EMS": ms.mse}
    for name, want in SF_MEAN_SQUARES.items():
        assert got[name] == pytest.approx(want, abs=0.005), name  # the table's rounding
    for kind, (single, mean4) in SF_ICC.items():
        r = float(icc(ms, kind))
        assert r == pytest.approx(single, abs=0.005), kind
        assert float(spearman_brown(r, 4)) == pytest.approx(mean4, abs=0.005), kind


def test_spearman_brown_of_k_trials_is_mcgraw_and_wong_k_forms():
    """m = k in Spearman-Brown gives ICC(A,k) = (MSR - MSE) / (MSR + (MSC - MSE) / n) and ICC(C,k) =
    (MSR - MSE) / MSR (McGraw & Wong 1996, Table 4) exactly, on any data."""
    y = np.random.default_rng(4).normal(size=(9, 5)) + np.arange(9)[:, None] * 0.3 + np.arange(5) * 0.2
    ms = mean_squares(y)
    n, k = y.shape
    a_k = (ms.msr - ms.mse) / (ms.msr + (ms.msc - ms.mse) / n)
    c_k = (ms.msr - ms.mse) / ms.msr
    assert float(spearman_brown(icc(ms, "A,1"), k)) == pytest.approx(a_k, rel=1e-12)
    assert float(spearman_brown(icc(ms, "C,1"), k)) == pytest.approx(c_k, rel=1e-12)


def test_mean_squares_partition_the_total_and_vectorise_over_leading_axes():
    y = np.random.default_rng(5).normal(size=(4, 7, 3))
    ms = mean_squares(y)
    sst = ((y - y.mean(axis=(1, 2), keepdims=True)) ** 2).sum(axis=(1, 2))
    np.testing.assert_allclose((7 - 1) * ms.msr + (3 - 1) * ms.msc + 6 * 2 * ms.mse, sst, rtol=1e-12)
    for i in range(4):
        one = mean_squares(y[i])
        assert (float(one.msr), float(one.msc), float(one.mse)) == pytest.approx((ms.msr[i], ms.msc[i], ms.mse[i]))
    with pytest.raises(ValueError, match="at least 2 subjects and 2 trials"):
        mean_squares(y[:, :1, :])


def test_whole_curve_icc_sums_numerators_and_denominators_over_bins():
    """zIP_methods' whole-curve ICC, sum_f num_f / sum_f den_f: by hand for two bins, and a curve of identical
    bins has the bins' ICC."""
    rng = np.random.default_rng(6)
    y = rng.normal(size=(2, 10, 3)) + rng.normal(size=(1, 10, 1))
    ms = mean_squares(y)
    n, k = 10, 3
    num = ms.msr - ms.mse
    den = ms.msr + (k - 1) * ms.mse + k * (ms.msc - ms.mse) / n
    assert float(icc(ms, "A,1", pooled=True)) == pytest.approx(num.sum() / den.sum(), rel=1e-12)
    same = mean_squares(np.repeat(y[:1], 4, axis=0))
    assert float(icc(same, "A,1", pooled=True)) == pytest.approx(float(icc(ms, "A,1")[0]), rel=1e-12)


def test_icc_a1_counts_a_systematic_trial_difference_and_icc_c1_does_not():
    y = np.random.default_rng(7).normal(size=(12, 3)) * 0.3 + np.arange(12)[:, None] * 0.5
    shifted = y + np.array([0.0, 2.0, 4.0])  # learning: every subject higher on each later trial
    before, after = mean_squares(y), mean_squares(shifted)
    assert float(icc(after, "C,1")) == pytest.approx(float(icc(before, "C,1")), rel=1e-12)
    assert float(icc(after, "A,1")) < float(icc(before, "A,1")) - 0.2


# ============================================================================ Spearman-Brown, SEM, MDC
def test_trials_needed_is_the_least_number_of_trials_whose_mean_reaches_the_target():
    r = np.random.default_rng(8).uniform(0.02, 0.98, 500)
    for target in (0.7, 0.8, 0.9):
        m = trials_needed(r, target)
        assert np.all(spearman_brown(r, m) >= target - 1e-12)
        more = m > 1
        assert np.all(spearman_brown(r[more], m[more] - 1) < target)
    # closed form m = r* (1 - r) / (r (1 - r*)) when it is a whole number, not rounded up
    assert float(trials_needed(0.5, 0.8)) == 4.0 and float(trials_needed(0.25, 0.75)) == 9.0
    assert float(trials_needed(0.95, 0.8)) == 1.0
    assert np.isinf(trials_needed(0.0, 0.8)) and np.isinf(trials_needed(-0.2, 0.8))
    assert np.isnan(trials_needed(np.nan, 0.8))


def test_sem_and_mdc_of_two_trials_are_the_bland_altman_limits():
    """Two trials without a systematic difference (zero mean difference): SEM = SD(d) / sqrt(2) of the
    differences d, and MDC95 = 1.96 sqrt(2) SEM = 1.96 SD(d), the half-width of Bland & Altman's limits."""
    rng = np.random.default_rng(9)
    s, d = rng.normal(size=30), rng.normal(size=30)
    d -= d.mean()
    y = np.stack([s - d / 2, s + d / 2], axis=1)
    ms = mean_squares(y)
    assert float(ms.msc) == pytest.approx(0.0, abs=1e-12)
    assert float(sem(ms)) == pytest.approx(d.std(ddof=1) / math.sqrt(2), rel=1e-12)
    assert float(mdc95(sem(ms))) == pytest.approx(1.96 * d.std(ddof=1), rel=1e-12)
    # with a systematic difference b the SEM of agreement adds the trials' variance (MSC - MSE) / n
    ms_b = mean_squares(y + np.array([0.0, 1.5]))
    assert float(sem(ms_b) ** 2) == pytest.approx(float(ms_b.mse + (ms_b.msc - ms_b.mse) / 30), rel=1e-12)


# ============================================================================ bootstrap
def _coverage(n: int, k: int, rho: float, sd_trial: float, kind: str, reps: int, seed: int) -> float:
    """Share of ``reps`` simulated layouts y_ij = s_i + c_j + e_ij (s ~ N(0, v_s), c ~ N(0, sd_trial^2),
    e ~ N(0, 1)) whose 95 % bootstrap interval of ICC(kind) holds its true value ``rho``."""
    rng = np.random.default_rng(seed)
    v_s = rho * (1 + (sd_trial**2 if kind == "A,1" else 0.0)) / (1 - rho)
    idx = bootstrap_indices(n, 500, seed)
    hits = 0
    for _ in range(reps):
        y = rng.normal(0, math.sqrt(v_s), (n, 1)) + rng.normal(0, sd_trial, (1, k)) + rng.normal(size=(n, k))
        r = reliability(y, idx)
        lo, hi = (r.icc_a1_lo, r.icc_a1_hi) if kind == "A,1" else (r.icc_c1_lo, r.icc_c1_hi)
        hits += bool(lo <= rho <= hi)
    return hits / reps


@pytest.mark.parametrize("kind, sd_trial", [("A,1", 0.0), ("C,1", 0.5)])
def test_bootstrap_interval_covers_a_known_icc_at_its_level(kind, sd_trial):
    """Simulated subjects x trials with ICC 0.6 (ICC(C,1) with a random trial effect, which it ignores):
    coverage of the 95 % percentile interval with 100 subjects within 3 binomial SE of 0.95 (400 layouts)."""
    reps = 400
    cover = _coverage(100, 3, 0.6, sd_trial, kind, reps, seed=11)
    assert abs(cover - 0.95) < 3 * math.sqrt(0.95 * 0.05 / reps)


def test_bootstrap_draws_depend_on_seed_and_size_only_and_undefined_replicates_are_dropped():
    a, b = bootstrap_indices(5, 50, 3), bootstrap_indices(5, 50, 3)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (50, 5) and a.min() >= 0 and a.max() <= 4
    # every subject alike on every trial: ICC(C,1) is 0/0 in every replicate
    r = reliability(np.ones((4, 3)) * np.arange(3), bootstrap_indices(4, 100, 1))
    assert np.isnan(r.icc_c1) and np.isnan(r.icc_c1_lo)


# ============================================================================ CoP velocity
def test_mean_cop_velocity_of_a_ramp_and_of_a_triangle_wave():
    fs = 100.0
    t = np.arange(1000) / fs
    assert float(mean_cop_velocity(0.01 * t - 0.3, fs)) == pytest.approx(0.01, rel=1e-12)
    # a triangle wave of amplitude A and period P with its corners on samples: path 4 A per period
    A, P = 0.004, 0.8
    tri = A * (2 * np.abs(2 * ((t / P) % 1.0) - 1) - 1)
    assert float(mean_cop_velocity(tri, fs)) == pytest.approx(4 * A / P, rel=1e-9)
    both = mean_cop_velocity(np.stack([tri, 2 * tri]), fs)
    np.testing.assert_allclose(both, [4 * A / P, 8 * A / P], rtol=1e-9)


# ============================================================================ per-record fits and tables
def test_record_fits_match_closed_form_curves_and_are_the_group_fit_of_each_curve():
    """Each leg-record's fit of a closed-form curve reproduces that curve (RMSE far below a record's noise, ~0.1),
    recovers well-determined parameters, and is the recordings' grid search and refinement of that curve alone
    (and, for the well-determined curve, the group fit's optimum, fit_curve). Where beta and omega trade off along
    a ridge of the objective (the first curve), the refinement may stop on the ridge: the curve is matched, the
    parameters need not be (fit_curve's profiles may restart it elsewhere on the ridge)."""
    body = GroupBody.from_config({"mass_kg": 68.7, "height_m": 1.61}, None, 0.56)
    f = RecordingSettings().centers()
    model = recording_model(body, 1e6, f)
    truth = [(0.45, 0.8, -0.3), (1.1, 1.7, 0.2)]
    rows = []
    for i, (b, s, o) in enumerate(truth):
        ratio = model.ratio(b, [s], o)[0]
        rows += [
            {"estimator": "bpf_geom", "length_s": 60.0, "group": "g", "record": f"r{i}", "subject": f"S{i}", "trial": 0,
             "leg": "left", "f_hz": fk, "ip_ratio": v}
            for fk, v in zip(f, ratio)
        ]  # fmt: skip
    grid = FitGrid(beta=(0.2, 0.5, 1.0, 2.0), sigma_r=(0.3, 0.9, 1.5, 3.0), omega=(-0.6, -0.3, 0.0, 0.3, 0.6))
    settings = FitSettings(1e6, grid, 10, 0)
    fits = record_fits(pd.DataFrame(rows), body, settings, 60.0).sort_values("record").to_dict("records")
    assert all(r["rmse"] < 1e-3 for r in fits)
    assert (fits[1]["beta"], fits[1]["sigma_r"], fits[1]["omega"]) == pytest.approx(truth[1], rel=1e-3, abs=1e-3)
    for k, ((b, s, o), row) in enumerate(zip(truth, fits)):
        problem = FitProblem(model, grid, model.ratio(b, [s], o), SCORING)
        refined = refine(problem, problem.curves[0], grid_search(problem).best(0), REFINEMENT)
        assert [row[p] for p in PARAMS] == pytest.approx([refined[p] for p in PARAMS], rel=1e-9)
        if k == 1:  # well determined: the group fit's optimum too (whose profiles may restart it on a ridge)
            alone = fit_curve(problem)
            assert [row[p] for p in PARAMS] == pytest.approx([alone[p] for p in PARAMS], rel=1e-6)
            assert row["at_bound"] == alone["at_bound"]


def _known_icc_tables(n: int, rho: float, seed: int) -> pd.DataFrame:
    """Per-record curves of ``n`` subjects x 3 trials x 2 bands, two lengths: bin values s_i + e_ij with
    var(s) / (var(s) + 1) = rho, a subject without trial 2 and a NaN record (both to be dropped)."""
    rng = np.random.default_rng(seed)
    v_s = rho / (1 - rho)
    rows = []
    for length in (10.0, 60.0):
        s = rng.normal(0, math.sqrt(v_s), (n, 2))
        for i in range(n):
            for j in range(3):
                for b, f in enumerate((1.0, 2.0)):
                    v = 0.5 + s[i, b] + rng.normal()
                    ids = dict(group="g", record=f"r{i}_{j}", subject=f"S{i:03d}", trial=j, leg="left")
                    rows.append(dict(estimator="e", length_s=length, **ids, f_hz=f, ip_ratio=v))
    rows += [dict(rows[0], subject="lone", record="lone", trial=t) for t in (0, 1)]
    rows += [dict(rows[0], subject="gap", record=f"g{t}", trial=t, ip_ratio=(0.5, np.nan, 0.5)[t]) for t in (0, 1, 2)]
    return pd.DataFrame(rows)


def test_tables_estimate_a_known_icc_with_the_same_subjects_at_every_length():
    n, rho = 400, 0.6
    curves = _known_icc_tables(n, rho, 12)
    sway = curves[curves["f_hz"] == 1.0].rename(columns={"ip_ratio": "cop_velocity"}).drop(columns=["f_hz"])
    fits = pd.DataFrame(columns=FIT_COLUMNS)
    s = ReliabilitySettings((10.0, 60.0), 200, 1, 0.95, (0.7, 0.8))
    t = reliability_tables(curves, sway, fits, s)
    bands, curve = t["bands"], t["curve"]
    assert (bands["n_subjects"] == n).all() and (bands["n_trials"] == 3).all() and len(bands) == 4
    # the large-sample SE of an ICC of n subjects x k trials, (1 - rho)(1 + (k - 1) rho) sqrt(2 / (k (k - 1) (n - 1)))
    # (Fisher's; without a trial effect it holds for ICC(A,1) too): 0.025 here; within 4 SE
    se = (1 - rho) * (1 + 2 * rho) * math.sqrt(2 / (3 * 2 * (n - 1)))
    assert np.all(np.abs(bands["icc_a1"] - rho) < 4 * se) and np.all(np.abs(curve["icc_a1"] - rho) < 4 * se)
    assert np.all((bands["icc_a1_lo"] < bands["icc_a1"]) & (bands["icc_a1"] < bands["icc_a1_hi"]))
    np.testing.assert_allclose(bands["trials_80"], trials_needed(bands["icc_a1"], 0.8))
    np.testing.assert_allclose(curve["trials_80_lo"], trials_needed(curve["icc_a1_lo"], 0.8))
    m = t["measures"]
    assert m["measure"].eq("cop_velocity").all() and (m["n_subjects"] == n).all()
    # the measures' row of band 1.0 is that band's row of the curve table, up to the bootstrap draws (same seed)
    b1 = bands[bands["f_hz"] == 1.0].reset_index(drop=True)
    np.testing.assert_allclose(m["icc_a1"], b1["icc_a1"], rtol=1e-12)
    np.testing.assert_allclose(m["icc_a1_lo"], b1["icc_a1_lo"], rtol=1e-12)


def test_tables_of_fewer_than_two_complete_subjects_are_one_error_naming_the_leg():
    curves = _known_icc_tables(1, 0.5, 13)  # one complete subject, one without trial 2, one with a NaN
    s = ReliabilitySettings((10.0, 60.0), 100, 1, 0.95, (0.8,))
    with pytest.raises(RecordingError, match="reliability of group g, estimator e, leg left: 1 subjects with every"):
        reliability_tables(curves, curves.iloc[:0], pd.DataFrame(columns=FIT_COLUMNS), s)


def test_shortest_length_is_the_first_from_which_every_longer_length_reaches_the_target():
    curve = pd.DataFrame(
        {
            "estimator": "e",
            "leg": ["a"] * 4 + ["b"] * 4,
            "length_s": [10, 20, 30, 60] * 2,
            "icc_a1": [0.85, 0.7, 0.81, 0.9, 0.5, 0.6, 0.7, 0.75],  # a: crosses at 10 s, drops, reaches from 30 s
        }
    )
    got = shortest_length(curve, 0.8)
    assert got["length_s"].iloc[0] == 30.0 and np.isnan(got["length_s"].iloc[1])


# ============================================================================ stages and bad input
def _leg(n_samples: int) -> LegRecord:
    z = np.zeros(n_samples)
    return LegRecord("x/rec.parquet", "g", "rec", "S1", "0", "left", 100.0, 1.7, z, z + 700.0, z)


def test_a_trial_length_longer_than_a_record_is_one_line_naming_the_file():
    with pytest.raises(RecordingError, match=r"recording x/rec.parquet: 30 s long, shorter than the trial length 45 s"):
        _leg(3000).first(45.0)
    assert len(_leg(3000).first(10.0).cop) == 1000


def test_records_stage_gives_the_recording_stage_ip_at_full_length(tmp_path):
    """The reliability records' curves at 60 s (the records' full length) are, for each definition studied, the
    ip_trials of rule recording_ip with that definition (an independent path: pipeline.recordings.group_ip_trials)."""
    cfg = check_config(copy.deepcopy(TINY), SCHEMA, ROOT).config
    rec = cfg["recordings"]
    rec["reliability"]["definitions"] = ["cpsd_gain", "bpf_pca", "cpsd_pca"]
    spec = rec["groups"]["controls"]
    assert rec["reliability"]["group"] == "controls"
    output = {"curves": tmp_path / "c.parquet", "sway": tmp_path / "s.parquet"}
    with contextlib.chdir(ROOT):  # the stages read the group's files relative to the working directory
        curves, sway = stage.run_reliability_records(Job(output=output, params={"group": spec, "recordings": rec}))
    studied = [rec["estimator"]["estimator"], "cpsd_gain", "bpf_pca", "cpsd_pca"]
    assert stage.studied_definitions(rec) == studied and list(dict.fromkeys(curves["estimator"])) == studied
    for name in studied:
        one = copy.deepcopy(rec)
        one["estimator"]["estimator"] = name
        params = {"group": spec, "recordings": one}
        job = Job(output={"ip": tmp_path / f"{name}.parquet"}, params=params, wildcards={"group": "controls"})
        with contextlib.chdir(ROOT):
            ref = recordings_stage.run_recording_ip(job)
        full = curves[(curves["length_s"] == 60.0) & (curves["estimator"] == name)]
        full = full.sort_values(["record", "leg", "f_hz"]).reset_index(drop=True)
        ref = ref.sort_values(["record", "leg", "f_hz"]).reset_index(drop=True)
        assert list(full["record"]) == list(ref["record"]) and list(full["leg"]) == list(ref["leg"]), name
        np.testing.assert_allclose(full["f_hz"], ref["f_hz"], rtol=0, atol=0)
        np.testing.assert_allclose(full["ip_ratio"], ref["ip_ratio"], rtol=1e-12, err_msg=name)
    assert set(curves["length_s"]) == {10.0, 60.0} and len(sway) == 6 * 2 * 2
    assert (sway["cop_velocity"] > 0).all()
    assert read_table(tmp_path / "c.parquet").shape == curves.shape


def _edited(edit) -> dict:
    cfg = copy.deepcopy(TINY)
    edit(cfg["recordings"])
    return cfg


@pytest.mark.parametrize(
    "edit, pattern",
    [
        (lambda r: r["reliability"].update(group="contrls"), r"recordings\.reliability\.group: value \"contrls\" is "
         r"not a recordings group; allowed: paretic, nonparetic, controls"),
        (lambda r: r["reliability"].update(group="paretic"), r"recordings\.reliability\.group: group \"paretic\" has "
         r"3 subjects with every one of its trials \(0\); allowed: a group with at least 2 subjects with 2 or more"),
        (lambda r: r["reliability"].update(n_boot=10), r"recordings\.reliability\.n_boot"),
        (lambda r: r["reliability"].update(trial_lengths=[10, -5]), r"recordings\.reliability\.trial_lengths"),
        (lambda r: r["reliability"].update(definitions=["bpf_geom", "tls"]), r"recordings\.reliability\.definitions"
         r"\[1\]: value \"tls\" is not allowed: must be one of \"cpsd_gain\""),
    ],
)  # fmt: skip
def test_bad_reliability_config_is_one_error_naming_the_key(edit, pattern):
    with pytest.raises(ConfigError, match=pattern):
        check_config(_edited(edit), SCHEMA, ROOT)


def test_disabled_reliability_checks_nothing_and_defaults_fill_the_section():
    cfg = _edited(lambda r: r["reliability"].update(enabled=False, group="contrls"))
    check_config(cfg, SCHEMA, ROOT)
    cfg = _edited(lambda r: r.pop("reliability"))
    rel = check_config(cfg, SCHEMA, ROOT).config["recordings"]["reliability"]
    default = yaml.safe_load((ROOT / "config/config.yaml").read_text())["recordings"]["reliability"]
    assert rel == default  # the schema's defaults are the default study's values


# ============================================================================ the tiny study
@pytest.mark.workflow
def test_tiny_study_reliability_artifacts(tiny_study):
    wd, cfg, _ = tiny_study
    bands = read_table(wd / "results/tables/reliability.csv")
    curve = read_table(wd / "results/tables/reliability_curve.csv")
    measures = read_table(wd / "results/tables/reliability_measures.csv")
    assert set(bands["leg"]) == {"dominant", "non-dominant"} and set(bands["length_s"]) == {10.0, 60.0}
    assert (bands["n_subjects"] == 3).all() and (bands["n_trials"] == 2).all()
    # bpf_geom per band (11), cpsd_gain per kept bin of the co-spectral estimator; each leg and length
    bins = SpectralSettings.from_config(cfg["recordings"]["estimator"]["spectral"]).bins()
    assert (bands["estimator"] == "bpf_geom").sum() == 2 * 2 * 11 and (
        bands["estimator"] == "cpsd_gain"
    ).sum() == 2 * 2 * len(bins)
    assert len(curve) == 2 * 4 and set(measures["measure"]) == {"cop_velocity", "beta", "sigma_r", "omega"}
    assert set(measures.loc[measures["measure"] == "beta", "estimator"]) == {"bpf_geom"}  # the fits' definition
    # the tables are the library's on the stage's per-record artifacts
    d = wd / "results/recordings/controls"
    rel = ReliabilitySettings.from_config(check_config(cfg, SCHEMA, wd).config["recordings"]["reliability"])
    fits = pd.concat([read_table(d / f"reliability_fits/{leg}.parquet") for leg in ("dominant", "non-dominant")])
    again = reliability_tables(read_table(d / "reliability_curves.parquet"), read_table(d / "reliability_sway.parquet"),
                               fits, rel)  # fmt: skip
    np.testing.assert_allclose(again["curve"]["icc_a1"], curve["icc_a1"], rtol=1e-12)
    section = (wd / "results/report/reliability.md").read_text()
    source = cfg["recordings"]["groups"]["controls"]["source"]
    assert section == reliability_markdown(bands, curve, measures, rel, source)
    assert section.splitlines()[0].lstrip("# ") in (wd / "results/report/reproduction.md").read_text()
    assert (wd / "results/figures/fig_reliability.png").stat().st_size > 10_000
