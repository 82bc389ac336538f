"""Stability of the delayed feedback loop (beyond the paper: its Limitations).

With the feedback delay of :mod:`dipbalance.core.delay`, ``u = -K x(t - tau_d)``,
the linearised closed loop (eq. 4 / App. 3) has the characteristic
quasi-polynomial ``det(s I - A + B K e^{-s tau_d})``, with infinitely many roots.

- :func:`delay_stability` -- the generalised Nyquist test: with
  ``G(s) = K (s I - A)^-1 B`` and ``P`` right-half-plane eigenvalues of ``A``
  (2 for the upright double inverted pendulum), the loop is stable iff
  ``det(I + G(j w) e^{-j w tau_d})`` encircles the origin ``P`` times
  counter-clockwise as ``w`` runs over the real axis;
- :func:`delay_margin` -- the smallest delay at which a characteristic root
  reaches the imaginary axis: the largest delay the LQR gain still stabilises;
- :func:`discrete_loop`, :func:`discrete_delay_margin` -- the same for the loop the
  simulation runs: the linearised plant stepped by semi-implicit Euler at ``dt``
  (velocity first, then the angle with the new velocity, as ``core/_kernel.c``)
  with ``u_k = -K x_{k-d}``; its margin is a whole number of samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .model import BodyParams, linearize, output_matrices

__all__ = [
    "DelayStability",
    "DelayMargin",
    "DiscreteMargin",
    "loop_transfer",
    "delay_stability",
    "delay_margin",
    "delayed_loop",
    "discrete_loop",
    "discrete_radius",
    "discrete_delay_margin",
    "discrete_frequency_response",
]


def loop_transfer(body: BodyParams, K, omega) -> np.ndarray:
    """Open-loop transfer ``G(j w) = K (j w I - A)^-1 B`` (A, B of eq. 4), shape ``(n_w, 2, 2)``."""
    A, B = linearize(body)
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    X = np.linalg.solve(1j * w[:, None, None] * np.eye(4) - A, np.broadcast_to(B, (len(w), 4, 2)))
    return np.asarray(K, dtype=float) @ X


def _omega_max(body: BodyParams, K) -> float:
    """A frequency (rad/s) beyond which ``||G(j w)|| < 0.1``: there ``det(I + G e^{-j w tau})``
    stays in a disc around 1 that excludes 0, whatever the delay."""
    w = np.geomspace(1.0, 1e8, 321)
    norm = np.linalg.norm(loop_transfer(body, K, w), ord=2, axis=(1, 2))
    big = np.flatnonzero(norm >= 0.1)
    return float(w[min(big[-1] + 1, len(w) - 1)]) if big.size else 1.0


@dataclass(frozen=True)
class DelayStability:
    """Result of :func:`delay_stability`.

    ``winding`` is the number of counter-clockwise encirclements of the origin
    by ``det(I + G(j w) e^{-j w tau})`` for ``w`` from -inf to inf;
    ``open_loop_rhp`` the number of right-half-plane eigenvalues of ``A``; the
    loop is stable iff they are equal (generalised Nyquist criterion).
    """

    delay: float
    stable: bool
    winding: int
    open_loop_rhp: int
    min_abs_det: float
    message: str


def delay_stability(body: BodyParams, K, delay: float, max_step: float = 0.25) -> DelayStability:
    """Generalised Nyquist test of ``u = -K x(t - delay)`` on the linearised plant (eq. 4).

    ``det(I + G(j w) e^{-j w delay})`` is evaluated on ``0 <= w <= w_max``
    (:func:`_omega_max`) on a grid refined until no step turns its phase by more
    than ``max_step`` rad; by conjugate symmetry the winding over the whole axis
    is twice that over ``w >= 0``.
    """
    A, _ = linearize(body)
    p = int(np.sum(np.linalg.eigvals(A).real > 0))
    wmax = _omega_max(body, K)
    n = int(max(20000, 40 * wmax * delay))
    for _ in range(8):
        w = np.unique(np.concatenate([np.linspace(0.0, wmax, n), np.geomspace(1e-4, wmax, 4000)]))
        G = loop_transfer(body, K, w) * np.exp(-1j * w * delay)[:, None, None]
        F = (1 + G[:, 0, 0]) * (1 + G[:, 1, 1]) - G[:, 0, 1] * G[:, 1, 0]
        steps = np.angle(F[1:] / F[:-1])
        if np.max(np.abs(steps)) <= max_step:
            break
        n *= 4
    else:
        raise RuntimeError(f"delay_stability: the phase of det(I + G e^(-j w tau)) did not resolve at tau = {delay}")
    half = (steps.sum() + np.angle(1.0 / F[-1])) / (2 * np.pi)
    winding = int(round(2 * half))
    stable = winding == p and float(np.min(np.abs(F))) > 1e-9
    msg = (
        f"delayed loop (tau_d = {1e3 * delay:g} ms) {'stable' if stable else 'unstable'}: "
        f"det(I + K (jwI - A)^-1 B e^(-jw tau_d)) encircles 0 {winding} time(s), "
        f"A has {p} right-half-plane pole(s)"
    )
    return DelayStability(float(delay), bool(stable), winding, p, float(np.min(np.abs(F))), msg)


@dataclass(frozen=True)
class DelayMargin:
    """Result of :func:`delay_margin`: the delay (s) and frequency (rad/s) at which the first
    characteristic root reaches the imaginary axis (``inf`` and ``nan`` if none does)."""

    delay: float
    omega: float

    @property
    def f_hz(self) -> float:
        return self.omega / (2 * np.pi)


def _unit_roots(G: np.ndarray) -> np.ndarray:
    """Roots ``z`` of ``det(I + G z) = 1 + tr(G) z + det(G) z^2``, sorted by modulus, shape ``(n, 2)``."""
    c1 = G[..., 0, 0] + G[..., 1, 1]
    c2 = G[..., 0, 0] * G[..., 1, 1] - G[..., 0, 1] * G[..., 1, 0]
    disc = np.sqrt(c1 * c1 - 4 * c2 + 0j)
    # numerically stable pair: q = -(c1 + sign disc) / 2, z1 = q / c2, z2 = 1 / q
    q = -(c1 + np.where(np.real(np.conj(c1) * disc) >= 0, disc, -disc)) / 2
    z = np.stack([q / c2, 1.0 / q], axis=-1)
    return np.take_along_axis(z, np.argsort(np.abs(z), axis=-1), axis=-1)


def delay_margin(body: BodyParams, K, n_grid: int = 20000) -> DelayMargin:
    """The largest delay the gain ``K`` still stabilises: the smallest ``tau > 0`` at which
    ``det(j w I - A + B K e^{-j w tau}) = 0`` for some real ``w``.

    On the imaginary axis the characteristic equation is ``det(I + G(j w) z) = 0``
    with ``z = e^{-j w tau}`` on the unit circle, ``G`` of :func:`loop_transfer`.
    Its two roots ``z_i(w)`` are found in closed form; where ``|z_i| = 1``
    (bracketed on a log grid of ``w``, then Brent's method) the loop has a root
    at ``j w`` for ``tau = (-arg z_i mod 2 pi) / w``. The margin is the least
    such ``tau`` (a loop stable at ``tau = 0`` stays stable below it, since roots
    move continuously with ``tau``).
    """
    w = np.geomspace(1e-3, _omega_max(body, K), n_grid)
    r = np.abs(_unit_roots(loop_transfer(body, K, w))) - 1.0
    best = DelayMargin(math.inf, math.nan)
    for i in range(2):
        for k in np.flatnonzero(np.sign(r[:-1, i]) * np.sign(r[1:, i]) < 0):

            def f(lw, i=i):
                return float(np.abs(_unit_roots(loop_transfer(body, K, [math.exp(lw)]))[0, i]) - 1.0)

            lw = brentq(f, math.log(w[k]), math.log(w[k + 1]), xtol=1e-13)
            wc = math.exp(lw)
            z = _unit_roots(loop_transfer(body, K, [wc]))[0, i]
            tau = float(np.mod(-np.angle(z), 2 * np.pi) / wc)
            if tau < best.delay:
                best = DelayMargin(tau, wc)
    return best


def discrete_loop(body: BodyParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gamma)`` of one semi-implicit Euler step of the linearised plant (eq. 4):
    ``x_{k+1} = Phi x_k + Gamma u_k`` with ``v' = v + dt (A21 q + A22 v + B2 u)``, ``q' = q + dt v'``."""
    A, B = linearize(body)
    A21, A22, B2 = A[2:, :2], A[2:, 2:], B[2:]
    eye = np.eye(2)
    Phi = np.block([[eye + dt * dt * A21, dt * eye + dt * dt * A22], [dt * A21, eye + dt * A22]])
    Gamma = np.vstack([dt * dt * B2, dt * B2])
    return Phi, Gamma


def discrete_radius(Phi: np.ndarray, Gamma: np.ndarray, K, d: int) -> float:
    """Spectral radius of ``x_{k+1} = Phi x_k - Gamma K x_{k-d}`` (companion form of ``[x_k ... x_{k-d}]``);
    the loop is stable iff it is < 1."""
    n = Phi.shape[0]
    M = np.zeros((n * (d + 1), n * (d + 1)))
    M[:n, :n] = Phi
    M[:n, n * d :] -= Gamma @ np.asarray(K, dtype=float)
    if d:
        M[n:, :-n] = np.eye(n * d)
    return float(np.max(np.abs(np.linalg.eigvals(M))))


@dataclass(frozen=True)
class DiscreteMargin:
    """Result of :func:`discrete_delay_margin`: ``samples``, the (fractional) delay in samples at which a root
    of the simulated loop's characteristic equation first reaches the unit circle; ``stable``, the largest
    whole delay that is stable (checked by the spectral radius at ``stable`` and ``stable + 1``); ``dt``."""

    samples: float
    stable: int
    dt: float

    @property
    def delay(self) -> float:
        """The fractional margin in seconds."""
        return self.samples * self.dt


def _discrete_transfer(Phi: np.ndarray, Gamma: np.ndarray, K, theta) -> np.ndarray:
    """``G(z) = K (z I - Phi)^-1 Gamma`` at ``z = e^{j theta}``, shape ``(n, 2, 2)``."""
    z = np.exp(1j * np.atleast_1d(np.asarray(theta, dtype=float)))
    X = np.linalg.solve(z[:, None, None] * np.eye(Phi.shape[0]) - Phi, np.broadcast_to(Gamma, (len(z),) + Gamma.shape))
    return np.asarray(K, dtype=float) @ X


def discrete_frequency_response(body: BodyParams, K, f_hz, fs: float, delay: int = 0) -> np.ndarray:
    """The z-domain counterpart of :func:`~dipbalance.core.closed_form.frequency_response`: the response of
    ``y = (-F_x, tau1)`` to the per-sample motor noise ``w_k`` in the loop the simulation runs, at
    ``z = exp(j 2 pi f / fs)``, shape ``(n_f, 2, 2)``.

    The linearised semi-implicit Euler step (:func:`discrete_loop`) ``x_{k+1} = Phi x_k + Gamma tau_k`` with
    the torque ``tau_k = -K x_{k-d} + w_k`` (``d = delay`` samples, as ``core.simulate.step_loop``), and the
    outputs of sample ``k`` from its state and torque, ``y_k = C x_k + D tau_k``
    (:func:`~dipbalance.core.model.output_matrices`: ``-F_x = -m J ddq_k``, ``tau1``). With
    ``zeta = z^{-d}``: ``X = (z I - Phi + Gamma K zeta)^{-1} Gamma W`` and
    ``H = (C - D K zeta) (z I - Phi + Gamma K zeta)^{-1} Gamma + D``. As ``fs -> inf`` it tends to the
    continuous response with the exact delay ``d / fs``.
    """
    dt = 1.0 / float(fs)
    Phi, Gamma = discrete_loop(body, dt)
    C, D = output_matrices(body)
    K = np.asarray(K, dtype=float)
    z = np.exp(2j * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float)) * dt)
    Kz = K[None] * (z ** -int(delay))[:, None, None]
    M = z[:, None, None] * np.eye(Phi.shape[0]) - Phi + Gamma @ Kz
    X = np.linalg.solve(M, np.broadcast_to(Gamma, (len(z),) + Gamma.shape))
    return (C - D @ Kz) @ X + D


