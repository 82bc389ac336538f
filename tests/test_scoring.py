"""Tests of dipbalance.fit.scoring (the one RMSE and the scorings) and of the subject sensitivity of
dipbalance.fit.groups on synthetic curves with known optima (a model whose grid is an explicit function, so
that the answer of each scoring is known by construction)."""

from __future__ import annotations

import math
from itertools import product

import numpy as np
import pandas as pd
import pytest

from dipbalance.core.inference import fisher_exact
from dipbalance.fit.engine import FitProblem
from dipbalance.fit.groups import bootstrap_over_trials, fit_scored, subject_trials
from dipbalance.fit.model import FitGrid, GridCurves
from dipbalance.fit.scoring import Scoring, effect_wording, group_effects, mode_summary, rmse, scorings

F = np.round(np.arange(0.5, 8.0, 0.2), 9)
BETAS = np.array([0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 4.0])
SIGMAS = np.array([0.1, 0.5, 0.9, 2.0])


class ToyModel:
    """IP/CoM = 0.4 + (1 + sigma_r) / (1 + (f * beta)^2): each (beta, sigma_r) gives a distinct curve."""

    f = F

    def ratio(self, beta, sigma_rs):
        return 0.4 + (1 + np.asarray(sigma_rs, dtype=float)[:, None]) / (1 + (F * beta) ** 2)[None, :]

    def grid(self, betas, sigma_rs):
        return np.stack([self.ratio(b, sigma_rs) for b in betas])

    def curves(self, grid):
        return GridCurves(grid, F, self.grid(grid.beta, grid.sigma_r), np.full(len(grid.beta), ""))


MODEL = ToyModel()
G = MODEL.grid(BETAS, SIGMAS)


def _problem(curves, scoring, se=None) -> FitProblem:
    return FitProblem(MODEL, FitGrid(BETAS, SIGMAS), np.atleast_2d(curves), scoring, se)


CENTERS = np.round(np.arange(0.5, 7.95, 0.2), 9)


def test_rmse_by_hand():
    d = 0.01 * np.arange(38) - 0.1
    human = np.linspace(2.0, 0.4, 38)
    sel = CENTERS >= 1.1 - 1e-9  # 1.1 ... 7.9 Hz: 35 bands
    assert sel.sum() == 35
    from_f_min = Scoring("from", f_min=1.1)
    assert from_f_min.score(human + d, human, CENTERS) == pytest.approx(math.sqrt(np.mean(d[sel] ** 2)), rel=1e-12)
    assert Scoring("all").score(human + d, human, CENTERS) == pytest.approx(math.sqrt(np.mean(d**2)), rel=1e-12)
    # a band exactly at f_min counts: f_min = 7.9 leaves one band
    assert Scoring("top", f_min=7.9).score(human + d, human, CENTERS) == pytest.approx(abs(d[-1]), rel=1e-12)
    # stacks of model curves: one value per curve
    stack = np.array([human + d, human - 2 * d, human])
    np.testing.assert_allclose(
        from_f_min.score(stack, human, CENTERS),
        [math.sqrt(np.mean(d[sel] ** 2)), 2 * math.sqrt(np.mean(d[sel] ** 2)), 0.0],
        rtol=1e-12,
    )


def test_rmse_of_one_curve_is_the_plain_mean_and_a_stack_is_the_loop():
    """One data curve: the mean of the squared residuals over its finite bins, bit for bit (unit weights leave
    every sum unchanged). A stack of data curves (the expansion): the same per curve, to the rounding of the
    expansion, eps (sum m^2 + sum y^2) / n relative to the mean square; NaN bins of a curve left out."""
    rng = np.random.default_rng(0)
    Y = G[2, 1] + rng.normal(0, 0.05, (5, F.size))
    Y[1, 3] = np.nan
    E = rmse(G, Y)
    assert E.shape == (5,) + G.shape[:-1]
    for i, y in enumerate(Y):
        ok = np.isfinite(y)
        direct = np.sqrt(np.mean((G[..., ok] - y[ok]) ** 2, axis=-1))
        np.testing.assert_array_equal(rmse(G, y), direct)
        ms = direct**2
        tol = 8 * np.finfo(float).eps * (np.mean(G[..., ok] ** 2, axis=-1) + np.mean(y[ok] ** 2)) / ms
        assert np.all(np.abs(E[i] ** 2 / ms - 1) <= tol), i
    np.testing.assert_allclose(Scoring("all").score(G, Y, F), E, rtol=0, atol=0)
    bad = G.copy()
    bad[1, 2, 4] = np.nan  # an invalid design
    assert np.isnan(rmse(bad, Y)[:, 1, 2]).all() and np.isfinite(rmse(bad, Y)[:, 1, 1]).all()


def test_range_weights_and_log_by_hand():
    rng = np.random.default_rng(1)
    y = G[3, 2] + rng.normal(0, 0.05, F.size)
    se = rng.uniform(0.01, 0.1, F.size)
    m = G[1, 0]
    sel = F >= 1.1 - 1e-9
    by_hand = {
        Scoring("from", f_min=1.1): math.sqrt(np.mean((m - y)[sel] ** 2)),
        Scoring("w", weights="inverse_variance"): math.sqrt(np.sum((m - y) ** 2 / se**2) / np.sum(1 / se**2)),
        Scoring("log", residual="log"): math.sqrt(np.mean((np.log(m) - np.log(y)) ** 2)),
    }
    for sc, want in by_hand.items():
        assert sc.score(G, y[None], F, se[None])[0, 1, 0] == pytest.approx(want, rel=1e-10), sc.name
        assert sc.score(G, y, F, se)[1, 0] == pytest.approx(want, rel=1e-12), sc.name  # one curve: direct
    with pytest.raises(ValueError, match="SE"):
        Scoring("w", weights="inverse_variance").score(G, y[None], F)
    with pytest.raises(ValueError, match="residual"):
        Scoring("bad", residual="square")


