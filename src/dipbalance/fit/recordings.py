"""Three-parameter fit (beta, sigma_r, omega) of the cross-weighted controller to recorded IP curves,
as the post-stroke study (Shiozawa, Sugimoto-Dimitrova, Gruben & Hogan, under review; code
rikasd/zIP_poststroke, ``search_params_bestfit.m``), with a local refinement and uncertainties, and the
within-person and between-group comparisons of the fitted parameters.

Model (:func:`recording_model`): the double inverted pendulum of the group's body, LQR with ``Q = I4`` and
``R = alpha [[beta, omega], [omega, 1/beta]]`` (alpha = 1e6; :class:`~dipbalance.fit.controller.LQR`, all
designs in one batch), motor noise ``diag(sigma_r^2, 1)``; the IP ratio is the pointwise closed form at the
band centres (or bins) by the definition that made the curve (the ``estimator`` of its ``ip_trials``; the
source's ``bpf_geom``: the regression slope ``Re S(theta_F, CoP) / S(theta_F, theta_F)``,
:func:`dipbalance.fit.model.pointwise_ip`) divided by the group's CoM height (0.56 x mean height). The
objective is the RMSE over the 11 bands against the group's mean curve (a masked value, its goodness of
fit below ``recordings.estimator.min_gof``, is NaN and left out).

The source's grid (:data:`SOURCE_GRID`): beta in {0.01, 0.05, 0.1, 0.2, ..., 3.0} (32), sigma_r in
{0.01, 0.05, 0.1, 0.2, ..., 3.0, 5, 10, 15, 20} (36), omega in {-1.0, -0.9, ..., 1.0} (21):
24,192 cells. A cell whose ``R`` is not positive definite (smallest eigenvalue of ``R / alpha`` <=
1e-4; omega = +/-1 always) is invalid, with that reason. The grid is vectorised: one batched LQR
for every (beta, omega) (:func:`dipbalance.core.lqr.lqr_gains_batch`), one frequency response per
design, and every sigma_r from the same noise components (``S = sigma_r^2 A + B``). The refinement is the
engine's Nelder-Mead (:data:`REFINEMENT`).

Uncertainty of each parameter:

- profile (:func:`~dipbalance.fit.engine.profile_fit`): at each value of one parameter the RMSE re-minimised
  over the other two (Nelder-Mead with the parameter held); the interval is where
  ``SSR_profile <= SSR_min (1 + F(0.95; 1, n - 3) / (n - 3))`` against the refined optimum (the
  profile-likelihood interval of nonlinear least squares with ``n`` = 11 bins treated as independent, which
  they are not quite: an approximation; :data:`INTERVAL`), its ends found by root finding, so it contains the
  refined optimum; a profile point below the refined optimum restarts the refinement from it;
- bootstrap over subjects: subjects drawn with replacement (all their records), the group curve
  rebuilt with its 3-SD exclusion, the grid argmin refitted; the 2.5-97.5 % percentiles.

An optimum at a bound, a grid limit or the edge of omega's valid region at its beta (where ``R / alpha``'s
smallest eigenvalue reaches 1e-4; :func:`~dipbalance.fit.engine.optimum_bounds`, to the refinement's
``xatol``), is named per parameter (``beta_bound``, ``sigma_r_bound``, ``omega_bound``: ``grid_min``,
``grid_max``, ``valid_min``, ``valid_max``) and listed in ``at_bound``; its interval is one-sided, the bound
its end on that side. ``*_lo_bound`` / ``*_hi_bound`` say what sets each end: ``""`` a crossing of the
threshold; the parameter's own bound (an optimum at a bound, or a profile within the threshold up to the
parameter's limit): an open end, beyond which the data may allow more; ``omega:valid_max`` (say) a crossing
where the re-minimised omega is at the edge of its valid region: near the edge the fitted curve can change
abruptly with omega, so the profile can jump there and the end is where that edge stops it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from ..core.anthropometry import body_from_anthropometry
from ..core.model import BodyParams, body_from_config
from ..core.recordings import group_curve
from .controller import LQR
from .engine import (
    FitProblem,
    Interval,
    Simplex,
    grid_search,
    optimum_bounds,
    profile_fit,
    refit_replicates,
)
from .model import PARAMS, CurveModel, FitGrid, GridCurves, Layout
from .scoring import Scoring

__all__ = [
    "SOURCE_GRID",
    "SOURCE_ALPHA",
    "REFINEMENT",
    "INTERVAL",
    "GroupBody",
    "FitSettings",
    "recording_model",
    "grid_curves",
    "bootstrap_subjects",
    "fit_curve",
    "record_curves",
    "fit_group",
    "fit_subjects",
    "fitted_curve",
    "CURVE_COLUMNS",
    "paired_comparison",
    "effect_vs_reference",
    "PARAMS",
    "SIMULATED_COLUMNS",
    "simulated_table",
]


def _tenths(lo: int, hi: int) -> tuple:
    return tuple(round(0.1 * i, 10) for i in range(lo, hi + 1))


#: The post-stroke study's grid (24,192 cells) and controller cost.
SOURCE_GRID = FitGrid(
    beta=(0.01, 0.05, *_tenths(1, 30)),
    sigma_r=(0.01, 0.05, *_tenths(1, 30), 5.0, 10.0, 15.0, 20.0),
    omega=_tenths(-10, 10),
)
SOURCE_ALPHA = 1e6
#: Nelder-Mead from the best cell in (log beta, log sigma_r, omega) within the grid's box.
REFINEMENT = Simplex(xatol=1e-4, fatol=1e-7)
#: The profile-likelihood interval of each parameter.
INTERVAL = Interval("f_test", level=0.95)
#: The objective: the RMSE over every band a curve has.
SCORING = Scoring("all_bins")


@dataclass(frozen=True)
class GroupBody:
    """A recording group's body in the fit and the CoM height the closed form is divided by (m): the de Leva
    body of the group's mean mass and height (:func:`~dipbalance.core.anthropometry.body_from_anthropometry`)
    and ``com_height_factor`` x height, or a config body model and its upright CoM height."""

    body: BodyParams
    com_height: float

    @classmethod
    def from_config(cls, body, body_spec: Mapping | None, com_height_factor: float) -> GroupBody:
        """From a group's ``body`` (``{mass_kg, height_m}``, or a body model name with its ``body_models`` entry
        ``body_spec``) and the estimator's ``com_height_factor``."""
        if isinstance(body, str):
            b = body_from_config(body, body_spec)
            return cls(b, b.com_height_upright)
        return cls(body_from_anthropometry(body["mass_kg"], body["height_m"]), com_height_factor * body["height_m"])


