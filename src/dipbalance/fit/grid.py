"""Systematic fit of (beta, sigma_r) to the human intersection-point curve: the body-model fit.

The paper tuned the model by hand ("Discussion", paragraph on how the
parameters were chosen): alpha was fixed large (minimal control, alpha > 1e4),
then sigma_r was adjusted at beta = 1 for the best fit at high frequencies
(3-8 Hz), and finally beta was adjusted for the best fit in 1.2-2.6 Hz, where
the human IP is not different from the CoM height. Goodness of fit is the
average band-wise difference of "Comparison of Simulation and Human
Experimental Results" (N = 7 and N = 25 bands). This module does the same
systematically on the band-weighted closed form of Appendix 4
(:func:`dipbalance.core.closed_form.ip_band_weighted`), which is what the
time-domain estimator measures on average, instead of 40 simulated trials per
set, with the engine of :mod:`dipbalance.fit.engine`:

- :func:`body_problem` -- the fit problem of one body model: the LQR of eqs. (5)-(7) at fixed alpha, the
  filter estimator's band-weighted layout, the human curve, the objective of config ``fit.scoring``;
- :func:`fit_grid` -- tidy table of the comparison metrics per grid point (:func:`curve_metrics`);
- :func:`paper_steps` -- the paper's two steps on a grid of window differences (the body-model fit's
  table, :func:`optimum_paper_procedure`; the delay refit's grid, :func:`dipbalance.fit.delay.refit`);
  :func:`optimum_rmse` the grid point of least rmse;
- :func:`refine_paper_procedure`, :func:`refine_rmse` -- the same off the grid (root finding; the
  engine's :class:`~dipbalance.fit.engine.Profile` refinement);
- :func:`body_fit` -- all of them for one body (rules fit_grid and, per perturbed body, sensitivity).

Body-parameter sensitivity is in :mod:`dipbalance.fit.sensitivity`; the
workflow stages that read and write artifacts are in :mod:`dipbalance.pipeline.fit`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import brentq, minimize_scalar

from ..core.model import BodyParams
from ..core.stats import average_difference, compare_curve
from ..core.study import PSET_COLUMNS, pset_id
from .controller import LQR
from .engine import FitProblem, Profile, refine
from .model import CurveModel, FitGrid, Layout, ModelSettings
from .scoring import Scoring, objective

__all__ = [
    "grid_values",
    "GridFitSettings",
    "body_problem",
    "curve_metrics",
    "fit_grid",
    "paper_steps",
    "optimum_paper_procedure",
    "optimum_rmse",
    "refine_paper_procedure",
    "refine_rmse",
    "body_fit",
    "fit_body_model",
    "PAPER_BEST_FIT",
    "GRID_COLUMNS",
    "OPTIMUM_KEYS",
    "REFINEMENT",
]

#: The paper's best-fit set ("Best-Fit Model Parameter Set", Fig. 4).
PAPER_BEST_FIT = {"alpha": 1.0e6, "beta": 0.3, "sigma_r": 0.9}
#: Keys of the optimum JSON of rule fit_grid that hold one parameter set each.
OPTIMUM_KEYS = (
    "paper_procedure",
    "paper_procedure_iterated",
    "rmse",
    "paper_procedure_refined",
    "rmse_refined",
    "paper_best_fit",
)
#: Columns of :func:`fit_grid`, in order.
GRID_COLUMNS = [
    *PSET_COLUMNS,
    "diff_low_mean",
    "diff_low_ci95",
    "diff_high_mean",
    "diff_high_ci95",
    "rmse",
    "asymptote",
    "asymptote_ci95",
    "crossing_hz",
    "crossing_interp_hz",
]
#: The rmse optimum off the grid: sigma_r profiled on a 97-point log scan of the grid's range (then to 1e-6
#: in log sigma_r), log beta to 1e-4 between the grid neighbours of the grid optimum (+/- a factor 1.5 on a
#: grid of one beta).
REFINEMENT = Profile(n_sigma=97, sigma_xatol=1e-6, beta_xatol=1e-4, guarded=False, single_beta_span=1.5)


# ============================================================================ settings and problem
def grid_values(spec, digits: int = 3) -> np.ndarray:
    """Sorted, unique grid values from a config entry, rounded to ``digits`` significant digits.

    Parameters
    ----------
    spec : sequence of float, or mapping
        A list of values, or ``{min, max, n, include}``: ``n`` log-spaced values
        from ``min`` to ``max`` plus the values in ``include`` (e.g. the paper's
        ``beta = 1`` and ``0.3``).
    digits : int
        Significant digits kept: set ids are built with ``format(v, 'g')``
        (:func:`dipbalance.study.pset_id`), so grid values should be short.

    Returns
    -------
    ndarray of float
    """
    if isinstance(spec, Mapping):
        v = list(np.geomspace(float(spec["min"]), float(spec["max"]), int(spec["n"])))
        v += [float(x) for x in spec.get("include", []) or []]
    else:
        v = [float(x) for x in np.atleast_1d(np.asarray(spec, dtype=float))]
    out = np.unique([float(f"{x:.{digits}g}") for x in v])
    if out.size == 0 or np.any(~np.isfinite(out)) or np.any(out <= 0):
        raise ValueError(f"grid values must be finite and > 0, got {spec!r}")
    return out


@dataclass(frozen=True)
class GridFitSettings:
    """A (beta, sigma_r) fit of config ``fit``: ``alpha``, the grid, the objective (``scoring`` and
    ``rmse_f_min``, :func:`~dipbalance.fit.scoring.objective`), the paper procedure's step-1 ``beta_ref``
    and whether to ``refine`` off the grid."""

    alpha: float
    grid: FitGrid
    scoring: Scoring
    beta_ref: float
    refine: bool

    @classmethod
    def from_config(cls, fit: Mapping, grid_keys=("beta", "sigma_r")) -> GridFitSettings:
        """From config ``fit``, the grid from its keys ``grid_keys`` (``refit_beta``, ``refit_sigma_r`` for the
        sensitivity's refit; each a list or ``{min, max, n, include}``, :func:`grid_values`)."""
        return cls(
            float(fit["alpha"]),
            FitGrid(*(grid_values(fit[k]) for k in grid_keys)),
            objective(fit["scoring"], float(fit["rmse_f_min"])),
            float(fit["beta_ref"]),
            bool(fit["refine"]),
        )


def body_problem(body: BodyParams, model: ModelSettings, settings: GridFitSettings, human, layout=None) -> FitProblem:
    """The fit of one body model: LQR at ``settings.alpha`` with ``model.Q``, the band-weighted closed form of
    the analysis bands for records at ``model.fs`` (``layout``: precomputed, shared between bodies), IP /
    ``body.com_height_upright`` ("Comparison of Simulation and Human Experimental Results": constant CoM
    height), against the ``human`` curve at the band centres."""
    layout = layout if layout is not None else Layout.band_weighted(model.fs, model.bands)
    cm = CurveModel(body, LQR(settings.alpha, model.Q), layout)
    return FitProblem(cm, settings.grid, human, settings.scoring)


# ============================================================================ metrics
def curve_metrics(ratio, problem: FitProblem, comparison: Mapping) -> dict:
    """Comparison metrics of one IP/CoM curve with the human curve.

    "Comparison of Simulation and Human Experimental Results":
    ``diff_low_*`` / ``diff_high_*`` are the average band-wise difference
    (``comparison.sign``, the paper reports simulation - human) over the bands
    strictly inside ``comparison.low_window`` (1.2-2.6 Hz, N = 7) and
    ``high_window`` (3-8 Hz, N = 25) with the CI half-width over bands
    (:func:`dipbalance.core.stats.average_difference`); ``asymptote`` the mean over
    the high window; ``crossing_hz`` / ``crossing_interp_hz`` where the curve
    first falls below the CoM height (:func:`dipbalance.core.stats.crossing_frequency`).
    ``rmse`` is the problem's objective: the root-mean-square of simulation - human over the bands of
    config ``fit.scoring`` (from ``fit.rmse_f_min``, 1.1 Hz: below it the per-trial time-domain
    estimator is biased relative to the closed form; or every band).
    """
    row = compare_curve(ratio, problem.curves, problem.f, comparison)
    return {
        "diff_low_mean": row["diff_low_mean"],
        "diff_low_ci95": row["diff_low_ci95"],
        "diff_high_mean": row["diff_high_mean"],
        "diff_high_ci95": row["diff_high_ci95"],
        "rmse": float(problem.score(ratio)),
        "asymptote": row["asymptote_mean"],
        "asymptote_ci95": row["asymptote_ci95"],
        "crossing_hz": row["crossing_hz"],
        "crossing_interp_hz": row["crossing_interp_hz"],
    }


def _optimum(problem: FitProblem, comparison: Mapping, beta: float, sigma_r: float, procedure: str) -> dict:
    """One optimum of the body: its set, the metrics of its curve (:func:`curve_metrics`) and ``procedure``."""
    ratio = problem.model.ratio(beta, [sigma_r])[0]
    return {
        "body_model": problem.model.body.name,
        "alpha": problem.model.alpha,
        "beta": float(beta),
        "sigma_r": float(sigma_r),
        **curve_metrics(ratio, problem, comparison),
        "procedure": procedure,
    }


def fit_grid(problem: FitProblem, comparison: Mapping) -> pd.DataFrame:
    """Comparison metrics of the closed form over the problem's (beta, sigma_r) grid.

    Returns
    -------
    pandas.DataFrame
        One row per (beta, sigma_r), beta-major, columns :data:`GRID_COLUMNS`.
    """
    g, m = problem.grid, problem.model
    ratio = problem.grid_curves().ratio
    rows = []
    for i, b in enumerate(g.beta):
        for j, s in enumerate(g.sigma_r):
            rows.append(
                {
                    "pset": pset_id(m.body.name, m.alpha, b, s),
                    "body_model": m.body.name,
                    "alpha": m.alpha,
                    "beta": float(b),
                    "sigma_r": float(s),
                    **curve_metrics(ratio[i, j], problem, comparison),
                }
            )
    return pd.DataFrame(rows, columns=GRID_COLUMNS)


# ============================================================================ optima on the grid
def _plain(row) -> dict:
    out = {}
    for k, v in dict(row).items():
        if isinstance(v, (np.floating, float)):
            out[k] = float(v)
        elif isinstance(v, np.integer):
            out[k] = int(v)
        else:
            out[k] = v
    return out


def _argmin_abs(v) -> int | None:
    v = np.abs(np.asarray(v, dtype=float))
    return int(np.nanargmin(v)) if np.any(np.isfinite(v)) else None


def paper_steps(diff_high, diff_low, betas, beta_ref: float = 1.0, iterate: bool = False, max_iter: int = 50):
    """The paper's two-step fit on a grid (Discussion, how the parameters were tuned), by index.

    1. At the grid beta nearest ``beta_ref`` on a log scale (1 in the paper) choose the sigma_r of least
       ``|diff_high|`` (3-8 Hz).
    2. At that sigma_r choose the beta of least ``|diff_low|`` (1.2-2.6 Hz).

    ``diff_high``, ``diff_low``: the window differences over the grid, ``(n_beta, n_sigma)``; ties go to the
    first in grid order. The paper adds that "the asymptotic behavior and the fit at high frequencies were
    maintained" while beta was varied: with ``iterate``, steps 1 and 2 alternate (step 1 at the current beta)
    until a grid point repeats, i.e. both differences are as small as the grid allows.

    Returns
    -------
    dict or None
        ``index`` (beta, sigma_r indices), ``step1`` (the beta index of the last step 1), ``iterations`` and
        ``converged`` (False if the alternation cycles); None if a step finds no finite difference.
    """
    b = np.asarray(betas, dtype=float)
    i = int(np.argmin(np.abs(np.log(b) - math.log(beta_ref))))
    seen, n, converged = [], 0, True
    while True:
        n += 1
        step1 = i
        j = _argmin_abs(np.asarray(diff_high)[i])
        i = None if j is None else _argmin_abs(np.asarray(diff_low)[:, j])
        if i is None:
            return None
        if not iterate:
            break
        if (i, j) in seen:
            converged = seen[-1] == (i, j)
            break
        seen.append((i, j))
        if n >= max_iter:
            converged = False
            break
    return {"index": (i, j), "step1": step1, "iterations": n, "converged": bool(converged)}


def optimum_paper_procedure(grid_df, beta_ref: float = 1.0, iterate: bool = False, max_iter: int = 50) -> dict:
    """:func:`paper_steps` on a grid table (:func:`fit_grid`, one body model and alpha, beta-major).

    Returns
    -------
    dict
        The chosen grid row as plain Python values (``beta``, ``sigma_r`` and
        all metrics) plus ``procedure`` (``"paper"`` or ``"paper_iterated"``),
        ``step1_beta`` (the beta of the last step 1), ``iterations`` and
        ``converged`` (False if the alternation cycles between points).
    """
    b, s = (np.unique(grid_df[k].to_numpy(float)) for k in ("beta", "sigma_r"))
    dh, dl = (grid_df[k].to_numpy(float).reshape(len(b), len(s)) for k in ("diff_high_mean", "diff_low_mean"))
    steps = paper_steps(dh, dl, b, beta_ref, iterate, max_iter)
    if steps is None:
        raise ValueError("no finite diff_high_mean or diff_low_mean in the grid")
    i, j = steps["index"]
    return {
        **_plain(grid_df.iloc[i * len(s) + j]),
        "procedure": "paper_iterated" if iterate else "paper",
        "step1_beta": float(b[steps["step1"]]),
        "iterations": steps["iterations"],
        "converged": steps["converged"],
    }


def optimum_rmse(grid_df) -> dict:
    """The grid point with the smallest ``rmse`` (the objective of config ``fit.scoring``).

    Returns
    -------
    dict
        The chosen grid row as plain Python values plus ``procedure = "rmse"``.
    """
    k = _argmin_abs(grid_df["rmse"])
    if k is None:
        raise ValueError("no finite rmse in the grid")
    return {**_plain(grid_df.iloc[k]), "procedure": "rmse"}


# ============================================================================ off the grid
def _root_or_min(fun, xs, xtol=1e-4):
    """``x`` (> 0, searched in log x) where ``fun`` changes sign between scan
    points ``xs``, the sign change nearest the scan's ``|fun|`` minimum, found
    by Brent's method; without a sign change the bounded minimiser of
    ``|fun|`` around the scan minimum. Returns ``(x, found_root)``."""
    u = np.log(np.unique(np.asarray(xs, dtype=float)))
    v = np.array([fun(math.exp(x)) for x in u])
    k = int(np.nanargmin(np.abs(v)))
    if v[k] == 0:
        return math.exp(u[k]), True
    sc = np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)
    if sc.size:
        i = int(sc[np.argmin(np.abs(sc + 0.5 - k))])
        return math.exp(brentq(lambda x: fun(math.exp(x)), u[i], u[i + 1], xtol=xtol)), True
    a, b = u[max(k - 1, 0)], u[min(k + 1, len(u) - 1)]
    if a == b:
        return math.exp(a), False
    r = minimize_scalar(lambda x: abs(fun(math.exp(x))), bounds=(a, b), method="bounded", options={"xatol": xtol})
    return math.exp(r.x), False


