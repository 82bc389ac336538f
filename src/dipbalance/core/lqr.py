"""Linear quadratic regulator of eqs. (5)-(7).

The gain comes from python-control's ``lqr`` (its Riccati solver is scipy's
``solve_continuous_are`` where slycot is not installed); the tests check it
against the Riccati equation solved with scipy directly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np

from .model import BodyParams, SingleParams, linearize
from .study import R_MIN_EIGENVALUE, r_definiteness

__all__ = [
    "R_MIN_EIGENVALUE",
    "r_definiteness",
    "r_matrix",
    "lqr_gain",
    "lqr_gains_batch",
    "Gains",
    "state_weight",
    "design",
    "design_single",
    "mirror_poles",
]


def r_matrix(alpha: float, beta: float, omega: float = 0.0) -> np.ndarray:
    """Input weighting of eq. (7), ``R = alpha diag(beta, 1/beta)``, with a cross-weight beyond the paper:
    ``R = alpha [[beta, omega], [omega, 1/beta]]`` (the post-stroke study's controller).

    ``omega = 0`` is eq. (7) exactly. A cross-weighted ``R`` must be positive definite with margin:
    the smallest eigenvalue of ``R / alpha`` must exceed :data:`R_MIN_EIGENVALUE` (1e-4), i.e.
    ``omega^2 < 1`` nearly; otherwise a ``ValueError`` names the values.
    """
    if not (alpha > 0 and beta > 0):
        raise ValueError(f"alpha and beta must be > 0, got alpha={alpha!r}, beta={beta!r}")
    if omega == 0:
        return alpha * np.diag([beta, 1.0 / beta])
    lam = float(r_definiteness(beta, omega))
    if not lam > R_MIN_EIGENVALUE:
        raise ValueError(
            f"controller R = alpha [[beta, omega], [omega, 1/beta]] with beta={beta!r}, omega={omega!r} is not "
            f"positive definite enough: smallest eigenvalue of R/alpha {lam:.3g} <= {R_MIN_EIGENVALUE:g}; "
            f"allowed: omega^2 < 1 - (a margin growing as beta departs from 1)"
        )
    return alpha * np.array([[beta, omega], [omega, 1.0 / beta]], dtype=float)


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Optimal gain ``K`` minimising eq. (5): ``K = R^-1 B^T P`` with ``P`` the
    stabilising solution of ``A^T P + P A - P B R^-1 B^T P + Q = 0``
    (``control.lqr``).

    The control law is eq. (6), ``tau_ctl = -K x``.
    """
    A, B, Q, R = (np.asarray(v, dtype=float) for v in (A, B, Q, R))
    K, _, _ = control.lqr(A, B, Q, R)
    return np.asarray(K, dtype=float)


@dataclass(frozen=True)
class Gains:
    """LQR design for one parameter set.

    Attributes
    ----------
    K : ndarray, shape (n_inputs, n_states)
        Gain of eq. (6).
    A, B : ndarray
        Linearised plant of eq. (4).
    poles_open, poles_closed : ndarray of complex
        Eigenvalues of ``A`` and ``A - B K``.
    """

    K: np.ndarray
    A: np.ndarray
    B: np.ndarray
    poles_open: np.ndarray
    poles_closed: np.ndarray

    def as_dict(self) -> dict:
        """Plain-Python form for JSON (complex poles as ``[re, im]`` pairs)."""

        def cplx(v):
            return [[float(z.real), float(z.imag)] for z in np.sort_complex(v)]

        return {
            "K": self.K.tolist(),
            "A_lin": self.A.tolist(),
            "B_lin": self.B.tolist(),
            "poles_open": cplx(self.poles_open),
            "poles_closed": cplx(self.poles_closed),
        }


def state_weight(Q, n: int) -> np.ndarray:
    """``Q`` of eq. (5): ``None`` -> ``I_n``; a length-``n`` vector -> ``diag(Q)``; else an n x n matrix."""
    if Q is None:
        return np.eye(n)
    Qm = np.asarray(Q, dtype=float)
    if Qm.ndim == 1:
        Qm = np.diag(Qm)
    if Qm.shape != (n, n):
        raise ValueError(
            f"controller.Q: shape {Qm.shape} given; a length-{n} diagonal or an {n}x{n} matrix is required"
        )
    return Qm


def _design(A, B, Q, R) -> Gains:
    K = lqr_gain(A, B, Q, R)
    return Gains(K=K, A=A, B=B, poles_open=np.linalg.eigvals(A), poles_closed=np.linalg.eigvals(A - B @ K))


def _lyapunov_batch(Acl: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``P`` with ``Acl^T P + P Acl + M = 0`` for a batch (``(n, k, k)``), by the Kronecker form
    ``(I (x) Acl^T + Acl^T (x) I) vec P = -vec M``."""
    n, k, _ = Acl.shape
    eye = np.eye(k)
    At = np.swapaxes(Acl, 1, 2)
    L = np.einsum("ij,nkl->nikjl", eye, At).reshape(n, k * k, k * k)
    L += np.einsum("nij,kl->nikjl", At, eye).reshape(n, k * k, k * k)
    P = np.linalg.solve(L, -M.reshape(n, k * k, 1)).reshape(n, k, k)
    return 0.5 * (P + np.swapaxes(P, 1, 2))


def lqr_gains_batch(A: np.ndarray, B: np.ndarray, Q: np.ndarray, Rs: np.ndarray, newton_steps: int = 2) -> np.ndarray:
    """LQR gains ``K = R^-1 B^T P`` of one plant for a batch of input weights ``Rs`` (``(n, m, m)``).

    ``P`` from the stable invariant subspace of the Hamiltonian ``[[A, -B R^-1 B^T], [-Q, -A^T]]``
    (its eigenvectors ``[U1; U2]`` of the eigenvalues with negative real part, ``P = U2 U1^-1``),
    all designs in one batched ``numpy.linalg.eig``; then ``newton_steps`` Newton (Kleinman) steps
    ``K <- R^-1 B^T P_K`` with ``P_K`` from the closed-loop Lyapunov equation, which take the gain to
    the accuracy of a direct solver (tests: against ``scipy.linalg.solve_continuous_are``). About
    100x faster than one :func:`lqr_gain` per design; the three-parameter fit's 672 designs take
    well under a second.

    Returns
    -------
    ndarray, shape (n, m, n_states)
        Gains; a design whose Hamiltonian has no clean split of its eigenvalues is NaN.
    """
    Rs = np.asarray(Rs, dtype=float)
    n, k = Rs.shape[0], A.shape[0]
    Rinv_Bt = np.linalg.solve(Rs, np.broadcast_to(B.T, (n,) + B.T.shape))
    H = np.zeros((n, 2 * k, 2 * k))
    H[:, :k, :k], H[:, :k, k:] = A, -(B @ Rinv_Bt)
    H[:, k:, :k], H[:, k:, k:] = -Q, -A.T
    w, V = np.linalg.eig(H)
    order = np.argsort(w.real, axis=1)
    ranked = np.take_along_axis(w.real, order, 1)
    split = np.all(ranked[:, :k] < 0, axis=1) & np.all(ranked[:, k:] > 0, axis=1)
    U = np.take_along_axis(V, order[:, None, :k], 2)
    P = np.real(np.linalg.solve(np.swapaxes(U[:, :k], 1, 2), np.swapaxes(U[:, k:], 1, 2)))
    P = 0.5 * (P + np.swapaxes(P, 1, 2))
    K = Rinv_Bt @ P
    for _ in range(newton_steps):
        Acl = A - B @ K
        P = _lyapunov_batch(Acl, Q + np.swapaxes(K, 1, 2) @ Rs @ K)
        K = Rinv_Bt @ P
    K[~split] = np.nan
    return K


def design(body: BodyParams, alpha: float, beta: float, Q: Sequence | None = None, omega: float = 0.0) -> Gains:
    """LQR for the double inverted pendulum with ``Q`` (default ``I4``) and
    ``R = alpha diag(beta, 1/beta)`` (eqs. 5-7); with ``omega != 0`` the cross-weighted
    ``R = alpha [[beta, omega], [omega, 1/beta]]`` (:func:`r_matrix`)."""
    A, B = linearize(body)
    return _design(A, B, state_weight(Q, 4), r_matrix(alpha, beta, omega))


def design_single(sip: SingleParams, alpha: float, Q: Sequence | None = None) -> Gains:
    """LQR for the single inverted pendulum of Appendix 1 (``R = alpha``)."""
    A, B = sip.linearize()
    return _design(A, B, state_weight(Q, 2), np.array([[float(alpha)]]))


def mirror_poles(poles: np.ndarray) -> np.ndarray:
    """Reflect right-half-plane poles into the left half plane (``-conj(p)``).

    The "minimal control" limit of the Discussion: for large ``alpha`` the LQR
    closed-loop poles are the open-loop poles with unstable ones mirrored.
    """
    p = np.asarray(poles, dtype=complex)
    return np.where(p.real > 0, -np.conj(p), p)