@dataclass(frozen=True)
class FitSettings:
    """Config ``recordings.fit``: the controller cost ``alpha``, the grid, and the bootstrap's size and seed."""

    alpha: float
    grid: FitGrid
    n_boot: int
    seed: int

    @classmethod
    def from_config(cls, fit: Mapping) -> FitSettings:
        grid = FitGrid(*(tuple(float(v) for v in fit[k]) for k in PARAMS))
        return cls(float(fit["alpha"]), grid, int(fit["n_boot"]), int(fit["seed"]))


def recording_model(group: GroupBody, alpha: float, f_hz, Q=None, estimator: str = "bpf_geom") -> CurveModel:
    """The closed-form IP ratio of the group's body (module docstring) at the frequencies ``f_hz`` by the
    definition ``estimator``."""
    layout = Layout.pointwise(f_hz, estimator)
    return CurveModel(group.body, LQR(alpha, Q, solver="batch"), layout, group.com_height, strict=False)


def grid_curves(
    body: BodyParams,
    f_hz,
    com_height: float,
    grid: FitGrid = SOURCE_GRID,
    alpha: float = SOURCE_ALPHA,
    Q=None,
    estimator: str = "bpf_geom",
) -> GridCurves:
    """Closed-form IP ratio of every cell (module docstring), vectorised over the designs."""
    return recording_model(GroupBody(body, com_height), alpha, f_hz, Q, estimator).curves(grid)


