"""The objective of every fit, and group comparisons that follow the evidence.

- :func:`rmse`: the one weighted, masked root-mean-square residual, vectorised over model curves (a grid)
  and data curves (subjects, bootstrap replicates).
- :class:`Scoring`: the objective's frequency range and weights as explicit settings: every bin or
  the bins from ``f_min`` Hz; equal weights or ``1 / SE^2`` per bin; residuals of IP/CoM or of its
  logarithm (:meth:`Scoring.score`). :func:`objective` is the one a fit uses (config ``fit.scoring``);
  :func:`scorings` gives the four variants the report shows (all bins; from ``fit.rmse_f_min``; 1/SE^2;
  log residuals), each subject's optimum under them is :func:`dipbalance.fit.groups.subject_sensitivity`.
- :func:`mode_summary`: censored estimates (on a grid limit) counted apart, not averaged as
  observed; the share on each side of beta = 1 (the two modes).
- :func:`group_effects`: two groups' per-subject estimates as effect sizes with CIs (Hodges-Lehmann
  shift of log beta, i.e. a ratio; AUC; share above beta = 1 with Newcombe's CI and Fisher's test;
  within the beta <= 1 mode), the power of each test for the observed effect, and
  :func:`effect_wording` ("differ", "inconclusive", "no difference of the stated size").
  No normality pre-test chooses the test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.inference import (
    fisher_exact,
    fisher_power,
    hodges_lehmann,
    mann_whitney_power,
    newcombe_difference,
)

__all__ = [
    "Scoring",
    "scorings",
    "OBJECTIVES",
    "objective",
    "rmse",
    "mode_summary",
    "group_effects",
    "effect_wording",
]


#: Smallest model IP/CoM whose logarithm a log-residual scoring takes (below: clipped).
LOG_FLOOR = 1e-6


def rmse(model, data, weights=None) -> np.ndarray:
    """Weighted root-mean-square of ``model - data`` over the bins of the last axis, ``sqrt(sum_k w_k r_k^2 /
    sum_k w_k)``, over the bins where the data are finite and ``w_k > 0`` (``weights`` None: 1 at every
    finite bin).

    Parameters
    ----------
    model : array_like, shape (..., n_f)
        Model curves, e.g. a grid of closed-form curves ``(n_beta, n_sigma, n_f)``.
    data : array_like, shape (n_f,) or (n_curves, n_f)
        One data curve or a stack (NaN: no value).
    weights : array_like, optional
        Per-bin weights, the shape of ``data``.

    Returns
    -------
    ndarray
        ``model.shape[:-1]`` for one curve; ``(n_curves,) + model.shape[:-1]`` for a stack.

    One curve is summed directly over its scored bins. A stack is summed by the expansion
    ``sum w (m - y)^2 = sum w m^2 - 2 sum w m y + sum w y^2``: one matrix product for every model curve and
    data curve (a grid of thousands of cells against hundreds of bootstrap curves), rather than a (curves x
    cells x bins) array; it differs from the direct sum only by rounding. A model curve with a NaN bin (an
    invalid design) is NaN.
    """
    R = np.asarray(model, dtype=float)
    Y = np.asarray(data, dtype=float)
    W = np.isfinite(Y).astype(float) if weights is None else np.where(np.isfinite(Y), weights, 0.0)
    if Y.ndim == 1:
        keep = W > 0
        d = R[..., keep] - Y[keep]
        return np.sqrt(np.sum(W[keep] * d**2, axis=-1) / np.sum(W[keep]))
    Y0 = np.where(W > 0, Y, 0.0)
    flat = R.reshape(-1, R.shape[-1])
    ss = W @ (flat**2).T - 2.0 * (W * Y0) @ flat.T + (W * Y0**2).sum(axis=1)[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.sqrt(np.maximum(ss, 0.0) / W.sum(axis=1)[:, None])
    return out.reshape((len(Y),) + R.shape[:-1])


@dataclass(frozen=True)
class Scoring:
    """An objective of the fit: the weighted root-mean-square residual (:func:`rmse`) over the chosen bins.

    ``f_min``: bins with frequency >= f_min Hz (None: every bin); ``weights``: ``"equal"`` or
    ``"inverse_variance"`` (1 / SE^2 per bin, the curves' ``se``); ``residual``: ``"linear"`` (model - data)
    or ``"log"`` (log model - log data).
    """

    name: str
    f_min: float | None = None
    weights: str = "equal"
    residual: str = "linear"

    def __post_init__(self):
        if self.weights not in ("equal", "inverse_variance"):
            raise ValueError(f"scoring {self.name}: weights {self.weights!r} is not 'equal' or 'inverse_variance'")
        if self.residual not in ("linear", "log"):
            raise ValueError(f"scoring {self.name}: residual {self.residual!r} is not 'linear' or 'log'")

    @property
    def floor(self) -> float:
        """The lowest frequency (Hz) scored: ``f_min``, or 0 for every bin."""
        return self.f_min or 0.0

    def bin_weights(self, freqs, curves, se=None) -> np.ndarray:
        """Each bin's weight in the objective, the shape of ``curves`` (``(n_f,)`` or ``(n_curves, n_f)``): 0
        where a curve has no value or the bin lies below ``f_min``; else 1, or 1/SE^2 (0 without a positive SE)."""
        Y = np.asarray(curves, dtype=float)
        f = np.asarray(freqs, dtype=float)
        W = (np.isfinite(Y) & ((f >= self.f_min - 1e-9) if self.f_min is not None else True)).astype(float)
        if self.weights == "inverse_variance":
            if se is None:
                raise ValueError(f"scoring {self.name}: 1/SE^2 weights need the curves' SE")
            s = np.asarray(se, dtype=float)
            W = np.where((W > 0) & np.isfinite(s) & (s > 0), W / np.where(s > 0, s, 1.0) ** 2, 0.0)
        return W

    def score(self, model, curves, freqs, se=None) -> np.ndarray:
        """The objective of the model curves ``model`` (..., n_f) against one data curve ``(n_f,)`` or a stack
        ``(n_curves, n_f)`` at the frequencies ``freqs`` (``se``: the curves' SE for ``inverse_variance``):
        :func:`rmse` of the (log) residuals with :meth:`bin_weights`."""
        R, Y = np.asarray(model, dtype=float), np.asarray(curves, dtype=float)
        W = self.bin_weights(freqs, Y, se)
        if self.residual == "log":
            R = np.log(np.maximum(R, LOG_FLOOR))
            Y = np.log(np.where(Y > 0, Y, np.nan))
            W = np.where(np.isfinite(Y), W, 0.0)
        return rmse(R, Y, W)


def scorings(rmse_f_min: float) -> tuple[Scoring, ...]:
    """The four variants: all bins; from ``rmse_f_min`` (config ``fit.rmse_f_min``); 1/SE^2; log residuals."""
    return (
        Scoring("all_bins"),
        Scoring("from_f_min", f_min=float(rmse_f_min)),
        Scoring("inverse_se2", weights="inverse_variance"),
        Scoring("log_residuals", residual="log"),
    )


#: The objectives a fit uses (config ``fit.scoring``; the schema's default is ``from_f_min``): one for the
#: body-model fit (rule fit_grid) and the group and subject fits (group_fit, subject_fits), so that one curve
#: gets one optimum; the other scorings are reported beside it.
OBJECTIVES = ("from_f_min", "all_bins")


def objective(name: str, rmse_f_min: float) -> Scoring:
    """The :class:`Scoring` named by config ``fit.scoring`` (one of :data:`OBJECTIVES`): equal weights, linear
    residuals, over the bins from ``rmse_f_min`` Hz (``from_f_min``) or over every bin (``all_bins``)."""
    if name not in OBJECTIVES:
        raise ValueError(f"fit.scoring: {name!r} is not one of {list(OBJECTIVES)}")
    return next(s for s in scorings(rmse_f_min) if s.name == name)


def mode_summary(values, censored, split: float = 1.0) -> dict:
    """Counts on each side of ``split`` (the two modes) and the median of the uncensored values only."""
    v = np.asarray(values, dtype=float)
    c = np.asarray(censored, dtype=bool)
    return {
        "n": int(v.size),
        "n_censored": int(c.sum()),
        "median_uncensored": float(np.median(v[~c])) if (~c).any() else math.nan,
        "n_above": int((v > split).sum()),
        "n_at_or_below": int((v <= split).sum()),
        "share_above": float(np.mean(v > split)) if v.size else math.nan,
    }


def group_effects(a, b, split: float = 1.0, level: float = 0.05, n_sim: int = 2000, seed: int = 0) -> dict:
    """Effect sizes of ``a`` against ``b`` (per-subject beta of two groups) with CIs and the power for them.

    - ``ratio``, ``ratio_low``, ``ratio_high``: exp of the Hodges-Lehmann shift of log values (a / b as a
      typical ratio) with its 95 % CI; ``auc`` = P(A > B) + P(A = B)/2; ``mwu_power``: the power of the
      two-sided Mann-Whitney test at ``level`` for that AUC (Noether);
    - ``share_a``, ``share_b``: shares above ``split``; ``share_diff`` with Newcombe's CI; ``fisher_p``;
      ``fisher_power``: the power of Fisher's test at the observed shares (simulation, ``seed``);
    - ``low_mode_ratio`` (and CI): the Hodges-Lehmann ratio within ``<= split`` in both groups.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    hl = hodges_lehmann(np.log(a), np.log(b))
    xa, xb = int((a > split).sum()), int((b > split).sum())
    d, lo, hi = newcombe_difference(xa, a.size, xb, b.size)
    _, p_f = fisher_exact(xa, a.size, xb, b.size)
    la, lb = a[a <= split], b[b <= split]
    low = hodges_lehmann(np.log(la), np.log(lb)) if la.size and lb.size else None
    return {
        "ratio": math.exp(hl.shift),
        "ratio_low": math.exp(hl.low),
        "ratio_high": math.exp(hl.high),
        "auc": hl.auc,
        "mwu_power": mann_whitney_power(hl.auc, a.size, b.size, level),
        "share_a": xa / a.size,
        "share_b": xb / b.size,
        "share_diff": d,
        "share_diff_low": lo,
        "share_diff_high": hi,
        "fisher_p": p_f,
        "fisher_power": fisher_power(xa / a.size, a.size, xb / b.size, b.size, level, n_sim, seed),
        "low_mode_ratio": math.exp(low.shift) if low else math.nan,
        "low_mode_ratio_low": math.exp(low.low) if low else math.nan,
        "low_mode_ratio_high": math.exp(low.high) if low else math.nan,
    }


def effect_wording(p: float, power: float, ci: tuple[float, float], null: float, level: float = 0.05) -> str:
    """Wording that follows the evidence: "differ" if p < level; otherwise "inconclusive" when the CI still
    holds effects the test had little power for (power < 0.8 at the observed size), else "no difference
    detected; the CI bounds the effect"."""
    if math.isfinite(p) and p < level:
        return f"differ (p {p:.2g}; CI {ci[0]:.3g}–{ci[1]:.3g} excludes {null:g})"
    if not math.isfinite(power) or power < 0.8:
        return (
            f"inconclusive: p {p:.2g}, power {power:.0%} for the observed effect; the CI {ci[0]:.3g}–{ci[1]:.3g} "
            "holds both no effect and effects of practical size"
        )
    return f"no difference detected (p {p:.2g}); the CI {ci[0]:.3g}–{ci[1]:.3g} bounds the effect"
