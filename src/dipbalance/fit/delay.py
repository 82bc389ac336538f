"""Refit of (beta, sigma_r) with a feedback delay and sensory noise (beyond the paper).

The paper's Limitations leave the neural transmission delay and sensory noise
out of the model. :class:`DelayEvaluator` is :class:`dipbalance.fit.grid.Evaluator`
(the band-weighted closed form of Appendix 4, metrics of "Comparison of
Simulation and Human Experimental Results") for the loop
``u = -K (x(t - tau_d) + n(t - tau_d))``: per beta one LQR design (eqs. 5-7),
the generalised Nyquist test of the delayed loop
(:func:`dipbalance.core.stability.delay_stability`) and one frequency response
with the exact delay (:func:`dipbalance.core.closed_form.feedback_components`).
A beta whose gain the delay destabilises gives NaN metrics, so no optimum lands
on it. :func:`refit` returns the grid optima of :mod:`dipbalance.fit.grid` (vectorised).
"""

from __future__ import annotations

import numpy as np

from ..core.bands import window_mask
from ..core.closed_form import BandWeights, LoopComponents, feedback_components, loop_components
from ..core.delay import Feedback
from ..core.lqr import design
from ..core.model import BodyParams
from ..core.stability import DelayMargin, delay_margin, delay_stability
from .grid import Evaluator
from .scoring import Scoring

__all__ = ["DelayEvaluator", "LoopCache", "delayed_components", "refit", "REFIT_KEYS"]

#: Keys of :func:`refit` per optimum: (beta, sigma_r, rmse) of the rmse and paper-procedure optima.
REFIT_KEYS = ("beta_fit", "sigma_r_fit", "rmse_fit", "beta_fit_paper", "sigma_r_fit_paper")


class LoopCache:
    """LQR gains and delay margins per beta, delayed-loop stability and band-integrated noise
    components per (beta, delay), of one body, alpha, band layout and sampling rate: shared by the
    evaluators of several delays and sensory-noise levels."""

    def __init__(self, body: BodyParams, alpha: float, Q=None, weights: BandWeights | None = None, fs: float = 1000.0):
        self.body, self.alpha, self.Q, self.weights, self.fs = body, float(alpha), Q, weights, float(fs)
        self._K: dict = {}
        self._margin: dict = {}
        self._stable: dict = {}
        self._comps: dict = {}

    def gain(self, beta: float):
        """K of eqs. (5-7), or None if the LQR closed loop is not stable."""
        if beta not in self._K:
            g = design(self.body, self.alpha, beta, self.Q)
            ok = bool(np.all(np.isfinite(g.K)) and np.all(g.poles_closed.real < 0))
            self._K[beta] = g.K if ok else None
        return self._K[beta]

    def margin_of(self, beta: float) -> DelayMargin | None:
        """:func:`~dipbalance.core.stability.delay_margin` of the gain (None without a stable gain)."""
        if beta not in self._margin:
            K = self.gain(beta)
            self._margin[beta] = delay_margin(self.body, K) if K is not None else None
        return self._margin[beta]

    def margin(self, beta: float) -> float:
        """The delay margin (s) of the gain; NaN without a stable gain."""
        m = self.margin_of(beta)
        return m.delay if m is not None else float("nan")

    def stable(self, beta: float, delay: float) -> bool:
        """The LQR loop of ``beta`` is stable with ``delay``: below the delay margin it is (roots
        move continuously with the delay and none has reached the imaginary axis); from the
        margin on, the generalised Nyquist test decides."""
        key = (beta, float(delay))
        if key not in self._stable:
            K = self.gain(beta)
            self._stable[key] = K is not None and (
                delay == 0 or delay < self.margin(beta) or delay_stability(self.body, K, delay).stable
            )
        return self._stable[key]

    def components(self, beta: float, delay: float) -> LoopComponents:
        """:func:`~dipbalance.core.closed_form.loop_components` of the (stable) loop."""
        key = (beta, float(delay))
        if key not in self._comps:
            self._comps[key] = loop_components(self.body, self.gain(beta), self.weights, delay, self.fs)
        return self._comps[key]


