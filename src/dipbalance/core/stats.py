"""Statistics of "Comparison of Simulation and Human Experimental Results".

Per band across trials: n, mean, SD, t-based 95% CI of the mean and a
one-sample t-test of IP/CoM against 1. Between curves: the average difference
over a frequency window (1.2-2.6 Hz: 7 bands 1.3 ... 2.5; 3-8 Hz: 25 bands
3.1 ... 7.9), the high-frequency asymptote and the crossing frequency.

Sign: the paper prints "Human - Simulation", but its reported values
(0.245 for sigma_r = 2, -0.154 for sigma_r = 0.5) have the sign of
simulation - human, which is what the authors' code computes; ``sign`` selects.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import stats as _st

from .bands import window_mask

__all__ = [
    "BandStats",
    "drop_outliers",
    "band_stats",
    "window_mask",
    "mean_ci",
    "average_difference",
    "window_difference",
    "asymptote",
    "crossing_frequency",
    "compare_curve",
]


@dataclass(frozen=True)
class BandStats:
    """Per-band statistics of IP/CoM across trials (arrays over bands)."""

    n: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    t_stat: np.ndarray
    p_value: np.ndarray


def drop_outliers(values: np.ndarray, n_sd: float | None) -> np.ndarray:
    """Replace per-trial values more than ``n_sd`` SD from the band's mean over
    trials by NaN (authors' code: 3 SD; ``None`` keeps everything, as the paper's text)."""
    v = np.asarray(values, dtype=float).copy()
    if n_sd is None:
        return v
    m = np.nanmean(v, axis=0)
    s = np.nanstd(v, axis=0, ddof=1)
    v[np.abs(v - m) > n_sd * s] = np.nan
    return v


def band_stats(
    ratio: np.ndarray, reference: float = 1.0, outlier_sd: float | None = None, confidence: float = 0.95
) -> BandStats:
    """Statistics per band of ``ratio`` (shape ``(n_trials, n_bands)``).

    CI: ``mean +/- t_{(1+confidence)/2, n-1} SD / sqrt(n)``; t-test:
    ``scipy._st.ttest_1samp(ratio, reference)`` (two-sided), NaNs omitted.
    """
    v = drop_outliers(np.atleast_2d(ratio), outlier_sd)
    n = np.sum(np.isfinite(v), axis=0)
    mean = np.nanmean(v, axis=0)
    sd = np.nanstd(v, axis=0, ddof=1)
    half = _st.t.ppf(0.5 + confidence / 2, n - 1) * sd / np.sqrt(n)
    t = _st.ttest_1samp(v, reference, axis=0, nan_policy="omit")
    return BandStats(
        n=n,
        mean=mean,
        sd=sd,
        ci_low=mean - half,
        ci_high=mean + half,
        t_stat=np.asarray(t.statistic, dtype=float),
        p_value=np.asarray(t.pvalue, dtype=float),
    )


def mean_ci(values, method: str = "t", confidence: float = 0.95) -> tuple[float, float]:
    """Mean and CI half-width of ``values`` across bands.

    ``method="t"``: ``t_{n-1} SD / sqrt(n)``; ``method="normal"``: ``z SD / sqrt(n)``
    (``z = 1.96`` at 95 %, the authors' code).
    """
    if method not in ("t", "normal"):
        raise ValueError(f"comparison.ci_method: {method!r} is not one of 't', 'normal'")
    v = np.asarray(values, dtype=float)
    n = v.size
    return float(v.mean()), float(_critical_value(method, 0.5 + confidence / 2, n - 1) * v.std(ddof=1) / np.sqrt(n))


@lru_cache(maxsize=256)
def _critical_value(method: str, q: float, dof: int) -> float:
    """``t_dof`` or standard-normal quantile ``q``, computed once per argument set (a fit evaluates
    :func:`mean_ci` thousands of times with the same few)."""
    return float(_st.t.ppf(q, dof) if method == "t" else _st.norm.ppf(q))


def average_difference(
    sim,
    human,
    centers,
    lo: float,
    hi: float,
    sign: str = "sim_minus_human",
    ci_method: str = "t",
    confidence: float = 0.95,
) -> tuple[float, float]:
    """Average band-wise difference between two curves over ``(lo, hi)`` Hz
    with its CI half-width ("Comparison of Simulation and Human Experimental Results")."""
    if sign not in ("sim_minus_human", "human_minus_sim"):
        raise ValueError(f"comparison.sign: {sign!r} is not one of 'sim_minus_human', 'human_minus_sim'")
    sim, human = np.asarray(sim, dtype=float), np.asarray(human, dtype=float)
    d = sim - human if sign == "sim_minus_human" else human - sim
    return mean_ci(d[window_mask(centers, lo, hi)], ci_method, confidence)


def window_difference(curves, human, centers, window, sign: str = "sim_minus_human") -> np.ndarray:
    """Average band-wise difference between each curve (last axis: bands) and the human curve over the bands
    strictly inside ``window`` (``sign`` as :func:`average_difference`), without its CI: vectorised over a
    stack of curves (a fit's grid, bootstrap replicates)."""
    m = window_mask(centers, *window)
    d = (np.asarray(curves, dtype=float)[..., m] - np.asarray(human, dtype=float)[m]).mean(axis=-1)
    return d if sign == "sim_minus_human" else -d


def asymptote(
    curve, centers, lo: float = 3.0, hi: float = 8.0, ci_method: str = "t", confidence: float = 0.95
) -> tuple[float, float]:
    """High-frequency asymptote: mean of the curve over ``(lo, hi)`` Hz with CI half-width."""
    c = np.asarray(curve, dtype=float)
    return mean_ci(c[window_mask(centers, lo, hi)], ci_method, confidence)


def crossing_frequency(curves, centers, level: float = 1.0):
    """Frequency where a curve first falls below ``level`` (the CoM height), for one curve or each row
    of a stack (last axis: bands).

    Returns ``(first_band_below, interpolated)``: the centre of the first band below ``level`` (as the
    paper reports crossings), and the linear interpolation between that band and the one before it,
    ``f[i-1] + (c[i-1] - level) (f[i] - f[i-1]) / (c[i-1] - c[i])``. NaN if the curve never falls
    below (or, for the interpolation, starts below: no band above to interpolate from). Floats for one
    curve, arrays of the stack's leading shape otherwise.
    """
    c = np.asarray(curves, dtype=float)
    f = np.asarray(centers, dtype=float)
    below = c < level
    i = np.argmax(below, axis=-1)
    found = below.any(axis=-1)
    ok = found & (i > 0)
    j = np.where(ok, i, 1)
    c1 = np.take_along_axis(c, j[..., None], axis=-1)[..., 0]
    c0 = np.take_along_axis(c, (j - 1)[..., None], axis=-1)[..., 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        interp = np.where(ok, f[j - 1] + (c0 - level) * (f[j] - f[j - 1]) / (c0 - c1), np.nan)
    first = np.where(found, f[i], np.nan)
    if c.ndim == 1:
        return float(first), float(interp)
    return first, interp


def compare_curve(curve, human, centers, comparison: Mapping) -> dict:
    """Comparison of one mean IP/CoM curve with the human curve
    ("Comparison of Simulation and Human Experimental Results").

    ``diff_low_mean`` / ``diff_low_ci95`` and ``diff_high_*``: average band-wise
    difference (``comparison.sign``) over the bands strictly inside
    ``comparison.low_window`` (1.2-2.6 Hz, N = 7) and ``high_window``
    (3-8 Hz, N = 25) with its CI half-width across bands; ``asymptote_mean`` /
    ``asymptote_ci95`` the mean over the high window; ``crossing_hz`` /
    ``crossing_interp_hz`` where the curve first falls below 1. With
    ``human=None`` the differences are NaN.
    """
    lo, hi = comparison["low_window"], comparison["high_window"]
    kw = dict(ci_method=comparison["ci_method"], confidence=comparison["confidence"])
    sign = comparison["sign"]
    row = {}
    if human is not None:
        row["diff_low_mean"], row["diff_low_ci95"] = average_difference(curve, human, centers, *lo, sign=sign, **kw)
        row["diff_high_mean"], row["diff_high_ci95"] = average_difference(curve, human, centers, *hi, sign=sign, **kw)
    else:
        row.update(diff_low_mean=np.nan, diff_low_ci95=np.nan, diff_high_mean=np.nan, diff_high_ci95=np.nan)
    row["asymptote_mean"], row["asymptote_ci95"] = asymptote(curve, centers, *hi, **kw)
    row["crossing_hz"], row["crossing_interp_hz"] = crossing_frequency(curve, centers)
    return row
