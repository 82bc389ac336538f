"""The controllers of the curve model (:class:`dipbalance.fit.model.CurveModel`): what a fit varies besides
the noise ratio sigma_r.

A controller is one class with two methods: :meth:`Controller.gains` designs the gain of each design
point (``beta``, ``omega``) and says why a point has none; :meth:`Controller.components` gives the
closed loop's band-integrated co-spectra of the two motor-noise inputs, ``(A, B)`` with the band
co-spectrum ``S(sigma_r) = sigma_r^2 A + B`` (:func:`dipbalance.core.closed_form.noise_components`),
from which every sigma_r's IP follows; :meth:`Controller.omega_limit` and :meth:`Controller.beta_interval` say
where the designs with a gain end (the valid region a refinement and a profile stay inside). Two controllers
are defined:

- :class:`LQR` -- ``u = -K x`` with K of eqs. (5)-(7) and ``R = alpha [[beta, omega], [omega, 1/beta]]``
  (``omega = 0``: the paper's ``R = alpha diag(beta, 1/beta)``; the cross-weight is the post-stroke
  study's), one Riccati solution per design (python-control, :func:`dipbalance.core.lqr.design`) or all
  designs at once (:func:`dipbalance.core.lqr.lqr_gains_batch`);
- :class:`DelayedLQR` -- the same gain fed back with a delay and sensory noise,
  ``u = -K (x(t - tau_d) + n(t - tau_d))`` (beyond the paper, its Limitations): the generalised Nyquist
  test of the delayed loop (:func:`dipbalance.core.stability.delay_stability`) and the exact delay in the
  frequency response (:func:`dipbalance.core.closed_form.loop_components`), shared between the
  controllers of several delays and sensory-noise levels through a :class:`LoopCache`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..core.closed_form import BandWeights, LoopComponents, loop_components, noise_components
from ..core.delay import Feedback
from ..core.lqr import design, lqr_gains_batch, state_weight
from ..core.model import BodyParams, linearize
from ..core.stability import DelayMargin, delay_margin, delay_stability
from ..core.study import R_MIN_EIGENVALUE, beta_interval, omega_limit, r_definiteness

__all__ = ["Controller", "LQR", "DelayedLQR", "LoopCache", "SOLVERS"]

#: How :class:`LQR` solves the Riccati equation: one design at a time (python-control) or all at once
#: (the Hamiltonian's stable subspace and two Newton steps; the three-parameter grid's hundreds of designs).
SOLVERS = ("riccati", "batch")


class Controller(ABC):
    """The feedback law of a curve model: its gains per design point and the noise components of its loop."""

    alpha: float

    @abstractmethod
    def gains(self, body: BodyParams, beta, omega) -> tuple[np.ndarray, np.ndarray]:
        """Gains ``K`` (``(n, 2, 4)``, NaN where none) of the designs ``(beta[i], omega[i])``, and for each
        design why it has none (``""`` where it has one)."""

    @abstractmethod
    def components(self, body: BodyParams, K, weights: BandWeights, design: tuple) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)``, shape ``(n_f, 2, 2)`` each, of the loop with gain ``K`` of ``design`` ``(beta, omega)``:
        the band co-spectrum of ``(-F_x, tau1)`` is ``sigma_r^2 A + B`` (``weights``: the estimator's layout)."""

    def omega_limit(self, beta: float) -> float:
        """The edge of the valid region of omega at ``beta``: a design with ``|omega|`` at or beyond it has no
        gain (infinite: no such edge)."""
        return math.inf

    def beta_interval(self, omega: float) -> tuple[float, float]:
        """The open interval of beta in which the designs of cross-weight ``omega`` have a gain."""
        return 0.0, math.inf