def test_every_scoring_recovers_an_exact_curve_and_flags_a_grid_limit():
    se = np.full((2, F.size), 0.02)
    curves = np.vstack([G[2, 1], G[6, 0]])  # beta 0.3, sigma 0.5 (inside); beta 4, sigma 0.1 (two limits)
    for sc in scorings(1.1):
        fit = fit_scored(_problem(curves, sc, se))
        assert fit[["beta", "sigma_r"]].to_numpy().tolist() == [[0.3, 0.5], [4.0, 0.1]], sc.name
        assert fit["censored"].tolist() == [False, True] and fit["at_bound"][1] == "beta_max,sigma_r_min"
        assert fit["score"][0] == pytest.approx(0.0, abs=1e-7) and fit["above_split"].tolist() == [False, True]


def test_the_bins_below_f_min_can_decide_the_fit():
    """Data that follow beta 2 below 1.1 Hz and beta 0.3 above: from 1.1 Hz the fit is beta 0.3 exactly; over
    every bin it is pulled away by the low bins."""
    y = np.where(F < 1.1, G[5, 1], G[2, 1])
    from_fmin = fit_scored(_problem(y, Scoring("from", f_min=1.1)))
    everything = fit_scored(_problem(y, Scoring("all")))
    assert (from_fmin["beta"][0], from_fmin["sigma_r"][0]) == (0.3, 0.5) and from_fmin["score"][0] < 1e-9
    assert (everything["beta"][0], everything["sigma_r"][0]) != (0.3, 0.5)


def test_exact_bootstrap_over_three_trials_matches_brute_force():
    rng = np.random.default_rng(2)
    trials = np.vstack([G[1, 1], G[4, 1], G[5, 2]]) + rng.normal(0, 0.01, (3, F.size))
    got = bootstrap_over_trials(_problem(trials, Scoring("all")), trials)
    # brute force: all 27 ordered resamples, each with probability 1/27
    curves = np.array([trials[list(i)].mean(axis=0) for i in product(range(3), repeat=3)])
    b = fit_scored(_problem(curves, Scoring("all")))["beta"].to_numpy()
    assert got["share_boot_above"] == pytest.approx(np.mean(b > 1.0), abs=1e-12)
    bs = np.sort(b)
    assert got["beta_boot_low"] == bs[0] and got["beta_boot_high"] == bs[-1]  # 1/27 > 2.5 % at both ends
    same = bootstrap_over_trials(_problem(G[2, 1], Scoring("all")), np.vstack([G[2, 1]] * 3))
    assert same == {"beta_boot_low": 0.3, "beta_boot_high": 0.3, "share_boot_above": 0.0}


def test_subject_trials_pivots_each_subject():
    df = pd.DataFrame(
        {
            "subject": [1, 1, 1, 1, 2],
            "trial": [1, 1, 2, 2, 1],
            "f_hz": [0.5, 0.7, 0.5, 0.7, 0.7],
            "ip_ratio": [1, 2, 3, 4, 5],
        }
    )
    out = subject_trials(df, [0.5, 0.7])
    np.testing.assert_array_equal(out[1], [[1, 2], [3, 4]])
    assert np.isnan(out[2][0, 0]) and out[2][0, 1] == 5


def test_censored_values_are_counted_apart_and_the_modes_by_share():
    s = mode_summary([0.2, 0.3, 0.02, 2.0, 3.0], [False, False, True, False, True])
    assert s == {
        "n": 5,
        "n_censored": 2,
        "median_uncensored": 0.3,
        "n_above": 2,
        "n_at_or_below": 3,
        "share_above": 0.4,
    }


def test_group_effects_known_by_construction():
    rng = np.random.default_rng(3)
    b = np.exp(rng.normal(-1.2, 0.4, 60))
    a = 2.0 * b  # every subject twice: the Hodges-Lehmann ratio is 2 exactly
    e = group_effects(a, b)
    assert e["ratio"] == pytest.approx(2.0, rel=1e-12) and e["ratio_low"] < 2 < e["ratio_high"]
    xa, xb = int((a > 1).sum()), int((b > 1).sum())
    assert e["share_a"] == xa / 60 and e["fisher_p"] == pytest.approx(fisher_exact(xa, 60, xb, 60)[1])
    assert e["share_diff_low"] < e["share_diff"] < e["share_diff_high"]
    assert 0.5 < e["auc"] <= 1 and e["mwu_power"] > 0.9
    same = group_effects(b, b)
    assert same["ratio"] == pytest.approx(1.0) and same["auc"] == pytest.approx(0.5)
    assert same["mwu_power"] == pytest.approx(0.05, rel=1e-9)


def test_wording_follows_the_evidence():
    assert effect_wording(0.001, 0.95, (1.2, 2.0), 1).startswith("differ")
    assert effect_wording(0.24, 0.3, (0.8, 1.6), 1).startswith("inconclusive")
    assert effect_wording(0.6, 0.9, (0.95, 1.05), 1).startswith("no difference detected")