def _window_diff(problem: FitProblem, comparison: Mapping, beta: float, sigma_r: float, which: str) -> float:
    lo, hi = comparison[f"{which}_window"]
    ratio = problem.model.ratio(beta, [sigma_r])[0]
    return average_difference(ratio, problem.curves, problem.f, lo, hi, sign=comparison["sign"])[0]


def refine_paper_procedure(problem: FitProblem, comparison: Mapping, beta_ref: float = 1.0) -> dict:
    """The paper's two-step procedure off the grid (Discussion).

    Step 1 solves ``diff_high_mean(beta_ref, sigma_r) = 0`` for sigma_r (one
    LQR design; sigma_r is scanned on 64 log-spaced points in the grid's sigma_r
    range, then Brent's method). Step 2 solves ``diff_low_mean(beta, sigma_r*) = 0``
    for beta, bracketed by a scan over the grid's betas. If a difference does not
    change sign within the scan, its ``|.|`` is minimised instead (``step*_root`` is
    then False).

    Returns
    -------
    dict
        ``body_model``, ``alpha``, ``beta``, ``sigma_r``, metrics
        (:func:`curve_metrics`), ``procedure = "paper_refined"``,
        ``step1_beta``, ``step1_root``, ``step2_root``.
    """
    s = problem.grid.values("sigma_r")
    s1, r1 = _root_or_min(
        lambda v: _window_diff(problem, comparison, beta_ref, v, "high"),
        np.geomspace(float(s.min()), float(s.max()), 64),
        xtol=1e-6,
    )
    b2, r2 = _root_or_min(lambda v: _window_diff(problem, comparison, v, s1, "low"), problem.grid.values("beta"))
    out = _optimum(problem, comparison, b2, s1, "paper_refined")
    out.update(step1_beta=float(beta_ref), step1_root=bool(r1), step2_root=bool(r2))
    return out


