"""Closed-form fit of (beta, sigma_r) to each human group's curve and to each subject's curve, the
two-sample test of the fitted parameters between groups, and the bias of the IP estimators against
their closed forms.

A group's curve is compared with the estimator that made it (config ``human_data.<group>.estimator``):

- ``filter`` (band-pass method of eqs. 9-10, Boehm 2019): the band-weighted closed form of App. 4
  (:func:`dipbalance.core.closed_form.band_weights`) at the analysis band centres;
- ``spectral`` (co-spectral method, dos Santos 2017 as processed by Shiozawa et al. 2024): the
  closed form at the spectral bins weighted by the Hann window's spectral kernel at the Welch settings
  (:func:`dipbalance.core.closed_form.welch_weights`: the expectation of a Welch estimate, with the
  window's leakage; :func:`pointwise_weights` is the co-spectrum at the bins themselves), principal axis
  (``tls``) or regression (``regression``) as ``analysis.spectral.method``.

Both are ``S(sigma_r) = sigma_r^2 A + B`` with the noise components ``(A, B)`` of
:func:`dipbalance.core.closed_form.noise_components` (one LQR design per beta; every sigma_r is then
free), divided by the group's CoM height (the height the source divided by; default the body
model's upright CoM height). The goodness of fit is the RMSE over the frequencies of config ``fit.scoring``
(from ``fit.rmse_f_min`` by default, as the body-model fit; or all of them).

:class:`CurveModel` holds one body model's closed form; :func:`fit_curves` fits any number of curves
on one (beta, sigma_r) grid with one ratio grid (:func:`dipbalance.fit.scoring.rmse` is vectorised over curves and
grid points) and optionally refines each optimum off the grid (:func:`refine_curve`).
:func:`two_sample_test` compares the per-subject parameters of two groups; :func:`mc_vs_closed_form`
and :func:`jackknife_pooled` measure an estimator's Monte Carlo mean against its closed form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd
from scipy import stats
from scipy.optimize import minimize_scalar

from ..core.closed_form import BandWeights, band_weights, noise_components, welch_weights
from ..core.lqr import design
from ..core.model import BodyParams
from ..core.spectral import ip_from_cross_spectra
from ..core.study import pset_id
from .model import ip_from_noise_components
from .scoring import Scoring, at_bound, effect_wording, group_effects

__all__ = [
    "ESTIMATORS",
    "CurveModel",
    "curve_model",
    "fit_curves",
    "refine_curve",
    "near_optimal",
    "subject_curves",
    "rounded",
    "two_sample_test",
    "compare_groups",
    "estimate_vs_closed_form",
    "mc_vs_closed_form",
    "jackknife_pooled",
    "window_summary",
    "SUBJECT_COLUMNS",
    "TEST_COLUMNS",
]

#: Estimators a human group can name (config ``human_data.<group>.estimator``).
ESTIMATORS = ("filter", "spectral")
#: Columns of :func:`fit_curves`, in order.
SUBJECT_COLUMNS = [
    "beta",
    "sigma_r",
    "rmse",
    "n_bins",
    "beta_grid",
    "sigma_r_grid",
    "rmse_grid",
    "at_bound",
    "beta_other_side",
    "sigma_r_other_side",
    "rmse_other_side",
]
#: Columns of :func:`compare_groups`, in order.
TEST_COLUMNS = [
    "parameter",
    "group_a",
    "group_b",
    "n_a",
    "n_b",
    "median_a",
    "median_b",
    "q25_a",
    "q75_a",
    "q25_b",
    "q75_b",
    "at_bound_a",
    "at_bound_b",
    "shapiro_w_a",
    "shapiro_p_a",
    "shapiro_w_b",
    "shapiro_p_b",
    "levene_w",
    "levene_p",
    "welch_t",
    "welch_df",
    "welch_p",
    "gmean_ratio",
    "gmean_ratio_ci95_low",
    "gmean_ratio_ci95_high",
    "mwu_u",
    "mwu_p",
    "prob_superiority",
    "test",
    "statistic",
    "p_value",
    "reason",
    "ratio",
    "ratio_low",
    "ratio_high",
    "auc",
    "mwu_power",
    "share_a",
    "share_b",
    "share_diff",
    "share_diff_low",
    "share_diff_high",
    "fisher_p",
    "fisher_power",
    "low_mode_ratio",
    "low_mode_ratio_low",
    "low_mode_ratio_high",
    "n_censored_a",
    "n_censored_b",
    "median_uncensored_a",
    "median_uncensored_b",
    "wording",
]


# ============================================================================ the closed form of a group
class CurveModel:
    """Closed-form IP / CoM height of one body model at fixed alpha on one frequency layout.

    Parameters
    ----------
    body : BodyParams
    alpha : float
        Overall control cost of eq. (7).
    weights : BandWeights
        Band weighting (filter estimator) or :func:`pointwise_weights` (co-spectral estimator).
    height : float, optional
        CoM height the IP is divided by (default ``body.com_height_upright``).
    method : {"tls", "regression"}
    Q : optional
        LQR state weight (default ``I4``).

    ``(A, B)`` are cached per beta, so a sigma_r costs nothing once its beta was designed.
    """

    def __init__(
        self,
        body: BodyParams,
        alpha: float,
        weights: BandWeights,
        height: float | None = None,
        method: str = "tls",
        Q=None,
    ):
        self.body, self.alpha, self.w, self.method, self.Q = body, float(alpha), weights, method, Q
        self.height = float(body.com_height_upright if height is None else height)
        self._cache: dict = {}

    @property
    def f(self) -> np.ndarray:
        return self.w.centers

    def comps(self, beta: float):
        key = float(beta)
        if key not in self._cache:
            g = design(self.body, self.alpha, key, self.Q)
            if not np.all(np.isfinite(g.K)) or np.any(g.poles_closed.real >= 0):
                raise ValueError(f"{self.body.name}: LQR closed loop unstable at alpha={self.alpha:g}, beta={key:g}")
            self._cache[key] = noise_components(self.body, g.K, self.w)
        return self._cache[key]

    def ratio(self, beta: float, sigma_rs) -> np.ndarray:
        """IP / CoM height, shape ``(n_sigma, n_f)``."""
        return ip_from_noise_components(*self.comps(beta), sigma_rs, self.method) / self.height

    def grid(self, betas, sigma_rs) -> np.ndarray:
        """IP / CoM height over the grid, shape ``(n_beta, n_sigma, n_f)``."""
        return np.stack([self.ratio(b, sigma_rs) for b in np.atleast_1d(betas)])


def curve_model(
    body: BodyParams,
    alpha: float,
    estimator: str,
    fs: float,
    ip_settings,
    spectral_settings,
    height: float | None = None,
    Q=None,
) -> CurveModel:
    """The :class:`CurveModel` of a group made with ``estimator`` (``"filter"``: band-weighted at the
    band centres of ``ip_settings`` for records at ``fs`` Hz; ``"spectral"``: at the bins of
    ``spectral_settings``, weighted by its Welch window's kernel (:func:`welch_weights`), with its method)."""
    if estimator == "filter":
        return CurveModel(body, alpha, band_weights(fs, ip_settings), height, "tls", Q)
    if estimator == "spectral":
        ss = spectral_settings
        w = welch_weights(ss.bins(), ss.fs, ss.segment()[0])
        return CurveModel(body, alpha, w, height, ss.method, Q)
    raise ValueError(f"estimator {estimator!r} is not one of {list(ESTIMATORS)}")


# ============================================================================ fits
def _profile_sigma(model: CurveModel, scoring: Scoring, curve, beta: float, log_sigma) -> tuple[float, float]:
    """The best sigma_r (scan of ``log_sigma``, then a bounded minimisation between the scan's
    neighbours of its minimum) and its RMSE at ``beta``."""
    r = scoring.score(model.ratio(beta, np.exp(log_sigma)), curve, model.f)
    k = int(np.nanargmin(r))
    lo, hi = log_sigma[max(k - 1, 0)], log_sigma[min(k + 1, len(log_sigma) - 1)]
    res = minimize_scalar(
        lambda x: float(scoring.score(model.ratio(beta, [math.exp(x)]), curve, model.f)[0]),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-5},
    )
    if res.fun <= r[k]:
        return math.exp(res.x), float(res.fun)
    return float(math.exp(log_sigma[k])), float(r[k])


