"""Systematic fit of (beta, sigma_r) to the human intersection-point curve.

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
set:

- :func:`band_weighted_grid` -- IP per band over a (beta, sigma_r) grid. The
  two noise inputs are uncorrelated, so the band-integrated co-spectrum is
  ``S(sigma_r) = sigma_r^2 A + B`` with ``A`` (``B``) the ``|H_bp|^4``-weighted
  band integral of ``Re[h_1 h_1^*]`` (``Re[h_2 h_2^*]``), ``h_j`` the j-th
  column of ``H(i Omega)`` of eq. (12). One LQR design and one frequency
  response per beta; every sigma_r is then free.
- :func:`fit_grid` -- tidy table of the comparison metrics per grid point.
- :func:`optimum_paper_procedure`, :func:`optimum_rmse` -- the two optima on
  the grid; :func:`refine_paper_procedure`, :func:`refine_rmse` the same off
  the grid (root finding / bounded minimisation).

Body-parameter sensitivity is in :mod:`dipbalance.fit.sensitivity`; the
workflow stages that read and write artifacts are in :mod:`dipbalance.pipeline.fit`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd
from scipy.optimize import brentq, minimize_scalar

from ..core.closed_form import BandWeights, band_weights, ip_from_components, noise_components
from ..core.lqr import design
from ..core.model import BodyParams
from ..core.stats import average_difference, compare_curve
from ..core.study import PSET_COLUMNS, pset_id
from .scoring import Scoring

__all__ = [
    "grid_values",
    "band_weighted_grid",
    "band_weighted_ratio",
    "curve_metrics",
    "fit_grid",
    "optimum_paper_procedure",
    "optimum_rmse",
    "refine_paper_procedure",
    "refine_rmse",
    "Evaluator",
    "grid_table",
    "PAPER_BEST_FIT",
    "GRID_COLUMNS",
    "OPTIMUM_KEYS",
]

#: The paper's best-fit set ("Best-Fit Model Parameter Set", Fig. 4).
PAPER_BEST_FIT = {"alpha": 1.0e6, "beta": 0.3, "sigma_r": 0.9}
#: Keys of the optimum JSON of :func:`run_fit_grid` that hold one parameter set each.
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
_EPS = 1e-9


# ============================================================================ grid values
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


def _components(body, alpha, beta, Q, weights):
    g = design(body, alpha, beta, Q)
    if not np.all(np.isfinite(g.K)) or np.any(g.poles_closed.real >= 0):
        raise ValueError(f"LQR closed loop not stable for {body.name}, alpha={alpha:g}, beta={beta:g}")
    return noise_components(body, g.K, weights)


def band_weighted_grid(
    body: BodyParams,
    alpha: float,
    betas,
    sigma_rs,
    fs: float,
    settings,
    Q=None,
    df: float = 0.002,
    f_span: float = 3.0,
    weights: BandWeights | None = None,
) -> np.ndarray:
    """Band-weighted closed-form IP (App. 4) over a (beta, sigma_r) grid at fixed alpha.

    Equal to :func:`dipbalance.core.closed_form.ip_band_weighted` at every grid
    point (same weights, grid and eigenvector), but with one LQR design
    (eqs. 5-7) and one frequency response per beta: see :func:`noise_components`.

    Parameters
    ----------
    body : BodyParams
    alpha : float
        Overall control cost of eq. (7).
    betas, sigma_rs : sequence of float
        Ankle/hip cost ratio of eq. (7) and noise ratio ``sigma_1 / sigma_2``.
    fs : float
        Sampling rate of the analysed signals (Hz), which sets the band-pass.
    settings : dipbalance.ip.IPSettings
    Q : optional
        LQR state weight (default ``I4``).
    df, f_span : float
        Integration grid, as ``ip_band_weighted``.
    weights : BandWeights, optional
        Precomputed :func:`band_weights` (must match ``fs``, ``settings``, ``df``, ``f_span``).

    Returns
    -------
    ndarray, shape (n_beta, n_sigma, n_bands)
        IP height in metres.
    """
    w = weights if weights is not None else band_weights(fs, settings, df, f_span)
    betas = np.atleast_1d(np.asarray(betas, dtype=float))
    out = np.empty((len(betas), len(np.atleast_1d(sigma_rs)), len(w.centers)))
    for i, b in enumerate(betas):
        out[i] = ip_from_components(*_components(body, alpha, b, Q, w), sigma_rs)
    return out


def band_weighted_ratio(
    body: BodyParams,
    alpha: float,
    beta: float,
    sigma_r: float,
    fs: float,
    settings,
    Q=None,
    weights: BandWeights | None = None,
) -> np.ndarray:
    """IP / CoM height (``body.com_height_upright``) per band for one set (App. 4)."""
    return (
        band_weighted_grid(body, alpha, [beta], [sigma_r], fs, settings, Q, weights=weights)[0, 0]
        / body.com_height_upright
    )


# ============================================================================ metrics
def curve_metrics(ratio, human, centers, comparison: Mapping, rmse_f_min: float = 1.1) -> dict:
    """Comparison metrics of one IP/CoM curve with the human curve.

    "Comparison of Simulation and Human Experimental Results":
    ``diff_low_*`` / ``diff_high_*`` are the average band-wise difference
    (``comparison.sign``, the paper reports simulation - human) over the bands
    strictly inside ``comparison.low_window`` (1.2-2.6 Hz, N = 7) and
    ``high_window`` (3-8 Hz, N = 25) with the CI half-width over bands
    (:func:`dipbalance.core.stats.average_difference`); ``asymptote`` the mean over
    the high window; ``crossing_hz`` / ``crossing_interp_hz`` where the curve
    first falls below the CoM height (:func:`dipbalance.core.stats.crossing_frequency`).
    ``rmse`` is the root-mean-square of simulation - human over bands with
    centre >= ``rmse_f_min`` (1.1 Hz: below it the per-trial time-domain
    estimator is biased relative to the closed form).
    """
    row = compare_curve(ratio, human, centers, comparison)
    out = {
        "diff_low_mean": row["diff_low_mean"],
        "diff_low_ci95": row["diff_low_ci95"],
        "diff_high_mean": row["diff_high_mean"],
        "diff_high_ci95": row["diff_high_ci95"],
        "rmse": float(Scoring("rmse", f_min=rmse_f_min).score(ratio, human, centers)),
        "asymptote": row["asymptote_mean"],
        "asymptote_ci95": row["asymptote_ci95"],
        "crossing_hz": row["crossing_hz"],
        "crossing_interp_hz": row["crossing_interp_hz"],
    }
    return out


def fit_grid(
    body: BodyParams,
    alpha: float,
    betas,
    sigma_rs,
    fs: float,
    settings,
    human,
    comparison: Mapping,
    Q=None,
    rmse_f_min: float = 1.1,
    weights: BandWeights | None = None,
):
    """Comparison metrics of the band-weighted closed form over a (beta, sigma_r) grid.

    Parameters
    ----------
    body : BodyParams
    alpha : float
    betas, sigma_rs : sequence of float
        Grid values (see :func:`grid_values`).
    fs : float
    settings : dipbalance.ip.IPSettings
    human : array_like, shape (n_bands,)
        Human IP / CoM height at the band centres (:func:`dipbalance.stages.load_human`).
    comparison : mapping
        The config's ``comparison`` (windows, sign, CI method).
    Q : optional
        LQR state weight.
    rmse_f_min : float
        Lowest band centre (Hz) in ``rmse``.

    Returns
    -------
    pandas.DataFrame
        One row per (beta, sigma_r), columns :data:`GRID_COLUMNS`; IP ratio
        is IP / ``body.com_height_upright`` ("Comparison of Simulation and
        Human Experimental Results": constant CoM height).
    """
    ev = Evaluator(body, alpha, fs, settings, human, comparison, Q, rmse_f_min, weights)
    return grid_table(ev, betas, sigma_rs)


def grid_table(ev: Evaluator, betas, sigma_rs):
    betas = np.atleast_1d(np.asarray(betas, dtype=float))
    sigma_rs = np.atleast_1d(np.asarray(sigma_rs, dtype=float))
    rows = []
    for b in betas:
        ratio = ev.ratio(b, sigma_rs)
        for j, s in enumerate(sigma_rs):
            rows.append(
                {
                    "pset": pset_id(ev.body.name, ev.alpha, b, s),
                    "body_model": ev.body.name,
                    "alpha": ev.alpha,
                    "beta": float(b),
                    "sigma_r": float(s),
                    **curve_metrics(ratio[j], ev.human, ev.w.centers, ev.comparison, ev.rmse_f_min),
                }
            )
    return pd.DataFrame(rows, columns=GRID_COLUMNS)


# ============================================================================ optima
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


def _argmin_abs(df, col):
    v = np.abs(df[col].to_numpy(float))
    if not np.any(np.isfinite(v)):
        raise ValueError(f"no finite {col} in the grid")
    return df.iloc[int(np.nanargmin(v))]


def _at(df, col, value):
    return df[np.isclose(df[col].to_numpy(float), value, rtol=1e-12, atol=0.0)]


def optimum_paper_procedure(grid_df, beta_ref: float = 1.0, iterate: bool = False, max_iter: int = 50) -> dict:
    """The paper's two-step fit on a grid (Discussion, how the parameters were tuned).

    1. At ``beta = beta_ref`` (1 in the paper; the grid beta nearest to it on a
       log scale) choose the sigma_r minimising ``|diff_high_mean|`` (3-8 Hz).
    2. At that sigma_r choose the beta minimising ``|diff_low_mean|`` (1.2-2.6 Hz).

    Parameters
    ----------
    grid_df : pandas.DataFrame
        Output of :func:`fit_grid` (one body model and alpha).
    beta_ref : float
    iterate : bool
        The paper adds that "the asymptotic behavior and the fit at high
        frequencies were maintained" while beta was varied. With ``iterate``,
        steps 1 and 2 alternate (step 1 at the current beta) until a grid
        point repeats, i.e. both differences are as small as the grid allows.
    max_iter : int

    Returns
    -------
    dict
        The chosen grid row as plain Python values (``beta``, ``sigma_r`` and
        all metrics) plus ``procedure`` (``"paper"`` or ``"paper_iterated"``),
        ``step1_beta`` (the beta of the last step 1), ``iterations`` and
        ``converged`` (False if the alternation cycles between points).
    """
    b = np.unique(grid_df["beta"].to_numpy(float))
    beta = float(b[np.argmin(np.abs(np.log(b) - math.log(beta_ref)))])
    seen, n, converged = [], 0, True
    while True:
        n += 1
        step1_beta = beta
        s = float(_argmin_abs(_at(grid_df, "beta", beta), "diff_high_mean")["sigma_r"])
        row = _argmin_abs(_at(grid_df, "sigma_r", s), "diff_low_mean")
        beta = float(row["beta"])
        if not iterate:
            break
        key = (beta, s)
        if key in seen:
            converged = seen[-1] == key
            break
        seen.append(key)
        if n >= max_iter:
            converged = False
            break
    return {
        **_plain(row),
        "procedure": "paper_iterated" if iterate else "paper",
        "step1_beta": step1_beta,
        "iterations": n,
        "converged": bool(converged),
    }


def optimum_rmse(grid_df) -> dict:
    """The grid point with the smallest ``rmse`` (all bands from ``rmse_f_min`` on).

    Returns
    -------
    dict
        The chosen grid row as plain Python values plus ``procedure = "rmse"``.
    """
    v = grid_df["rmse"].to_numpy(float)
    if not np.any(np.isfinite(v)):
        raise ValueError("no finite rmse in the grid")
    return {**_plain(grid_df.iloc[int(np.nanargmin(v))]), "procedure": "rmse"}


# ---------------------------------------------------------------------------- off-grid refinement
class Evaluator:
    """Closed-form metrics for one body and alpha; caches ``(A, B)`` per beta, so sigma_r costs nothing."""

    def __init__(self, body, alpha, fs, settings, human, comparison, Q, rmse_f_min, weights):
        self.body, self.alpha, self.Q = body, float(alpha), Q
        self.human, self.comparison, self.rmse_f_min = np.asarray(human, dtype=float), comparison, rmse_f_min
        self.w = weights if weights is not None else band_weights(fs, settings)
        self.h = body.com_height_upright
        self._cache: dict = {}

    def comps(self, beta):
        key = float(beta)
        if key not in self._cache:
            self._cache[key] = _components(self.body, self.alpha, key, self.Q, self.w)
        return self._cache[key]

    def ratio(self, beta, sigma_rs):
        return ip_from_components(*self.comps(beta), sigma_rs) / self.h

    def diff(self, beta, sigma_r, which):
        lo, hi = self.comparison[f"{which}_window"]
        return average_difference(
            self.ratio(beta, [sigma_r])[0],
            self.human,
            self.w.centers,
            lo,
            hi,
            sign=self.comparison["sign"],
        )[0]

    def rmse(self, beta, sigma_rs):
        return Scoring("rmse", f_min=self.rmse_f_min).score(self.ratio(beta, sigma_rs), self.human, self.w.centers)

    def metrics(self, beta, sigma_r) -> dict:
        return curve_metrics(
            self.ratio(beta, [sigma_r])[0], self.human, self.w.centers, self.comparison, self.rmse_f_min
        )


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


def refine_paper_procedure(
    body: BodyParams,
    alpha: float,
    fs: float,
    settings,
    human,
    comparison: Mapping,
    beta_bounds=(0.05, 4.0),
    sigma_bounds=(0.1, 10.0),
    beta_ref: float = 1.0,
    Q=None,
    rmse_f_min: float = 1.1,
    weights: BandWeights | None = None,
    scan_betas=None,
    n_scan: int = 16,
    _ev: Evaluator | None = None,
) -> dict:
    """The paper's two-step procedure off the grid (Discussion).

    Step 1 solves ``diff_high_mean(beta_ref, sigma_r) = 0`` for sigma_r (one
    LQR design; sigma_r is scanned on 64 log-spaced points in ``sigma_bounds``,
    then Brent's method). Step 2 solves ``diff_low_mean(beta, sigma_r*) = 0``
    for beta, bracketed by a scan over ``scan_betas`` (default ``n_scan``
    log-spaced values in ``beta_bounds``). If a difference does not change
    sign within the scan, its ``|.|`` is minimised instead (``step*_root`` is
    then False).

    Returns
    -------
    dict
        ``body_model``, ``alpha``, ``beta``, ``sigma_r``, metrics
        (:func:`curve_metrics`), ``procedure = "paper_refined"``,
        ``step1_beta``, ``step1_root``, ``step2_root``.
    """
    ev = _ev or Evaluator(body, alpha, fs, settings, human, comparison, Q, rmse_f_min, weights)
    s1, r1 = _root_or_min(lambda s: ev.diff(beta_ref, s, "high"), np.geomspace(*sigma_bounds, 64), xtol=1e-6)
    sb = np.geomspace(*beta_bounds, n_scan) if scan_betas is None else scan_betas
    b2, r2 = _root_or_min(lambda b: ev.diff(b, s1, "low"), sb, xtol=1e-4)
    return {
        "body_model": ev.body.name,
        "alpha": ev.alpha,
        "beta": float(b2),
        "sigma_r": float(s1),
        **ev.metrics(b2, s1),
        "procedure": "paper_refined",
        "step1_beta": float(beta_ref),
        "step1_root": bool(r1),
        "step2_root": bool(r2),
    }


def refine_rmse(
    body: BodyParams,
    alpha: float,
    fs: float,
    settings,
    human,
    comparison: Mapping,
    start: Mapping,
    betas=None,
    sigma_bounds=(0.1, 10.0),
    Q=None,
    rmse_f_min: float = 1.1,
    weights: BandWeights | None = None,
    _ev: Evaluator | None = None,
) -> dict:
    """Minimum of ``rmse`` off the grid, starting from a grid optimum.

    The profile ``min_sigma rmse(beta, sigma)`` (sigma_r is free for a given
    beta: a 97-point log scan of ``sigma_bounds``, then bounded minimisation)
    is minimised in log beta between the grid neighbours of ``start["beta"]``
    in ``betas`` (``start["beta"] / 1.5 ... * 1.5`` without a grid).

    Returns
    -------
    dict
        ``body_model``, ``alpha``, ``beta``, ``sigma_r``, metrics, ``procedure = "rmse_refined"``.
    """
    ev = _ev or Evaluator(body, alpha, fs, settings, human, comparison, Q, rmse_f_min, weights)
    su = np.linspace(math.log(sigma_bounds[0]), math.log(sigma_bounds[1]), 97)

    def best_sigma(beta):
        r = ev.rmse(beta, np.exp(su))
        k = int(np.nanargmin(r))
        a, b = su[max(k - 1, 0)], su[min(k + 1, len(su) - 1)]
        res = minimize_scalar(
            lambda x: float(ev.rmse(beta, [math.exp(x)])[0]), bounds=(a, b), method="bounded", options={"xatol": 1e-6}
        )
        return math.exp(res.x), float(res.fun)

    b0 = float(start["beta"])
    if betas is not None and len(betas) > 1:
        bs = np.unique(np.asarray(betas, dtype=float))
        k = int(np.argmin(np.abs(bs - b0)))
        lo, hi = bs[max(k - 1, 0)], bs[min(k + 1, len(bs) - 1)]
    else:
        lo, hi = b0 / 1.5, b0 * 1.5
    res = minimize_scalar(
        lambda x: best_sigma(math.exp(x))[1],
        bounds=(math.log(lo), math.log(hi)),
        method="bounded",
        options={"xatol": 1e-4},
    )
    beta = math.exp(res.x)
    s, _ = best_sigma(beta)
    return {
        "body_model": ev.body.name,
        "alpha": ev.alpha,
        "beta": float(beta),
        "sigma_r": float(s),
        **ev.metrics(beta, s),
        "procedure": "rmse_refined",
    }
