"""Tests of the per-group and per-subject fits (dipbalance.fit.groups, dipbalance.pipeline.groups): the
closed forms of the two estimators, the vectorised grid fit and its refinement, the two-sample test,
and a Monte Carlo check of the co-spectral estimator against its pointwise closed form."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from scipy import stats
from workflow_helpers import ROOT

from dipbalance.core.bands import SpectralSettings
from dipbalance.core.closed_form import co_spectrum, ip_closed_form, noise_components, welch_weights
from dipbalance.core.definitions import ip_fit
from dipbalance.core.ip import IPSettings, principal_slope_ip
from dipbalance.core.lqr import design
from dipbalance.core.model import BodyParams
from dipbalance.core.noise import motor_noise, trial_rng
from dipbalance.core.simulate import simulate_trial
from dipbalance.core.spectral import cross_spectra
from dipbalance.fit.bias import estimate_vs_closed_form, jackknife_pooled, mc_vs_closed_form, set_bias
from dipbalance.fit.controller import LQR
from dipbalance.fit.engine import FitProblem
from dipbalance.fit.groups import (
    AMBIGUOUS_REL,
    GroupFitSettings,
    HumanGroup,
    compare_groups,
    curve_model,
    fit_curves,
    rounded,
    subject_curves,
    two_sample_test,
)
from dipbalance.fit.model import CurveModel, FitGrid, Layout, ModelSettings, ip_from_noise_components, pointwise_ip
from dipbalance.fit.scoring import Scoring, rmse
from dipbalance.io import read_json, read_table
from dipbalance.pipeline.groups import BIAS_WINDOW, run_group_fit, run_group_fits, run_subject_fits
from dipbalance.pipeline.job import Job
from dipbalance.plots.groups import plot_estimator_bias, plot_group_fits, plot_subject_fits
from dipbalance.report.groups import groups_markdown

FS = 1000.0
BINS = SpectralSettings().bins()
SPECTRAL_DEFAULTS = {**dataclasses.asdict(SpectralSettings()), "estimator": "cpsd_pca"}  # the schema's (test_config)
BETAS = np.geomspace(0.1, 2.0, 12)
SIGMAS = np.geomspace(0.3, 3.0, 12)


@pytest.fixture(scope="module")
def body():
    return BodyParams()


@pytest.fixture(scope="module")
def pointwise(body):
    return CurveModel(body, LQR(1e6), Layout.pointwise(BINS, "cpsd_pca"))


def _fit(model, curves, refine=True, scoring=None):
    problem = FitProblem(model, FitGrid(BETAS, SIGMAS), np.atleast_2d(curves), scoring or Scoring("all_bins"))
    return problem, *fit_curves(problem, refine)


def _group(body, estimator, height=None):
    return HumanGroup("g", body, estimator, height)


# ----------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("sigma_r", [0.5, 0.9, 2.0])
def test_pointwise_model_is_the_closed_form_at_the_bins(body, pointwise, sigma_r):
    K = design(body, 1e6, 0.3).K
    want = ip_closed_form(body, K, BINS, sigma_r)
    np.testing.assert_allclose(pointwise.ratio(0.3, [sigma_r])[0] * body.com_height_upright, want, rtol=1e-10)
    np.testing.assert_allclose(pointwise_ip(body, K, BINS, sigma_r), want, rtol=1e-10)
    S = co_spectrum(body, K, BINS, sigma_r)  # regression of CoP on theta_F: S_12 / S_11
    np.testing.assert_allclose(pointwise_ip(body, K, BINS, sigma_r, "cpsd_geom"), S[:, 0, 1] / S[:, 0, 0], rtol=1e-10)
    # sd ratio: sqrt(S_22 / S_11); the gain |S_12| / S_11 needs the quadrature spectrum, which the model lacks
    np.testing.assert_allclose(
        pointwise_ip(body, K, BINS, sigma_r, "cpsd_sdratio"), np.sqrt(S[:, 1, 1] / S[:, 0, 0]), rtol=1e-10
    )
    with pytest.raises(ValueError, match="'cpsd_gain' has no closed form in this model: its .G_thetaP. needs"):
        pointwise_ip(body, K, BINS, sigma_r, "cpsd_gain")


def test_curve_model_divides_by_the_group_height(body):
    ips, ss = IPSettings(), SpectralSettings()
    model = ModelSettings(FS, ips, ss, None)
    a = curve_model(_group(body, "cpsd_pca"), 1e6, model)
    b = curve_model(_group(body, "cpsd_pca", 0.9), 1e6, model)
    np.testing.assert_allclose(b.ratio(0.3, [0.9]) * 0.9, a.ratio(0.3, [0.9]) * body.com_height_upright, rtol=1e-12)
    f = curve_model(_group(body, "bpf_pca"), 1e6, model)
    assert np.allclose(f.f, ips.centers()) and np.allclose(a.f, BINS)
    assert f.layout.estimator == "bpf_pca" and a.layout.estimator == "cpsd_pca"
    assert np.allclose(curve_model(_group(body, "bpf_geom"), 1e6, model).f, ips.centers())
    with pytest.raises(ValueError, match=r"estimator: 'wavelet' is not one of \['cpsd_gain'"):
        curve_model(_group(body, "wavelet"), 1e6, model)


def test_spectral_curve_model_is_the_welch_expectation(body):
    """A co-spectral group's model at a bin is the expectation of a Welch estimate there: the co-spectrum
    integrated against the squared DTFT of the Hann segment window (|W(f - nu)|^2 + |W(f + nu)|^2 on nu > 0),
    here a direct DFT sum on a finer grid than the library's; its IP is the principal axis (eqs. 9-10)."""
    ss = SpectralSettings()
    m = curve_model(_group(body, "cpsd_pca"), 1e6, ModelSettings(FS, IPSettings(), ss, None))
    K = design(body, 1e6, 0.3).K
    nper = ss.segment()[0]
    w = np.hanning(nper + 1)[:-1]  # periodic Hann, scipy.signal.welch's
    n = np.arange(nper)
    nu = np.arange(0.001, 12.0, 0.001)
    S = co_spectrum(body, K, nu, 0.9)

    def kernel(x):
        return np.abs(np.exp(-2j * np.pi * np.outer(x, n) / ss.fs) @ w) ** 2

    for k in (0, 3, 10, 40):
        c = BINS[k]
        Sk = np.tensordot(kernel(nu - c) + kernel(nu + c), S, axes=(0, 0))
        want = principal_slope_ip(Sk[1, 1], Sk[0, 0], Sk[0, 1]) / body.com_height_upright
        assert m.ratio(0.3, [0.9])[0, k] == pytest.approx(want, rel=1e-4), c
    # the leakage raises the lowest bin's IP over the co-spectrum at the bin itself
    assert m.ratio(0.3, [0.9])[0, 0] > 1.003 * ip_closed_form(body, K, BINS[:1], 0.9)[0] / body.com_height_upright