def refine_curve(model: CurveModel, scoring: Scoring, curve, betas, sigma_rs, start: Mapping) -> dict:
    """Minimum of the RMSE off the grid, from the grid optimum ``start`` (``beta``, ``sigma_r``, ``rmse``).

    The profile ``min_sigma rmse(beta, sigma)`` (sigma_r within the grid's range) is minimised in
    log beta between the grid neighbours of ``start["beta"]``; both stay within the grid's range.
    Returns ``start`` if the refinement is not better.
    """
    curve = np.asarray(curve, dtype=float)
    bs = np.unique(np.asarray(betas, dtype=float))
    ls = np.linspace(math.log(min(sigma_rs)), math.log(max(sigma_rs)), 49)
    k = int(np.argmin(np.abs(bs - float(start["beta"]))))
    lo, hi = math.log(bs[max(k - 1, 0)]), math.log(bs[min(k + 1, len(bs) - 1)])
    if lo == hi:
        beta = float(bs[k])
    else:
        res = minimize_scalar(
            lambda x: _profile_sigma(model, scoring, curve, math.exp(x), ls)[1],
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-4},
        )
        beta = math.exp(res.x)
    s, r = _profile_sigma(model, scoring, curve, beta, ls)
    if not r < float(start["rmse"]):
        return {"beta": float(start["beta"]), "sigma_r": float(start["sigma_r"]), "rmse": float(start["rmse"])}
    return {"beta": float(beta), "sigma_r": float(s), "rmse": float(r)}


