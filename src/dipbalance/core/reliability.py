"""Test-retest reliability: intraclass correlations, their bootstrap intervals, Spearman-Brown, SEM and MDC.

A measure of ``n`` subjects on ``k`` trials each (one value per subject and trial: a subject's IP ratio in one
band, the mean CoP velocity of one record, a parameter fitted to one record's curve) is a two-way layout without
replication, subjects (rows) x trials (columns). Its ANOVA mean squares (:func:`mean_squares`) are, between
subjects ``MSR = k sum_i (m_i. - m)^2 / (n - 1)``, between trials ``MSC = n sum_j (m_.j - m)^2 / (k - 1)``, the
residual ``MSE = sum_ij (y_ij - m_i. - m_.j + m)^2 / ((n - 1)(k - 1))`` and, of the one-way layout, within
subjects ``MSW = (SSC + SSE) / (n (k - 1))``. The single-measure coefficients (:func:`icc`) of McGraw & Wong
(1996, Psychol Methods 1:30, Table 4) and Shrout & Fleiss (1979, Psychol Bull 86:420, Table 1):

- ICC(A,1), two-way, absolute agreement (Shrout & Fleiss' ICC(2,1)):
  ``(MSR - MSE) / (MSR + (k - 1) MSE + k (MSC - MSE) / n)``; a systematic difference between trials (learning,
  fatigue) lowers it;
- ICC(C,1), two-way, consistency (ICC(3,1)): ``(MSR - MSE) / (MSR + (k - 1) MSE)``; it does not;
- ICC(1), one-way (ICC(1,1)): ``(MSR - MSW) / (MSR + (k - 1) MSW)``.

The mean of ``m`` trials has the reliability ``m r / (1 + (m - 1) r)`` (Spearman-Brown, :func:`spearman_brown`;
with ``m = k`` it is exactly the k-trial coefficient ICC(A,k), ICC(C,k) or ICC(k) of the same mean squares), so a
target ``r*`` needs ``ceil(r* (1 - r) / (r (1 - r*)))`` trials (:func:`trials_needed`).

The whole-curve ICC is that of rikasd/zIP_methods (``analyze_ICC_trial_length_allSubj.m`` with its default
``CURVE_WEIGHTING = 'none'``): numerator and denominator summed over the bins, ``sum_f num_f / sum_f den_f``,
i.e. the between-subject share of the variance summed over the bins (bins with more variance weigh more).

The standard error of measurement of agreement (:func:`sem`; de Vet, Terwee, Knol & Bouter 2006, J Clin
Epidemiol 59:1033) is ``sqrt(s_c^2 + s_e^2)``, the trials' variance ``s_c^2 = (MSC - MSE) / n`` (zero where
negative) and the residual ``s_e^2 = MSE``: the SD of one trial about the subject's own value, systematic
differences between trials included. The minimal detectable change ``MDC95 = 1.96 sqrt(2) SEM`` (:func:`mdc95`;
Weir 2005, J Strength Cond Res 19:231) is the least difference between two trials of one subject that exceeds
the measurement error with 95 % confidence.

Intervals (:func:`reliability`): percentile bootstrap over subjects, each drawn subject keeping all its trials
and every bin (so the correlation between bins is kept), the same draws (:func:`bootstrap_indices`) for every
bin and measure, as zIP_methods does. The trials are not resampled, so the intervals leave out the uncertainty
of the trials' systematic effects; and with tens of subjects percentile intervals cover somewhat less than
their level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "KINDS",
    "MeanSquares",
    "mean_squares",
    "icc_terms",
    "icc",
    "spearman_brown",
    "trials_needed",
    "sem",
    "mdc95",
    "bootstrap_indices",
    "Reliability",
    "reliability",
]

#: The coefficients of :func:`icc`: McGraw & Wong's ICC(A,1) and ICC(C,1), and the one-way ICC(1).
KINDS = ("A,1", "C,1", "1")


@dataclass(frozen=True)
class MeanSquares:
    """Mean squares of the two-way layout subjects x trials (module docstring), arrays over any leading axes.

    Attributes
    ----------
    msr, msc, mse : ndarray
        Between subjects, between trials, residual.
    n, k : int
        Subjects and trials.
    """

    msr: np.ndarray
    msc: np.ndarray
    mse: np.ndarray
    n: int
    k: int

    @property
    def msw(self) -> np.ndarray:
        """Within subjects of the one-way layout, ``(SSC + SSE) / (n (k - 1))``."""
        return ((self.k - 1) * self.msc + (self.n - 1) * (self.k - 1) * self.mse) / (self.n * (self.k - 1))


def mean_squares(y) -> MeanSquares:
    """The mean squares of ``y`` of shape ``(..., n, k)`` (subjects x trials on the last two axes; any leading
    axes, e.g. frequency bins or bootstrap replicates, are computed at once).

    Raises
    ------
    ValueError
        With fewer than 2 subjects or 2 trials.
    """
    y = np.asarray(y, dtype=float)
    n, k = y.shape[-2:]
    if n < 2 or k < 2:
        raise ValueError(f"an ICC needs at least 2 subjects and 2 trials; got {n} x {k}")
    grand = y.mean(axis=(-2, -1), keepdims=True)
    rows = y.mean(axis=-1, keepdims=True) - grand
    cols = y.mean(axis=-2, keepdims=True) - grand
    resid = y - grand - rows - cols  # the residual itself, not SST - SSR - SSC, which cancels when MSE is small
    return MeanSquares(
        msr=k * (rows**2).sum(axis=(-2, -1)) / (n - 1),
        msc=n * (cols**2).sum(axis=(-2, -1)) / (k - 1),
        mse=(resid**2).sum(axis=(-2, -1)) / ((n - 1) * (k - 1)),
        n=n,
        k=k,
    )


def icc_terms(ms: MeanSquares, kind: str = "A,1") -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the coefficient ``kind`` (:data:`KINDS`, module docstring)."""
    if kind == "A,1":
        return ms.msr - ms.mse, ms.msr + (ms.k - 1) * ms.mse + ms.k * (ms.msc - ms.mse) / ms.n
    if kind == "C,1":
        return ms.msr - ms.mse, ms.msr + (ms.k - 1) * ms.mse
    if kind == "1":
        return ms.msr - ms.msw, ms.msr + (ms.k - 1) * ms.msw
    raise ValueError(f"ICC kind {kind!r} is not one of {list(KINDS)}")