def refine_rmse(problem: FitProblem, comparison: Mapping, start: Mapping) -> dict:
    """Minimum of ``rmse`` off the grid, from the grid optimum ``start`` (:data:`REFINEMENT`).

    Returns
    -------
    dict
        ``body_model``, ``alpha``, ``beta``, ``sigma_r``, metrics, ``procedure = "rmse_refined"``.
    """
    best = refine(problem, problem.curves, start, REFINEMENT)
    return _optimum(problem, comparison, best["beta"], best["sigma_r"], "rmse_refined")


def body_fit(problem: FitProblem, comparison: Mapping, beta_ref: float, refine_off_grid: bool):
    """The grid table (:func:`fit_grid`) and the optima of one body: ``paper_procedure``,
    ``paper_procedure_iterated``, ``rmse`` on the grid and, with ``refine_off_grid``,
    ``paper_procedure_refined`` and ``rmse_refined`` off it."""
    table = fit_grid(problem, comparison)
    out = {
        "paper_procedure": optimum_paper_procedure(table, beta_ref),
        "paper_procedure_iterated": optimum_paper_procedure(table, beta_ref, iterate=True),
        "rmse": optimum_rmse(table),
    }
    if refine_off_grid:
        out["paper_procedure_refined"] = refine_paper_procedure(problem, comparison, beta_ref)
        out["rmse_refined"] = refine_rmse(problem, comparison, out["rmse"])
    return table, out