def _other_side(E_i: np.ndarray, betas, sigma_rs, beta: float, split: float) -> tuple[float, float, float]:
    """The best grid point with beta on the other side of ``split`` than ``beta`` (NaN if none)."""
    other = betas > split if beta <= split else betas <= split
    if not other.any():
        return float("nan"), float("nan"), float("nan")
    sub = np.where(other[:, None], E_i, np.inf)
    ib, js = np.unravel_index(int(np.argmin(sub)), sub.shape)
    return float(betas[ib]), float(sigma_rs[js]), float(E_i[ib, js])


def fit_curves(
    model: CurveModel,
    betas,
    sigma_rs,
    curves,
    refine: bool = True,
    beta_split: float = 1.0,
    scoring: Scoring | None = None,
) -> tuple[pd.DataFrame, np.ndarray]:
    """Fit (beta, sigma_r) to each curve: the grid optimum of :meth:`Scoring.score`, then optionally
    :func:`refine_curve`, scoring the bins of ``scoring`` (an equal-weight linear
    :class:`~dipbalance.fit.scoring.Scoring`, config ``fit.scoring``; None: every bin).

    Parameters
    ----------
    model : CurveModel
    betas, sigma_rs : sequence of float
        The grid (:func:`dipbalance.fit.grid.grid_values`).
    curves : array_like, shape (n_curves, n_f)
        IP / CoM height at ``model.f`` (NaN: no value).
    refine : bool
    beta_split : float
    scoring : Scoring, optional

    Returns
    -------
    fits : pandas.DataFrame
        One row per curve, :data:`SUBJECT_COLUMNS` (``*_grid``: the grid optimum; ``beta``,
        ``sigma_r``, ``rmse``: the refined one, or the grid one without ``refine``; ``at_bound``:
        which grid limits the optimum lies on, e.g. ``"beta_max"``, empty if none; ``*_other_side``: the
        best grid point with beta on the other side of ``beta_split``, 1 by default: ankle torque cheaper
        than hip torque in eq. 7 for beta < 1, dearer for beta > 1; the RMSE can have a minimum on each side).
    rmse : ndarray, shape (n_curves, n_beta, n_sigma)
        The RMSE grid.
    """
    betas = np.asarray(betas, dtype=float)
    sigma_rs = np.asarray(sigma_rs, dtype=float)
    Y = np.atleast_2d(np.asarray(curves, dtype=float))
    scoring = scoring or Scoring("all_bins")
    E = scoring.score(model.grid(betas, sigma_rs), Y, model.f)
    rows = []
    for i in range(len(Y)):
        ib, js = np.unravel_index(int(np.nanargmin(E[i])), E[i].shape)
        start = {"beta": float(betas[ib]), "sigma_r": float(sigma_rs[js]), "rmse": float(E[i, ib, js])}
        best = refine_curve(model, scoring, Y[i], betas, sigma_rs, start) if refine else start
        alt = _other_side(E[i], betas, sigma_rs, best["beta"], beta_split)
        rows.append(
            {
                **best,
                "n_bins": int((scoring.bin_weights(model.f, Y[i]) > 0).sum()),
                "beta_grid": start["beta"],
                "sigma_r_grid": start["sigma_r"],
                "rmse_grid": start["rmse"],
                "at_bound": at_bound(best["beta"], best["sigma_r"], betas, sigma_rs),
                "beta_other_side": alt[0],
                "sigma_r_other_side": alt[1],
                "rmse_other_side": alt[2],
            }
        )
    return pd.DataFrame(rows, columns=SUBJECT_COLUMNS), E