def delayed_components(
    loops: LoopCache, beta: float, weights: BandWeights, feedback: Feedback
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the band co-spectrum ``sigma_r^2 A + B`` of the delayed loop with sensory
    noise (:func:`~dipbalance.core.closed_form.feedback_components`), NaN if the LQR loop
    (eqs. 5-7) or the delayed loop is not stable."""
    if not loops.stable(beta, feedback.delay):
        nan = np.full((len(weights.centers), 2, 2), np.nan)
        return nan, nan
    if loops.weights is weights and loops.fs == feedback.fs:
        return loops.components(beta, feedback.delay).combined(feedback)
    return feedback_components(loops.body, loops.gain(beta), weights, feedback)


class DelayEvaluator(Evaluator):
    """:class:`~dipbalance.fit.grid.Evaluator` with a feedback delay and sensory noise in the closed form.

    Parameters
    ----------
    body, alpha, fs, settings, human, comparison, Q, rmse_f_min, weights
        As :class:`~dipbalance.fit.grid.Evaluator`.
    feedback : Feedback
        The loop's delay (s) and sensory noise (:class:`~dipbalance.core.delay.Feedback`).
    loops : LoopCache, optional
        Gains and stability shared with other evaluators of the same body and alpha.
    """

    def __init__(
        self,
        body,
        alpha,
        fs,
        settings,
        human,
        comparison,
        Q,
        rmse_f_min,
        weights,
        feedback: Feedback,
        loops: LoopCache | None = None,
    ):
        super().__init__(body, alpha, fs, settings, human, comparison, Q, rmse_f_min, weights)
        self.feedback = feedback
        self.loops = loops if loops is not None else LoopCache(body, alpha, Q, self.w, feedback.fs)

    def comps(self, beta):
        key = float(beta)
        if key not in self._cache:
            self._cache[key] = delayed_components(self.loops, key, self.w, self.feedback)
        return self._cache[key]


def _window_difference(ratio, ev: Evaluator, which: str) -> np.ndarray:
    """Average band-wise difference (``comparison.sign``) over ``comparison.{which}_window``, last axis bands."""
    m = window_mask(ev.w.centers, *ev.comparison[f"{which}_window"])
    d = (ratio[..., m] - ev.human[m]).mean(axis=-1)
    return d if ev.comparison["sign"] == "sim_minus_human" else -d


def _nanargmin(v) -> int | None:
    v = np.abs(np.asarray(v, dtype=float))
    return int(np.nanargmin(v)) if np.any(np.isfinite(v)) else None


def refit(ev: Evaluator, betas, sigma_rs, beta_ref: float = 1.0) -> dict:
    """Grid refit of (beta, sigma_r) against the human curve, as :mod:`dipbalance.fit.grid` does.

    The grid point of least rmse (:func:`~dipbalance.fit.grid.optimum_rmse`) and
    the paper's two-step procedure (:func:`~dipbalance.fit.grid.optimum_paper_procedure`:
    at the grid beta nearest ``beta_ref`` the sigma_r of least ``|diff_high|``
    (3-8 Hz), then at that sigma_r the beta of least ``|diff_low|`` (1.2-2.6 Hz)),
    on the same grid and with the same tie-breaking (first in beta-major order),
    vectorised over the grid.

    Returns
    -------
    dict
        ``beta_fit``, ``sigma_r_fit``, ``rmse_fit`` (least rmse), ``beta_fit_paper``,
        ``sigma_r_fit_paper`` (the paper's procedure) and ``n_stable`` (grid betas
        whose delayed loop is stable); NaN where no grid point is stable.
    """
    betas = np.atleast_1d(np.asarray(betas, dtype=float))
    sig = np.atleast_1d(np.asarray(sigma_rs, dtype=float))
    R = np.stack([ev.ratio(b, sig) for b in betas])  # (n_beta, n_sigma, n_bands)
    rm = Scoring("rmse", f_min=ev.rmse_f_min).score(R, ev.human, ev.w.centers)
    nan = float("nan")
    out = dict.fromkeys(REFIT_KEYS, nan)
    out["n_stable"] = int(np.isfinite(R).all(axis=(1, 2)).sum())
    k = _nanargmin(rm.ravel())
    if k is not None:
        i, j = divmod(k, len(sig))
        out.update(beta_fit=float(betas[i]), sigma_r_fit=float(sig[j]), rmse_fit=float(rm[i, j]))
    i_ref = int(np.argmin(np.abs(np.log(betas) - np.log(beta_ref))))
    j = _nanargmin(_window_difference(R[i_ref], ev, "high"))
    i = None if j is None else _nanargmin(_window_difference(R[:, j], ev, "low"))
    if i is not None:
        out.update(beta_fit_paper=float(betas[i]), sigma_r_fit_paper=float(sig[j]))
    return out