# ----------------------------------------------------------------------------- fits
def test_rmse_grid_is_the_loop_and_skips_nan(pointwise):
    R = pointwise.grid(BETAS[:3], SIGMAS[:4])
    rng = np.random.default_rng(1)
    Y = R[1, 2] + 0.05 * rng.standard_normal((5, len(BINS)))
    Y[2, [0, 5, 9]] = np.nan
    E = rmse(R, Y)
    assert E.shape == (5, 3, 4)
    for i in range(5):
        ok = np.isfinite(Y[i])
        ref = np.sqrt(np.mean((R[..., ok] - Y[i, ok]) ** 2, axis=-1))
        np.testing.assert_allclose(E[i], ref, rtol=1e-9)


def test_fit_recovers_an_off_grid_set(pointwise):
    truth = [(0.27, 1.1), (0.6, 0.45)]
    Y = np.stack([pointwise.ratio(b, [s])[0] for b, s in truth])
    problem, fits, E = _fit(pointwise, Y)
    assert E.shape == (2, len(BETAS), len(SIGMAS))
    for (b, s), r in zip(truth, fits.to_dict("records")):
        assert r["beta"] == pytest.approx(b, rel=2e-3) and r["sigma_r"] == pytest.approx(s, rel=2e-3)
        assert r["rmse"] < 1e-3 < r["rmse_grid"] and r["n_bins"] == len(BINS) and r["at_bound"] == ""
        assert r["beta_grid"] in BETAS and r["sigma_r_grid"] in SIGMAS
    _, grid_only, _ = _fit(pointwise, Y, refine=False)
    assert (grid_only["beta"] == grid_only["beta_grid"]).all()
    opt = rounded(fits.iloc[0], problem, Y[0])
    assert opt["pset"] == f"table1/alpha=1e+06_beta={opt['beta']:g}_sigma_r={opt['sigma_r']:g}"