def near_optimal(E: np.ndarray, betas, sigma_rs, rel: float = 0.05) -> dict:
    """Range of the grid's beta and sigma_r values whose RMSE (one curve's grid ``E``, ``(n_beta, n_sigma)``)
    is within ``rel`` of its minimum: how well the curve determines each parameter."""
    ib, js = np.nonzero(E <= (1 + rel) * np.nanmin(E))
    b, s = np.asarray(betas, dtype=float)[ib], np.asarray(sigma_rs, dtype=float)[js]
    return {"rel": float(rel), "beta": [float(b.min()), float(b.max())], "sigma_r": [float(s.min()), float(s.max())]}


def rounded(opt: Mapping, model: CurveModel, scoring: Scoring, curve, digits: int = 3) -> dict:
    """The optimum with beta and sigma_r rounded to ``digits`` significant digits (short set ids,
    as the grid's), its RMSE recomputed there, and its set id for the model's body."""
    b, s = (float(f"{float(opt[k]):.{digits}g}") for k in ("beta", "sigma_r"))
    r = float(scoring.score(model.ratio(b, [s]), np.asarray(curve, dtype=float), model.f)[0])
    return {"beta": b, "sigma_r": s, "rmse": r, "pset": pset_id(model.body.name, model.alpha, b, s)}