def _optimum_curves(problem: FitProblem, optima: Mapping) -> dict:
    """The band centres, the human curve and the IP/CoM curve of each optimum in ``optima``, as plain floats."""
    curves = {"f_center_hz": [float(v) for v in problem.f], "human": [float(v) for v in problem.curves]}
    for key in OPTIMUM_KEYS:
        if key in optima:
            curves[key] = [float(v) for v in problem.model.ratio(optima[key]["beta"], [optima[key]["sigma_r"]])[0]]
    return curves


def fit_body_model(problem: FitProblem, comparison: Mapping, settings: GridFitSettings, paper_best_fit: Mapping):
    """Rule fit_grid's fit of one body model: the grid table (:func:`fit_grid`) and a dict of plain values
    with ``body_model``, ``alpha``, ``rmse_f_min`` (the lowest band scored), ``scoring``, ``beta_ref``,
    ``grid``, the optima of :func:`body_fit`, ``paper_best_fit`` (the metrics at the paper's set, config
    ``figures.best_fit``: ``beta``, ``sigma_r``) and ``curves`` (band centres, the human curve and the IP/CoM
    curve of each optimum)."""
    m, g = problem.model, problem.grid
    out = {
        "body_model": m.body.name,
        "alpha": m.alpha,
        "rmse_f_min": settings.scoring.floor,
        "scoring": settings.scoring.name,
        "beta_ref": settings.beta_ref,
        "grid": {"beta": [float(v) for v in g.beta], "sigma_r": [float(v) for v in g.sigma_r]},
    }
    table, optima = body_fit(problem, comparison, settings.beta_ref, settings.refine)
    out.update(optima)
    pb, ps = float(paper_best_fit["beta"]), float(paper_best_fit["sigma_r"])
    out["paper_best_fit"] = _optimum(problem, comparison, pb, ps, "paper_best_fit")
    out["curves"] = _optimum_curves(problem, out)
    return table, out