def bootstrap_subjects(problem: FitProblem, records, subjects, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    """Grid refits of the group curve of records resampled by subject (module docstring).

    Parameters
    ----------
    records : ndarray, shape (n_records, n_f)
        The group's per-record IP ratios (both legs of every trial for the controls).
    subjects : sequence, length n_records
        Each record's subject.

    Returns
    -------
    ndarray, shape (n_boot, 3)
        ``beta, sigma_r, omega`` of each replicate's best cell.
    """
    records = np.asarray(records, dtype=float)
    subjects = np.asarray(subjects)
    names = np.unique(subjects)
    rows = [np.flatnonzero(subjects == s) for s in names]
    targets = np.empty((n_boot, records.shape[1]))
    for b in range(n_boot):
        pick = rng.integers(0, len(names), len(names))
        targets[b] = group_curve(records[np.concatenate([rows[p] for p in pick])]).mean
    return refit_replicates(problem, targets)


def fit_curve(problem: FitProblem, records=None, subjects=None, rng: np.random.Generator | None = None, n_boot=None):
    """Grid fit, refinement, continuous profile intervals, bounds and (with ``records``, by ``subjects``) the
    bootstrap over subjects of the problem's one curve (``(1, n_f)``); a flat dict (``*_grid``, ``*_lo``/``*_hi``
    profile, ``*_bound``, ``*_lo_bound``/``*_hi_bound``, ``at_bound``, ``*_boot_lo``/``*_boot_hi``; module
    docstring)."""
    t = problem.curves[0]
    search = grid_search(problem)
    best = search.best(0)
    out = {f"{k}_grid": v for k, v in best.items()}
    n_bins = int(np.isfinite(t).sum())
    opt, profiles = profile_fit(problem, t, best, REFINEMENT, INTERVAL, search.rmse[0], n_bins)
    out.update(opt)
    bounds = optimum_bounds(problem, opt, REFINEMENT.xatol)
    for name, prof in profiles.items():
        out[f"{name}_lo"], out[f"{name}_hi"] = prof["lo"], prof["hi"]
        out[f"{name}_bound"] = bounds[name]
        out[f"{name}_lo_bound"], out[f"{name}_hi_bound"] = prof["lo_bound"], prof["hi_bound"]
    out["at_bound"] = ",".join(n for n in problem.grid.params if bounds[n])
    if records is not None and len(np.unique(subjects)) > 1:
        boot = bootstrap_subjects(problem, records, subjects, rng or np.random.default_rng(0), n_boot)
        for k, name in enumerate(PARAMS):
            out[f"{name}_boot_lo"], out[f"{name}_boot_hi"] = (float(v) for v in np.percentile(boot[:, k], [2.5, 97.5]))
    return out


def record_curves(df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, pd.DataFrame]:
    """``(f, per-record curves, record index)`` of a group's ``ip_trials`` table (one row per leg-record and
    band), the masked values NaN: what :func:`fit_group` and :func:`fit_subjects` take."""
    values = df["ip_ratio"].where(~df["masked"].astype(bool))
    wide = values.set_axis(pd.MultiIndex.from_frame(df[["subject", "record", "leg", "f_hz"]])).unstack("f_hz")
    wide = wide.sort_index().sort_index(axis=1)
    return wide.columns.to_numpy(float), wide.to_numpy(float), wide.index.to_frame(index=False)


def _problem(model: CurveModel, settings: FitSettings, curve) -> FitProblem:
    return FitProblem(model, settings.grid, np.asarray(curve, dtype=float)[None], SCORING)


def fit_group(name: str, records, subjects, model: CurveModel, settings: FitSettings) -> dict:
    """Three-parameter fit of a group's curve (the mean of its per-record curves ``records`` with the 3-SD
    exclusion, :func:`~dipbalance.core.recordings.group_curve`; :func:`fit_curve`), bootstrap over
    ``subjects`` (each record's): one row with ``group``, ``n_subjects``, ``n_records``."""
    row = {"group": name, "n_subjects": int(len(np.unique(subjects))), "n_records": len(records)}
    rng = np.random.default_rng(settings.seed)
    problem = _problem(model, settings, group_curve(records).mean)
    row.update(fit_curve(problem, records, np.asarray(subjects), rng, settings.n_boot))
    return row


def fit_subjects(name: str, records, index: pd.DataFrame, model: CurveModel, settings: FitSettings) -> pd.DataFrame:
    """The same fit for each subject's curve (the mean of the subject's leg-records, NaN ones left out;
    ``index``: each record's ``subject``, ``record``, ``leg``), the bootstrap over the subject's records where
    there is more than one: one row per subject, in order of first appearance (a subject with no value left,
    every one masked, has no parameters and ``at_bound`` says so)."""
    rows = []
    rng = np.random.default_rng(settings.seed)
    for subject, idx in index.groupby("subject", sort=False).groups.items():
        sub = records[np.asarray(idx)]
        labels = (index.loc[idx, "record"].astype(str) + "/" + index.loc[idx, "leg"].astype(str)).to_numpy()
        row = {"group": name, "subject": subject, "n_records": len(sub)}
        curve = _nanmean(sub)
        if np.isfinite(curve).any():
            row.update(fit_curve(_problem(model, settings, curve), sub, labels, rng, settings.n_boot))
        else:  # every value masked (recordings.estimator.min_gof): nothing to fit
            row["at_bound"] = "no value left to fit"
        rows.append(row)
    return pd.DataFrame(rows)


def _nanmean(records: np.ndarray) -> np.ndarray:
    """Per frequency, the mean of the finite values (NaN where there is none)."""
    finite = np.isfinite(records)
    n = finite.sum(axis=0)
    total = np.where(finite, records, 0.0).sum(axis=0)
    return np.where(n > 0, total / np.maximum(n, 1), np.nan)


#: Columns of a group's ``curve.parquet``: the fitted closed form on a fine grid and at the data's frequencies.
CURVE_COLUMNS = ["group", "f_hz", "ip_ratio", "at_data"]


def fitted_curve(
    name: str, fit_row: Mapping, f_data, group: GroupBody, alpha: float, n_fine: int = 200, estimator="bpf_geom"
):
    """The closed form (by the definition ``estimator``) of a group's refined fit (``beta, sigma_r, omega``) at
    ``n_fine`` frequencies across the data's range and at the data's own frequencies (``at_data``):
    :data:`CURVE_COLUMNS`."""
    f_data = np.asarray(f_data, dtype=float)
    fine = np.linspace(f_data.min(), f_data.max(), n_fine)
    parts = []
    for f, at in ((fine, False), (f_data, True)):
        model = recording_model(group, alpha, f, estimator=estimator)
        if model.components(fit_row["beta"], fit_row["omega"]) is None:
            raise ValueError(f"no stabilising LQR for beta={fit_row['beta']!r}, omega={fit_row['omega']!r}")
        ratio = model.ratio(fit_row["beta"], [fit_row["sigma_r"]], fit_row["omega"])[0]
        parts.append(pd.DataFrame({"group": name, "f_hz": f, "ip_ratio": ratio, "at_data": at}))
    return pd.concat(parts, ignore_index=True)[CURVE_COLUMNS]


def _rank_biserial(d: np.ndarray) -> float:
    """Matched-pairs rank-biserial correlation ``(W+ - W-) / (W+ + W-)`` of the nonzero differences."""
    d = d[d != 0]
    if d.size == 0:
        return 0.0
    r = stats.rankdata(np.abs(d))
    return float((r[d > 0].sum() - r[d < 0].sum()) / r.sum())


def paired_comparison(a, b, rng: np.random.Generator, n_boot: int = 2000, level: float = 0.95) -> dict:
    """Within-person comparison of one parameter (e.g. paretic vs non-paretic leg of each subject).

    The two-sided Wilcoxon signed-rank test of ``a - b`` (``scipy.stats.wilcoxon``; zero differences
    dropped), its effect size the matched-pairs rank-biserial correlation, and percentile bootstrap
    intervals (pairs resampled) of the median difference and of the rank-biserial correlation.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = a - b
    w = stats.wilcoxon(a, b)
    idx = rng.integers(0, len(d), (n_boot, len(d)))
    med = np.median(d[idx], axis=1)
    rb = np.array([_rank_biserial(d[i]) for i in idx])
    q = [50 * (1 - level), 50 * (1 + level)]
    return {
        "n_pairs": len(d),
        "median_diff": float(np.median(d)),
        "median_diff_ci_lo": float(np.percentile(med, q[0])),
        "median_diff_ci_hi": float(np.percentile(med, q[1])),
        "wilcoxon_w": float(w.statistic),
        "wilcoxon_p": float(w.pvalue),
        "rank_biserial": _rank_biserial(d),
        "rank_biserial_ci_lo": float(np.percentile(rb, q[0])),
        "rank_biserial_ci_hi": float(np.percentile(rb, q[1])),
    }


def effect_vs_reference(x, y, alpha: float = 0.05) -> dict:
    """A group's parameter ``x`` against a reference group's ``y`` (e.g. a post-stroke leg vs controls).

    Hedges' g (the standardised mean difference with the small-sample factor
    ``J = 1 - 3 / (4 (n1 + n2) - 9)``) and its normal-approximation interval,
    ``SE = sqrt((n1 + n2) / (n1 n2) + g^2 / (2 (n1 + n2)))``; the probability of superiority
    ``P(x > y) + P(x = y) / 2`` (Mann-Whitney U / (n1 n2)) with the U test's p; and the power of the
    two-sided two-sample t test at ``alpha`` for an effect of the observed size with these group sizes
    (noncentral t, ``ncp = g sqrt(n1 n2 / (n1 + n2))``).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    n1, n2 = len(x), len(y)
    sp = np.sqrt(((n1 - 1) * x.var(ddof=1) + (n2 - 1) * y.var(ddof=1)) / (n1 + n2 - 2))
    g = (1 - 3 / (4 * (n1 + n2) - 9)) * (x.mean() - y.mean()) / sp
    se = np.sqrt((n1 + n2) / (n1 * n2) + g**2 / (2 * (n1 + n2)))
    z = stats.norm.ppf(1 - alpha / 2)
    df = n1 + n2 - 2
    tc = stats.t.ppf(1 - alpha / 2, df)
    ncp = g * np.sqrt(n1 * n2 / (n1 + n2))
    u = stats.mannwhitneyu(x, y, alternative="two-sided")
    return {
        "n": n1,
        "n_reference": n2,
        "hedges_g": float(g),
        "hedges_g_ci_lo": float(g - z * se),
        "hedges_g_ci_hi": float(g + z * se),
        "prob_superiority": float(u.statistic) / (n1 * n2),
        "mwu_p": float(u.pvalue),
        "power": float(stats.nct.sf(tc, df, ncp) + stats.nct.cdf(-tc, df, ncp)),
    }