def subject_curves(trials: pd.DataFrame, freqs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each subject's mean curve over its trials (NaN values left out of the mean).

    Parameters
    ----------
    trials : pandas.DataFrame
        Columns ``subject, trial, f_hz, ip_ratio`` (:func:`dipbalance.io.read_human_subjects`).
    freqs : array_like
        The frequencies of the curves, in order.

    Returns
    -------
    subjects : ndarray of int, shape (n,)
    curves : ndarray, shape (n, n_f)
        NaN where a subject has no value in any trial.
    n_trials : ndarray of int, shape (n,)
    """
    freqs = np.asarray(freqs, dtype=float)
    df = trials.assign(k=np.searchsorted(freqs, trials["f_hz"].to_numpy(float) - 1e-9))
    mean = df.groupby(["subject", "k"])["ip_ratio"].mean().unstack("k").reindex(columns=range(len(freqs)))
    n = df.groupby("subject")["trial"].nunique().reindex(mean.index)
    return mean.index.to_numpy(int), mean.to_numpy(float), n.to_numpy(int)


# ============================================================================ between-group test
def _reason(parameter: str, sw_a, sw_b, lev, names) -> str:
    return (
        "no normality pre-test chooses the test: the two-sided Mann-Whitney U test (rank-based), with the "
        f"Hodges-Lehmann ratio of {parameter} and its 95 % CI as the effect; for reference only, Shapiro-Wilk on "
        f"log {parameter}: p = {sw_a.pvalue:.3g} ({names[0]}), {sw_b.pvalue:.3g} ({names[1]}); Levene "
        f"(median-centred) on log {parameter}: p = {lev.pvalue:.3g} (unequal spreads: U tests stochastic "
        "dominance rather than a pure shift)"
    )


def two_sample_test(a, b, parameter: str = "beta", names=("a", "b"), alpha: float = 0.05) -> dict:
    """Two-sample comparison of a positive parameter between two groups of subjects.

    Assumptions checked on the log values (the parameters are ratios, fitted on a log grid):
    Shapiro-Wilk per group and Levene's test (median-centred, Brown-Forsythe). Both tests are
    computed: Welch's t-test on the logs (``welch_*``; ``gmean_ratio`` = ratio of geometric means
    a / b and its 95 % CI) and the two-sided Mann-Whitney U test (``mwu_*``; ``prob_superiority`` =
    P(a > b) + P(a = b) / 2 = U / (n_a n_b)). No pre-test chooses between them: ``test``,
    ``statistic`` and ``p_value`` are Mann-Whitney's (the per-subject estimates can be bimodal and
    censored at a grid limit, which no normal model describes); ``reason`` says so. ``alpha``: unused,
    kept for callers.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    la, lb = np.log(a), np.log(b)
    sw_a, sw_b = stats.shapiro(la), stats.shapiro(lb)
    lev = stats.levene(la, lb, center="median")
    welch = stats.ttest_ind(la, lb, equal_var=False)
    ci = welch.confidence_interval(0.95)
    mwu = stats.mannwhitneyu(a, b, alternative="two-sided")
    test, reason = "mann_whitney_u", _reason(parameter, sw_a, sw_b, lev, names)
    chosen = (float(mwu.statistic), float(mwu.pvalue))
    return {
        "shapiro_w_a": float(sw_a.statistic),
        "shapiro_p_a": float(sw_a.pvalue),
        "shapiro_w_b": float(sw_b.statistic),
        "shapiro_p_b": float(sw_b.pvalue),
        "levene_w": float(lev.statistic),
        "levene_p": float(lev.pvalue),
        "welch_t": float(welch.statistic),
        "welch_df": float(welch.df),
        "welch_p": float(welch.pvalue),
        "gmean_ratio": float(np.exp(la.mean() - lb.mean())),
        "gmean_ratio_ci95_low": float(np.exp(ci.low)),
        "gmean_ratio_ci95_high": float(np.exp(ci.high)),
        "mwu_u": float(mwu.statistic),
        "mwu_p": float(mwu.pvalue),
        "prob_superiority": float(mwu.statistic) / (len(a) * len(b)),
        "test": test,
        "statistic": chosen[0],
        "p_value": chosen[1],
        "reason": reason,
    }


def compare_groups(fits: pd.DataFrame, parameters=("beta", "sigma_r"), alpha: float = 0.05) -> pd.DataFrame:
    """:func:`two_sample_test` of every parameter for every pair of groups in ``fits`` (columns
    ``group``, the parameters and ``at_bound``), in order of first appearance, with the effect sizes, CIs
    and powers of :func:`dipbalance.fit.scoring.group_effects` (split at 1), the censored counts (on a grid
    limit of the parameter), the medians of the uncensored values and the ``wording`` the evidence allows;
    :data:`TEST_COLUMNS`."""
    groups = list(dict.fromkeys(fits["group"].astype(str)))
    rows = []
    for i, ga in enumerate(groups):
        for gb in groups[i + 1 :]:
            A, B = fits[fits["group"] == ga], fits[fits["group"] == gb]
            for p in parameters:
                x, y = A[p].to_numpy(float), B[p].to_numpy(float)
                qa, qb = np.percentile(x, [25, 75]), np.percentile(y, [25, 75])
                rows.append(
                    {
                        "parameter": p,
                        "group_a": ga,
                        "group_b": gb,
                        "n_a": len(x),
                        "n_b": len(y),
                        "median_a": float(np.median(x)),
                        "median_b": float(np.median(y)),
                        "q25_a": qa[0],
                        "q75_a": qa[1],
                        "q25_b": qb[0],
                        "q75_b": qb[1],
                        "at_bound_a": int(A["at_bound"].str.contains(p).sum()),
                        "at_bound_b": int(B["at_bound"].str.contains(p).sum()),
                        **two_sample_test(x, y, p, (ga, gb), alpha),
                        **_effects(x, y, A["at_bound"].str.contains(p), B["at_bound"].str.contains(p), alpha),
                    }
                )
    return pd.DataFrame(rows, columns=TEST_COLUMNS)