def icc(ms: MeanSquares, kind: str = "A,1", pooled: bool = False) -> np.ndarray:
    """The single-measure coefficient ``kind`` of the mean squares; ``pooled``: the whole-curve coefficient,
    numerator and denominator summed over the first axis (the bins) first. NaN where both are zero (every
    subject alike on every trial)."""
    num, den = icc_terms(ms, kind)
    if pooled:
        num, den = num.sum(axis=0), den.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den != 0, num / np.where(den != 0, den, 1.0), np.nan)


def spearman_brown(r, m) -> np.ndarray:
    """Reliability of the mean of ``m`` trials, each of reliability ``r``: ``m r / (1 + (m - 1) r)``."""
    r = np.asarray(r, dtype=float)
    return m * r / (1 + (m - 1) * r)


def trials_needed(r, target: float) -> np.ndarray:
    """Trials to average for the reliability ``target`` from a single trial's ``r`` (Spearman-Brown solved for
    ``m``, rounded up): at least 1; infinite where ``r <= 0`` (no number of trials suffices); NaN for NaN."""
    r = np.asarray(r, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = target * (1 - r) / (r * (1 - target))
    # an m that is an integer up to rounding (r = 0.5, target 0.8: 4) is not rounded up to the next one
    out = np.where(r > 0, np.maximum(np.ceil(m - 1e-9), 1.0), np.inf)
    return np.where(np.isnan(r), np.nan, out)


def sem(ms: MeanSquares) -> np.ndarray:
    """Standard error of measurement of agreement, ``sqrt(MSE + max(MSC - MSE, 0) / n)`` (module docstring)."""
    return np.sqrt(ms.mse + np.maximum(ms.msc - ms.mse, 0.0) / ms.n)


def mdc95(sem_value) -> np.ndarray:
    """Minimal detectable change at 95 % confidence, ``1.96 sqrt(2) SEM``."""
    return 1.96 * np.sqrt(2.0) * np.asarray(sem_value, dtype=float)


def bootstrap_indices(n: int, n_boot: int, seed: int) -> np.ndarray:
    """``(n_boot, n)`` subject indices drawn with replacement by numpy's ``Generator(PCG64)`` seeded with
    ``seed``: they depend only on ``n``, ``n_boot`` and ``seed``, so every measure of the same subjects gets the
    same draws."""
    return np.random.default_rng(seed).integers(0, n, size=(n_boot, n))


@dataclass(frozen=True)
class Reliability:
    """ICC(A,1) and ICC(C,1) of a measure with percentile bootstrap intervals, its SEM and MDC95 (arrays over
    the measure's leading axes, or scalars for a whole curve, whose SEM and MDC are NaN).

    Attributes
    ----------
    n, k : int
        Subjects and trials.
    mean : ndarray
        Mean over subjects and trials.
    icc_a1, icc_a1_lo, icc_a1_hi, icc_c1, icc_c1_lo, icc_c1_hi : ndarray
        The coefficients and their intervals.
    sem, mdc95 : ndarray
        :func:`sem`, :func:`mdc95`.
    """

    n: int
    k: int
    mean: np.ndarray
    icc_a1: np.ndarray
    icc_a1_lo: np.ndarray
    icc_a1_hi: np.ndarray
    icc_c1: np.ndarray
    icc_c1_lo: np.ndarray
    icc_c1_hi: np.ndarray
    sem: np.ndarray
    mdc95: np.ndarray


def reliability(y, indices, level: float = 0.95, pooled: bool = False) -> Reliability:
    """The reliability of ``y`` (shape ``(..., n, k)``: subjects x trials last, e.g. ``(n_bins, n, k)``) with
    the bootstrap draws ``indices`` (``(n_boot, n)``, :func:`bootstrap_indices`); ``pooled``: of the whole curve,
    ``y`` of shape ``(n_bins, n, k)``. Replicates whose coefficient is undefined (0/0) are left out of the
    percentiles."""
    y = np.asarray(y, dtype=float)
    ms = mean_squares(y)
    boot = mean_squares(np.take(y, indices, axis=-2))  # leading axes, then one per replicate
    q = [50 * (1 - level), 50 * (1 + level)]
    out = {"n": ms.n, "k": ms.k, "mean": y.mean(axis=(-2, -1)).mean(axis=0) if pooled else y.mean(axis=(-2, -1))}
    for kind, name in (("A,1", "icc_a1"), ("C,1", "icc_c1")):
        b = icc(boot, kind, pooled)
        out[name] = icc(ms, kind, pooled)
        ok = np.isfinite(b).any(axis=-1)
        lo_hi = np.nanpercentile(np.where(ok[..., None], b, 0.0), q, axis=-1)
        out[f"{name}_lo"], out[f"{name}_hi"] = (np.where(ok, v, np.nan) for v in lo_hi)
    s = np.full(np.shape(out["icc_a1"]), np.nan) if pooled else sem(ms)
    return Reliability(**out, sem=s, mdc95=mdc95(s))