def test_fit_flags_an_optimum_on_the_grid_limit(pointwise):
    Y = pointwise.ratio(0.3, [0.05])  # sigma_r below the grid
    _, fits, _ = _fit(pointwise, Y)
    assert fits["at_bound"].iloc[0] == "sigma_r_min"
    assert fits["sigma_r"].iloc[0] == pytest.approx(SIGMAS.min(), rel=1e-3)


def test_subject_curves_average_trials_leaving_out_nan():
    f = BINS[:4]
    df = pd.DataFrame(
        {
            "subject": np.repeat([3, 7], 8),
            "trial": np.tile(np.repeat([1, 2], 4), 2),
            "f_hz": np.tile(f, 4),
            "ip_ratio": np.arange(16, dtype=float),
        }
    )
    df.loc[(df["subject"] == 7) & (df["trial"] == 2) & (df["f_hz"] == f[1]), "ip_ratio"] = np.nan
    subj, curves, n = subject_curves(df, f)
    assert list(subj) == [3, 7] and list(n) == [2, 2]
    np.testing.assert_allclose(curves[0], [2, 3, 4, 5])
    np.testing.assert_allclose(curves[1], [10, 9, 12, 13])


# ----------------------------------------------------------------------------- two-sample test
def test_two_sample_test_is_mann_whitney_even_when_log_normal():
    """No normality pre-test chooses the test: Welch on the logs is reported beside, Mann-Whitney is the test."""
    rng = np.random.default_rng(3)
    a, b = np.exp(rng.normal(0.0, 0.3, 40)), np.exp(rng.normal(0.4, 0.3, 30))
    r = two_sample_test(a, b, "beta", ("young", "old"))
    assert r["test"] == "mann_whitney_u" and "no normality pre-test" in r["reason"]
    w = stats.ttest_ind(np.log(a), np.log(b), equal_var=False)
    assert (r["welch_t"], r["welch_p"]) == pytest.approx((w.statistic, w.pvalue))
    assert (r["statistic"], r["p_value"]) == pytest.approx((r["mwu_u"], r["mwu_p"]))
    assert r["gmean_ratio_ci95_low"] < r["gmean_ratio"] < r["gmean_ratio_ci95_high"] < 1
    assert r["mwu_u"] == pytest.approx(stats.mannwhitneyu(a, b).statistic)


def test_two_sample_test_mann_whitney_when_not_normal():
    rng = np.random.default_rng(4)
    a = np.concatenate([np.full(15, 0.2), np.exp(rng.normal(0.0, 0.1, 15))])  # a pile at a grid limit
    b = np.exp(rng.normal(0.5, 0.3, 25))
    r = two_sample_test(a, b)
    assert r["test"] == "mann_whitney_u" and r["shapiro_p_a"] < 0.05 and "Mann-Whitney" in r["reason"]
    assert (r["statistic"], r["p_value"]) == pytest.approx((r["mwu_u"], r["mwu_p"]))
    fits = pd.DataFrame(
        {
            "group": ["a"] * len(a) + ["b"] * len(b),
            "beta": np.r_[a, b],
            "sigma_r": np.r_[a, b][::-1],
            "at_bound": ["beta_min"] * 15 + [""] * (len(a) + len(b) - 15),
        }
    )
    t = compare_groups(fits)
    assert list(t["parameter"]) == ["beta", "sigma_r"] and t["at_bound_a"].iloc[0] == 15
    # censored values counted apart: the median of the 15 uncensored of group a
    assert t["n_censored_a"].iloc[0] == 15 and t["median_uncensored_a"].iloc[0] == pytest.approx(np.median(a[15:]))
    r = t.iloc[0]
    assert r["ratio_low"] < r["ratio"] < r["ratio_high"] < 1 and r["wording"].startswith("locations differ")
    assert r["share_a"] == pytest.approx(np.mean(a > 1)) and 0 <= r["fisher_power"] <= 1