def _r_batch(alpha: float, beta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    R = np.empty(beta.shape + (2, 2))
    R[..., 0, 0], R[..., 1, 1] = beta, 1.0 / beta
    R[..., 0, 1] = R[..., 1, 0] = omega
    return alpha * R


@dataclass(frozen=True)
class LQR(Controller):
    """``u = -K x`` with the LQR gain of eqs. (5)-(7), ``Q`` (default ``I4``) and
    ``R = alpha [[beta, omega], [omega, 1/beta]]``.

    ``solver`` (:data:`SOLVERS`): ``"riccati"``, python-control's ``lqr`` per design; a design whose closed
    loop is not stable, or whose ``R`` is not positive definite (:func:`dipbalance.core.lqr.r_matrix`), has
    no gain. ``"batch"``: one :func:`~dipbalance.core.lqr.lqr_gains_batch` for all designs; a cross-weight
    with ``R / alpha``'s smallest eigenvalue <= :data:`~dipbalance.core.study.R_MIN_EIGENVALUE` has no gain,
    nor a design without a stabilising solution. The two solvers agree to the Riccati solution's accuracy
    (tests/test_fit_recordings.py), not bit for bit: each fit keeps the solver it was made with.
    """

    alpha: float
    Q: object = None
    solver: str = "riccati"

    def __post_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"LQR solver {self.solver!r} is not one of {list(SOLVERS)}")

    def gains(self, body: BodyParams, beta, omega) -> tuple[np.ndarray, np.ndarray]:
        beta = np.atleast_1d(np.asarray(beta, dtype=float))
        omega = np.broadcast_to(np.asarray(omega, dtype=float), beta.shape)
        if self.solver == "batch":
            return self._batch(body, beta, omega)
        K = np.full(beta.shape + (2, 4), np.nan)
        reason = np.full(beta.shape, "", dtype=object)
        for i, (b, o) in enumerate(zip(beta, omega)):
            try:
                g = design(body, self.alpha, float(b), self.Q, float(o))
            except ValueError as err:  # R not positive definite
                reason[i] = str(err)
                continue
            if not np.all(np.isfinite(g.K)) or np.any(g.poles_closed.real >= 0):
                reason[i] = "LQR closed loop not stable"
            else:
                K[i] = g.K
        return K, reason

    def _batch(self, body: BodyParams, beta: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lam = r_definiteness(beta, omega)
        ok = (omega == 0) | (lam > R_MIN_EIGENVALUE)
        reason = np.full(beta.shape, "", dtype=object)
        if not ok.all():  # the reasons' text only where needed: a refinement designs one point at a time
            lam_bad = np.round(lam[~ok], 6).astype(str)
            reason[~ok] = np.char.add("R not positive definite: min eig(R/alpha) = ", lam_bad).tolist()
        A, B = linearize(body)
        K = np.full(beta.shape + (2, 4), np.nan)
        K[ok] = lqr_gains_batch(A, B, state_weight(self.Q, 4), _r_batch(self.alpha, beta[ok], omega[ok]))
        reason[ok & ~np.all(np.isfinite(K), axis=(-2, -1))] = "LQR: no stabilising solution"
        return K, reason

    def components(self, body: BodyParams, K, weights: BandWeights, design: tuple) -> tuple[np.ndarray, np.ndarray]:
        return noise_components(body, K, weights)

    def omega_limit(self, beta: float) -> float:
        """Where ``R`` stops being positive definite enough (:func:`dipbalance.core.study.omega_limit`)."""
        return float(omega_limit(beta))

    def beta_interval(self, omega: float) -> tuple[float, float]:
        """:func:`dipbalance.core.study.beta_interval`."""
        return beta_interval(omega)


class LoopCache:
    """LQR gains (eq. 7, ``omega = 0``, python-control) and delay margins per beta, delayed-loop stability
    and band-integrated noise components per (beta, delay), of one body, alpha, band layout and sampling
    rate: shared by the :class:`DelayedLQR` controllers of several delays and sensory-noise levels."""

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


class DelayedLQR(Controller):
    """``u = -K (x(t - tau_d) + n(t - tau_d))``: the LQR gain of eq. (7) fed back with the delay and the
    sensory noise of ``feedback`` (:class:`~dipbalance.core.delay.Feedback`); the gains, stability and loop
    components of the body, alpha and band layout of ``loops``. A design whose delayed loop is unstable has
    no gain; its components add the sensory co-spectrum to ``B``
    (:meth:`~dipbalance.core.closed_form.LoopComponents.combined`)."""

    def __init__(self, loops: LoopCache, feedback: Feedback):
        self.loops, self.feedback, self.alpha = loops, feedback, loops.alpha

    def gains(self, body: BodyParams, beta, omega) -> tuple[np.ndarray, np.ndarray]:
        if body is not self.loops.body or np.any(np.asarray(omega) != 0):
            raise ValueError("DelayedLQR: the gains of its LoopCache's body at omega = 0 only")
        beta = np.atleast_1d(np.asarray(beta, dtype=float))
        K = np.full(beta.shape + (2, 4), np.nan)
        reason = np.full(beta.shape, "", dtype=object)
        for i, b in enumerate(beta):
            if self.loops.gain(b) is None:
                reason[i] = "LQR closed loop not stable"
            elif not self.loops.stable(b, self.feedback.delay):
                reason[i] = f"the feedback delay {self.feedback.delay:g} s destabilises the loop"
            else:
                K[i] = self.loops.gain(b)
        return K, reason

    def components(self, body: BodyParams, K, weights: BandWeights, design: tuple) -> tuple[np.ndarray, np.ndarray]:
        if weights is not self.loops.weights or self.loops.fs != self.feedback.fs:
            raise ValueError("DelayedLQR: the band layout and sampling rate of its LoopCache only")
        return self.loops.components(design[0], self.feedback.delay).combined(self.feedback)