def discrete_delay_margin(body: BodyParams, K, fs: float, n_grid: int = 20000) -> DiscreteMargin:
    """The delay margin of the loop the simulation runs (:func:`discrete_loop`, ``u_k = -K x_{k-d}``).

    On the unit circle ``z = e^{j theta}`` the characteristic equation ``det(z^d (z I - Phi) + Gamma K) = 0``
    is ``det(I + G(z) zeta) = 0`` with ``zeta = z^{-d}`` (``G`` of :func:`_discrete_transfer`); where one of
    its two roots has ``|zeta| = 1`` (bracketed on a log grid of ``theta`` in (0, pi], then Brent) the loop
    has a root on the unit circle at ``d = (-arg zeta mod 2 pi) / theta`` samples, the discrete counterpart of
    :func:`delay_margin`. The least such ``d`` is ``samples``; ``stable = ceil(samples) - 1``, confirmed by
    :func:`discrete_radius` (< 1 there, >= 1 one sample later; a ``RuntimeError`` if not).
    """
    dt = 1.0 / float(fs)
    Phi, Gamma = discrete_loop(body, dt)
    th = np.geomspace(1e-6, np.pi, n_grid)
    r = np.abs(_unit_roots(_discrete_transfer(Phi, Gamma, K, th))) - 1.0
    best = math.inf
    for i in range(2):
        for k in np.flatnonzero(np.sign(r[:-1, i]) * np.sign(r[1:, i]) < 0):

            def f(lt, i=i):
                return float(np.abs(_unit_roots(_discrete_transfer(Phi, Gamma, K, [math.exp(lt)]))[0, i]) - 1.0)

            lt = brentq(f, math.log(th[k]), math.log(th[k + 1]), xtol=1e-13)
            tc = math.exp(lt)
            zeta = _unit_roots(_discrete_transfer(Phi, Gamma, K, [tc]))[0, i]
            best = min(best, float(np.mod(-np.angle(zeta), 2 * np.pi) / tc))
    if not math.isfinite(best):
        return DiscreteMargin(math.inf, -1, dt)
    d = math.ceil(best) - 1
    if not (discrete_radius(Phi, Gamma, K, d) < 1.0 <= discrete_radius(Phi, Gamma, K, d + 1)):
        raise RuntimeError(f"discrete_delay_margin: {best:.3f} samples, but {d} is not the last stable whole delay")
    return DiscreteMargin(best, d, dt)


def delayed_loop(body: BodyParams, K: np.ndarray, tau: float) -> dict:
    """The loop of gain ``K`` with feedback delay ``tau`` (s): its stability (:func:`delay_stability`, the
    generalised Nyquist criterion) and the gain's delay margin (:func:`delay_margin`), as the gains record of a
    delayed set holds them (``stable``, ``winding``, ``open_loop_rhp``, ``delay_margin`` s, ``margin_omega``
    rad/s, ``message``)."""
    st = delay_stability(body, K, tau)
    m = delay_margin(body, K)
    return {
        "stable": st.stable,
        "winding": st.winding,
        "open_loop_rhp": st.open_loop_rhp,
        "delay_margin": m.delay,
        "margin_omega": m.omega,
        "message": st.message,
    }