# ----------------------------------------------------------------------------- Monte Carlo (co-spectral estimator)
MC_TRIALS, MC_T, MC_SR, MC_BETA, MC_SEED = 20, 50.0, 0.9, 0.3, 2024


@pytest.fixture(scope="module")
def mc(body):
    K = design(body, 1e6, MC_BETA).K
    n = int(MC_T * FS)
    cop, theta = np.empty((MC_TRIALS, n)), np.empty((MC_TRIALS, n))
    for t in range(MC_TRIALS):
        w = motor_noise(trial_rng(MC_SEED, "groups-spectral-mc", t), n, MC_SR, 10.0)
        r = simulate_trial(body, K, w, FS, label=f"mc/{t}")
        cop[t], theta[t] = r["cop"], r["theta_f"]
    return K, cop, theta


def test_spectral_estimator_matches_pointwise_closed_form(body, mc):
    """Per-trial co-spectral IP: its mean over 20 simulated trials is within 4 SE of the pointwise closed
    form at every bin from 1 Hz on; so is the IP of the pooled spectra (jackknife SE)."""
    K, cop, theta = mc
    f, G = cross_spectra(theta, cop, FS, SpectralSettings())
    cf = pointwise_ip(body, K, f, MC_SR)
    hi = f >= 1.0
    per_trial = mc_vs_closed_form(ip_fit("cpsd_pca", G).ip, cf)
    pooled = estimate_vs_closed_form(*jackknife_pooled(G), len(G), cf)
    for name, d in (("per trial", per_trial), ("pooled", pooled)):
        z = d["z"][hi]
        print(f"\n[{name}] max |z| at bins >= 1 Hz: {np.max(np.abs(z)):.2f}")
        bad = [(round(float(fi), 3), round(float(v), 2)) for fi, v in zip(f[hi], z) if abs(v) >= 4]
        assert not bad, f"{name}: bins where |mean - closed form| >= 4 SE: {bad}"
        assert np.all(d["rel_se"][hi] < 0.1)  # the check has power: SE < 10 % of the IP


def test_welch_kernel_closed_form_takes_the_low_bins_leakage(body, mc):
    """Below 1 Hz the Hann window's leakage raises the co-spectral IP by ~1-2 % over the pointwise closed form;
    the kernel-weighted closed form has it, and the 20-trial Monte Carlo mean sits within 3 SE of it there."""
    K, cop, theta = mc
    ss = SpectralSettings()
    f, G = cross_spectra(theta, cop, FS, ss)
    low = f < 1.0
    cf_pt = pointwise_ip(body, K, f, MC_SR)
    cf_w = ip_from_noise_components(
        *noise_components(body, K, welch_weights(f, ss.fs, ss.segment()[0])), [MC_SR], "cpsd_pca"
    )[0]
    assert np.all((cf_w / cf_pt - 1)[low] > 0.003) and np.all((cf_w / cf_pt - 1)[low] < 0.03)
    assert np.allclose(cf_w[f > 3.0], cf_pt[f > 3.0], rtol=0.003)  # a flat curve: no leakage to speak of
    d = mc_vs_closed_form(ip_fit("cpsd_pca", G).ip, cf_w)
    assert np.all(np.abs(d["z"][low]) < 3)


def test_set_bias_has_every_estimator(body, mc):
    K, cop, theta = mc
    g = {
        "pset": "table1/x",
        "body_model": "table1",
        "alpha": 1e6,
        "beta": MC_BETA,
        "sigma_r": MC_SR,
        "body": body.as_dict(),
        "K": K.tolist(),
    }
    analysis = {
        "f_min": 0.5,
        "f_max": 1.9,
        "f_step": 0.2,
        "bandwidth": 0.2,
        "filter_order": 2,
        "window": "hamming",
        "spectral": {**SPECTRAL_DEFAULTS, "f_min": 0.45, "f_max": 2.0},
    }
    df = set_bias(g, cop[:6], theta[:6], FS, analysis)
    series = set(zip(df["estimator"], df["variant"]))
    assert series == {("bpf_pca", "hamming"), ("bpf_pca", "hann"), ("cpsd_pca", "per_trial"), ("cpsd_pca", "pooled")}
    assert set(df["closed_form"]) == {"band_weighted", "pointwise", "welch_kernel"}
    assert (df.loc[df["variant"] == "hann", "f_hz"].to_numpy() == IPSettings(f_max=1.9).centers()).all()
    assert (df["n_trials"] == 6).all() and np.isfinite(df["z"]).all()
    fig = plot_estimator_bias(df.assign(pset="table1/x"), {"formats": ["png"]}, (0.45, 1.0))
    assert isinstance(fig, Figure)