#: Columns of a group's ``simulated.parquet``: the recording estimator on each trial of its fitted set (with its
#: goodness of fit and the masking of ``recordings.estimator.min_gof``, as ``ip_trials.parquet``).
SIMULATED_COLUMNS = ["group", "pset", "trial", "estimator", "f_hz", "ip_ratio", "gof", "masked", "excluded", "status"]


def simulated_table(group: str, metas: Sequence[Mapping], estimates: Sequence, centers, estimator: str) -> pd.DataFrame:
    """The recording estimator ``estimator`` on the simulated trials of a group's fitted set: ``estimates`` (a
    :class:`~dipbalance.core.recordings.RecordIP` per trial, None for a failed one; ``centers`` the bands when
    every trial failed), ``metas`` the trials' metadata, and the 3-SD rule of the group curve over the trials'
    unmasked values (``excluded``) -> :data:`SIMULATED_COLUMNS`. A failed trial keeps rows with NaN and its
    status."""
    f = next((r.f for r in estimates if r is not None), centers)
    empty = np.full(len(f), np.nan)
    R, Q = (np.asarray([empty if r is None else getattr(r, k) for r in estimates]) for k in ("ip_ratio", "gof"))
    R, Q = R.reshape(len(estimates), len(f)), Q.reshape(len(estimates), len(f))
    M = np.asarray([np.zeros(len(f), bool) if r is None else r.masked for r in estimates]).reshape(R.shape)
    kept = np.where(M, np.nan, R)
    excluded = group_curve(kept).excluded if np.isfinite(kept).any() else np.ones(R.shape, dtype=bool)
    rows = [
        {
            "group": group,
            "pset": str(m.get("pset", "")),
            "trial": int(m.get("trial", k)),
            "estimator": estimator,
            "f_hz": float(f[j]),
            "ip_ratio": float(R[k, j]),
            "gof": float(Q[k, j]),
            "masked": bool(M[k, j]),
            "excluded": bool(excluded[k, j]),
            "status": str(m.get("status", "missing")),
        }
        for k, m in enumerate(metas)
        for j in range(len(f))
    ]
    return pd.DataFrame(rows, columns=SIMULATED_COLUMNS)