def _effects(x, y, cens_a, cens_b, level: float) -> dict:
    e = group_effects(x, y, 1.0, level)
    ca, cb = np.asarray(cens_a, dtype=bool), np.asarray(cens_b, dtype=bool)
    p = stats.mannwhitneyu(x, y, alternative="two-sided").pvalue
    words = effect_wording(float(p), e["mwu_power"], (e["ratio_low"], e["ratio_high"]), 1.0, level)
    share = effect_wording(e["fisher_p"], e["fisher_power"], (e["share_diff_low"], e["share_diff_high"]), 0.0, level)
    return {
        **e,
        "n_censored_a": int(ca.sum()),
        "n_censored_b": int(cb.sum()),
        "median_uncensored_a": float(np.median(x[~ca])) if (~ca).any() else math.nan,
        "median_uncensored_b": float(np.median(y[~cb])) if (~cb).any() else math.nan,
        "wording": f"locations {words}; shares above 1 {share}",
    }


# ============================================================================ estimator bias
def estimate_vs_closed_form(mean, se, n_trials, closed_form) -> dict:
    """An estimate (``mean`` with standard error ``se`` per frequency) against the closed-form expectation.

    Returns ``n_trials``, ``mc_mean``, ``mc_se``, ``closed_form``, ``bias`` (mean - closed form),
    ``rel_bias`` (bias / closed form), ``rel_se`` and ``z`` (bias / SE), as arrays.
    """
    mean, se, cf = (np.asarray(v, dtype=float) for v in (mean, se, closed_form))
    return {
        "n_trials": np.broadcast_to(n_trials, mean.shape),
        "mc_mean": mean,
        "mc_se": se,
        "closed_form": cf,
        "bias": mean - cf,
        "rel_bias": (mean - cf) / cf,
        "rel_se": se / np.abs(cf),
        "z": (mean - cf) / se,
    }


def mc_vs_closed_form(ip_trials, closed_form) -> dict:
    """Monte Carlo mean of per-trial IP estimates (``(n_trials, n_f)``) against the closed form, per
    frequency, with SE = SD / sqrt(n) (:func:`estimate_vs_closed_form`)."""
    ip = np.atleast_2d(np.asarray(ip_trials, dtype=float))
    n = np.sum(np.isfinite(ip), axis=0)
    return estimate_vs_closed_form(np.nanmean(ip, axis=0), np.nanstd(ip, axis=0, ddof=1) / np.sqrt(n), n, closed_form)


def jackknife_pooled(G: np.ndarray, method: str = "tls") -> tuple[np.ndarray, np.ndarray]:
    """IP of the trial-averaged cross-spectra ``G`` (``(n_trials, n_f, 2, 2)``) and its jackknife SE
    (leave one trial out)."""
    n = G.shape[0]
    pooled = ip_from_cross_spectra(G.mean(axis=0), method)
    loo = ip_from_cross_spectra((G.sum(axis=0)[None] - G) / (n - 1), method)
    se = np.sqrt((n - 1) / n * np.sum((loo - loo.mean(axis=0)) ** 2, axis=0))
    return pooled, se


def window_summary(bias: pd.DataFrame, lo: float, hi: float, keys=("pset", "estimator")) -> pd.DataFrame:
    """Per set and estimator: the bias over the frequencies in ``[lo, hi]`` Hz (``n_freqs``; mean
    ``bias_m`` and ``rel_bias``; mean ``|rel_bias|``; the largest ``|z|``)."""
    sel = bias[(bias["f_hz"] >= lo - 1e-9) & (bias["f_hz"] <= hi + 1e-9)]
    g = sel.groupby(list(keys), sort=False)
    out = pd.DataFrame(
        {
            "n_freqs": g["f_hz"].size(),
            "f_min_hz": g["f_hz"].min(),
            "f_max_hz": g["f_hz"].max(),
            "mean_bias_m": g["bias_m"].mean(),
            "mean_rel_bias": g["rel_bias"].mean(),
            "mean_abs_rel_bias": g["rel_bias"].apply(lambda v: float(np.mean(np.abs(v)))),
            "max_abs_z": g["z"].apply(lambda v: float(np.max(np.abs(v)))),
        }
    )
    return out.reset_index()