# ----------------------------------------------------------------------------- pipeline stages
GROUPS = {
    "boehm2019_young": {"file": "config/human/boehm2019_young.csv", "estimator": "bpf_pca", "body_model": "table1"},
    "dossantos2017_young": {
        "file": "config/human/dossantos2017_young.csv",
        "estimator": "cpsd_pca",
        "subjects": "config/human/dossantos2017_young_trials.csv",
        "body_model": "table1",
        "com_height": 0.9408,
    },
    "dossantos2017_old": {
        "file": "config/human/dossantos2017_old.csv",
        "estimator": "cpsd_pca",
        "subjects": "config/human/dossantos2017_old_trials.csv",
        "body_model": "table1",
        "com_height": 0.8792,
    },
}
FIT = {  # as the validated config gives it: fit.groups filled from fit.beta / fit.sigma_r
    "alpha": 1e6,
    "beta": {"min": 0.1, "max": 3.0, "n": 8},
    "sigma_r": {"min": 0.1, "max": 3.0, "n": 8},
    "refine": False,
    "groups": {"beta": {"min": 0.1, "max": 3.0, "n": 8}, "sigma_r": {"min": 0.1, "max": 3.0, "n": 8}},
    "rmse_f_min": 1.1,
    "scoring": "from_f_min",
}
ANALYSIS = {
    "f_min": 0.5,
    "f_max": 7.9,
    "f_step": 0.2,
    "bandwidth": 0.2,
    "filter_order": 2,
    "window": "hamming",
    "com_height": "upright",
    "spectral": SPECTRAL_DEFAULTS,
}
MODEL = ModelSettings.from_config({"fs": FS}, ANALYSIS, {"Q": None})
SETTINGS = GroupFitSettings.from_config(FIT)
#: What the group and subject fits' rules pass: the curve model's and the fit's config sections.
FIT_PARAMS = {"simulation": {"fs": FS}, "analysis": ANALYSIS, "controller": {"Q": None}, "fit": FIT}


def test_group_and_subject_stages(tmp_path):
    opts = []
    for name, g in GROUPS.items():
        output = {"grid": tmp_path / f"{name}.parquet", "optimum": tmp_path / f"{name}.json"}
        params = {**FIT_PARAMS, "group": g, "body_spec": {}}
        out = run_group_fit(Job({"human": ROOT / g["file"]}, output, params, {"group": name}))
        assert out["optimum"]["pset"].startswith("table1/alpha=1e+06_beta=")
        # the scored bins: the 38 bands (77 bins) from fit.rmse_f_min = 1.1 Hz on: 35 (0.5-0.9 Hz left out) and 70
        assert read_json(tmp_path / f"{name}.json")["n_bins"] == (35 if g["estimator"] == "bpf_pca" else 70)
        assert len(read_table(tmp_path / f"{name}.parquet")) == 64
        sc = read_json(tmp_path / f"{name}.json")["scorings"]
        assert list(sc) == ["all_bins", "from_f_min", "inverse_se2", "log_residuals"]
        # the from-f_min grid optimum is the fit's own grid optimum (the same objective, fit.scoring)
        assert out["scoring"] == "from_f_min" and out["scoring_f_min_hz"] == 1.1
        assert (sc["from_f_min"]["beta"], sc["from_f_min"]["sigma_r"]) == pytest.approx(
            (out["grid_optimum"]["beta"], out["grid_optimum"]["sigma_r"])
        )
        opts.append(out)
    # a "simulation" that is the fitted closed form itself, with its upright-height ratio
    confirm = []
    for name, o in zip(GROUPS, opts):
        c = o["curves"]
        h = o["com_height_m"] / o["body_com_height_m"]
        col = "f_center_hz" if o["estimator"] == "bpf_pca" else "f_hz"
        m = np.asarray(c["model"]) * h
        df = pd.DataFrame(
            {
                col: c["f_hz"],
                "n_trials": 40,
                "ip_ratio_mean": m,
                "ip_ratio_ci95_low": m - 0.05,
                "ip_ratio_ci95_high": m + 0.05,
                "com_height_m": o["body_com_height_m"],
                "com_z_mean": 0.96,
                "status": "ok",
            }
        )
        df.to_parquet(tmp_path / f"{name}_sim.parquet")
        confirm.append(tmp_path / f"{name}_sim.parquet")
    inputs = {
        "optimum": [tmp_path / f"{n}.json" for n in GROUPS],
        "confirm": confirm,
        "human": [ROOT / g["file"] for g in GROUPS.values()],
    }
    output = {"table": tmp_path / "group_fits.csv", "figures": [tmp_path / "fig_groups.png"]}
    fits = run_group_fits(Job(inputs, output, {"names": list(GROUPS), "analysis": ANALYSIS, "figures": {}}))
    np.testing.assert_allclose(fits["sim_rmse"], fits["rmse"], rtol=1e-9)
    names = [n for n, g in GROUPS.items() if "subjects" in g]
    inputs = {
        "subjects": [ROOT / GROUPS[n]["subjects"] for n in names],
        "optimum": [tmp_path / f"{n}.json" for n in names],
    }
    output = {
        "fits": tmp_path / "subject_fits.csv",
        "tests": tmp_path / "subject_tests.csv",
        "figures": [tmp_path / "fig_subjects.png"],
    }
    groups = {n: GROUPS[n] for n in names}
    params = {**FIT_PARAMS, "figures": {}, "names": names, "groups": groups, "body_specs": {"table1": {}}}
    subj, tests = run_subject_fits(Job(inputs, output, params))
    assert list(subj.groupby("group", sort=False).size()) == [65, 38]
    assert len(tests) == 2 and set(tests["test"]) == {"mann_whitney_u"}
    for v in ("all_bins", "from_f_min", "inverse_se2", "log_residuals"):
        assert subj[f"beta_{v}"].notna().all() and subj[f"censored_{v}"].dtype == bool, v
    assert (subj["beta_boot_low"] <= subj["beta_boot_high"]).all() and subj["share_boot_above"].between(0, 1).all()
    grid = {"beta": [0.1, 3.0], "sigma_r": [0.1, 3.0]}
    text = groups_markdown(fits, subj, tests, None, grid, near=AMBIGUOUS_REL, bias_window=BIAS_WINDOW)
    assert "| group | all bins | from fit.rmse_f_min | 1/SE² | log residuals |" in text
    assert "Sensitivity to the scoring" in text and "Hodges–Lehmann ratio" in text
    assert text.startswith("# Younger and older adults\n") and "### Per subject" in text
    assert ("Mann-Whitney" in text or "Welch" in text) and "dossantos2017_old against dossantos2017_young" in text
    assert (tmp_path / "fig_groups.png").stat().st_size > 0 and (tmp_path / "fig_subjects.png").stat().st_size > 0


def test_figures_take_data_and_return_figures():
    curves = pd.DataFrame(
        {
            "group": "g",
            "kind": ["human", "model", "simulation"],
            "f_hz": [1.0] * 3,
            "ip_ratio": [1.0, 1.1, 1.2],
            "lo": [np.nan, np.nan, 1.0],
            "hi": [np.nan, np.nan, 1.4],
        }
    )
    fits = pd.DataFrame(
        [
            {
                "group": "g",
                "body_model": "b",
                "estimator": "bpf_pca",
                "beta": 0.3,
                "sigma_r": 0.9,
                "rmse": 0.1,
                "sim_rmse": 0.2,
                "sim_status": "ok",
                "pset": "b/x",
            }
        ]
    )
    assert isinstance(plot_group_fits(curves, fits), Figure)
    subj = pd.DataFrame(
        {
            "group": ["a"] * 3 + ["b"] * 3,
            "subject": range(6),
            "beta": [0.2, 0.3, 0.4] * 2,
            "sigma_r": [0.5, 1.0, 2.0] * 2,
            "rmse": 0.1,
        }
    )
    assert isinstance(plot_subject_fits(subj), Figure)
