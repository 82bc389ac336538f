"""Tests of dipbalance.core.lqr: eq. (7), the Riccati equation solved independently
with scipy, closed-loop stability and the minimal-effort (mirror-pole) limit."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from dipbalance.core.lqr import design, design_single, lqr_gain, mirror_poles, r_matrix
from dipbalance.core.model import BodyParams, linearize, single_from_body

ALPHAS = [1e-4, 1.0, 1e4, 1e6]
BETAS = [0.1, 0.3, 1.0, 2.0]


def test_r_matrix_form():
    np.testing.assert_allclose(r_matrix(2.0, 0.3), [[0.6, 0.0], [0.0, 2.0 / 0.3]], rtol=1e-15)
    np.testing.assert_allclose(r_matrix(1e6, 1.0), 1e6 * np.eye(2), rtol=1e-15)


@pytest.mark.parametrize(
    "alpha,beta", [(0.0, 1.0), (-1.0, 1.0), (1.0, 0.0), (1.0, -0.3), (float("nan"), 1.0), (1.0, float("nan"))]
)
def test_r_matrix_rejects_nonpositive(alpha, beta):
    with pytest.raises(ValueError, match="alpha and beta must be > 0"):
        r_matrix(alpha, beta)
    with pytest.raises(ValueError):
        design(BodyParams(), alpha, beta)


def _care_gain(A, B, Q, R):
    """K = R^-1 B^T P with P from scipy's ARE solver called directly (the library goes
    through python-control's lqr, so this is a second path to the same equation)."""
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def _closed_loop_cost(A, B, Q, R, K):
    """P_K of the closed loop: (A - BK)^T P + P (A - BK) + Q + K^T R K = 0, so that
    the cost (5) from x0 is x0^T P_K x0."""
    return solve_continuous_lyapunov((A - B @ K).T, -(Q + K.T @ R @ K))


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


EPS = np.finfo(float).eps


def _schur_tolerance(P):
    """Relative accuracy to expect of a gain from the Schur method (``solve_continuous_are``,
    which python-control calls): it takes ``P = U2 U1^-1`` from an orthonormal basis ``[U1; U2]``
    of the Hamiltonian's stable subspace, so ``K = R^-1 B^T P`` is accurate to about
    ``eps * cond(U1)`` (Laub 1979), with ``cond(U1) = sqrt((1 + s_max(P)^2) / (1 + s_min(P)^2))``.
    That factor is ~20 at alpha = 1e-4 and grows with ``||P||`` to ~7e11 at alpha = 1e6 (the
    problem itself stays well conditioned: a first-order perturbation of every entry of A, B, Q,
    R by eps moves K by <= 80 eps at every alpha and beta tested). The constant 16 n = 64 covers
    the rounding of the other steps (the Lyapunov solve, R^-1 B^T P): measured on one machine under
    three OpenBLAS kernels, the discrepancy was at most 19 eps cond(U1) (at alpha = 1e-4, where
    cond(U1) is smallest) and at most 0.16 eps cond(U1) for alpha >= 1.
    """
    s = np.linalg.svd(P, compute_uv=False)
    return 16 * P.shape[0] * EPS * np.sqrt((1 + s[0] ** 2) / (1 + s[-1] ** 2))


@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("beta", BETAS)
def test_design_solves_riccati_and_stabilises(alpha, beta):
    body = BodyParams()
    g = design(body, alpha, beta)
    A, B = linearize(body)
    np.testing.assert_array_equal(g.A, A)
    np.testing.assert_array_equal(g.B, B)
    Q = np.eye(4)
    R = alpha * np.diag([beta, 1.0 / beta])
    assert g.K.shape == (2, 4)
    # Optimality without any ARE solver: K is the fixed point of the Newton
    # (Kleinman) iteration K <- R^-1 B^T P_K, P_K from the closed-loop Lyapunov equation; one
    # Newton step from K lands on the exact gain to second order, so the step's length is K's
    # error, which the Schur method bounds (_schur_tolerance: 3e-12 at alpha = 1, 6e-5 at alpha
    # = 1e4 and beta = 2, where ||P|| = 6.5e9; measured 2.3e-7 there under OpenBLAS's Haswell kernel).
    P_K = _closed_loop_cost(A, B, Q, R, g.K)
    tol = _schur_tolerance(P_K)
    assert _rel(np.linalg.solve(R, B.T @ P_K), g.K) < tol
    # scipy's ARE solver called directly: K = R^-1 B^T P, to the same accuracy.
    assert _rel(g.K, _care_gain(A, B, Q, R)) < tol
    cl = np.linalg.eigvals(A - B @ g.K)
    np.testing.assert_allclose(np.sort_complex(g.poles_closed), np.sort_complex(cl), rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(g.poles_open), np.sort_complex(np.linalg.eigvals(A)), rtol=1e-12)
    assert np.all(cl.real < 0)


@pytest.mark.parametrize("alpha", [1e-4, 1.0])
def test_gain_minimises_the_quadratic_cost(alpha, rng):
    # every nearby stabilising gain costs more: trace(P_K') > trace(P_K)
    body = BodyParams()
    A, B = linearize(body)
    Q, R = np.eye(4), alpha * np.diag([0.3, 1 / 0.3])
    K = design(body, alpha, 0.3).K
    J0 = np.trace(_closed_loop_cost(A, B, Q, R, K))
    for _ in range(10):
        dK = rng.standard_normal(K.shape) * 1e-3 * np.abs(K).max()
        J = np.trace(_closed_loop_cost(A, B, Q, R, K + dK))
        assert J > J0 * (1 + 1e-12)


def test_design_custom_q():
    body = BodyParams()
    Q = np.diag([10.0, 5.0, 1.0, 0.5])
    g = design(body, 1.0, 0.3, Q=Q)
    A, B = linearize(body)
    R = np.diag([0.3, 1 / 0.3])
    assert _rel(g.K, _care_gain(A, B, Q, R)) < _schur_tolerance(_closed_loop_cost(A, B, Q, R, g.K))


def _mirror_by_hand(open_poles):
    # minimal-effort LQR limit: stable poles stay, unstable ones reflect to -conj(p)
    return np.sort_complex(np.array([-np.conj(p) if p.real > 0 else p for p in open_poles]))


def _max_rel(a, b):
    a, b = np.sort_complex(a), np.sort_complex(b)
    return np.max(np.abs(a - b) / np.abs(b))


@pytest.mark.parametrize("beta", BETAS)
def test_expensive_control_mirrors_unstable_poles(beta):
    g = design(BodyParams(), 1e6, beta)
    expected = _mirror_by_hand(g.poles_open)
    assert _max_rel(g.poles_closed, expected) < 1e-3
    g_cheap = design(BodyParams(), 1e-4, beta)
    assert _max_rel(g_cheap.poles_closed, _mirror_by_hand(g_cheap.poles_open)) > 1e-1


def test_mirror_poles_function():
    p = np.array([2.0 + 0j, -3.0, 1.0 + 2.0j, 1.0 - 2.0j, -0.5 + 1j])
    np.testing.assert_allclose(mirror_poles(p), [-2.0, -3.0, -1.0 + 2.0j, -1.0 - 2.0j, -0.5 + 1j], rtol=0, atol=0)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_design_single(alpha):
    sip = single_from_body(BodyParams())
    g = design_single(sip, alpha)
    lam = np.sqrt(sip.m * sip.g * sip.c / sip.j_pivot)  # open-loop poles +-lambda (hand)
    np.testing.assert_allclose(np.sort(g.poles_open.real), [-lam, lam], rtol=1e-12)
    A = np.array([[0.0, 1.0], [lam**2, 0.0]])
    B = np.array([[0.0], [1.0 / sip.j_pivot]])
    K_ref = _care_gain(A, B, np.eye(2), np.array([[alpha]]))
    assert g.K.shape == (1, 2)
    R = np.array([[alpha]])
    P_K = _closed_loop_cost(A, B, np.eye(2), R, g.K)
    tol = _schur_tolerance(P_K)  # as in test_design_solves_riccati_and_stabilises
    assert _rel(g.K, K_ref) < tol
    assert _rel(np.linalg.solve(R, B.T @ P_K), g.K) < tol
    assert np.all(g.poles_closed.real < 0)
    rel = _max_rel(g.poles_closed, np.array([-lam, -lam]))
    if alpha == 1e6:
        assert rel < 1e-3
    if alpha == 1e-4:
        assert rel > 1e-1


def test_lqr_gain_matches_riccati_on_a_textbook_plant():
    # double integrator with Q = I, R = 1: K = [1, sqrt(3)] (hand solution of the ARE)
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    K = lqr_gain(A, B, np.eye(2), np.eye(1))
    np.testing.assert_allclose(K, [[1.0, np.sqrt(3.0)]], rtol=1e-9)


def test_gains_as_dict_is_json():
    g = design(BodyParams(), 1e6, 0.3)
    d = json.loads(json.dumps(g.as_dict()))
    np.testing.assert_allclose(d["K"], g.K, rtol=0)
    np.testing.assert_allclose(d["A_lin"], g.A, rtol=0)
    poles = np.array([complex(re, im) for re, im in d["poles_closed"]])
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(g.poles_closed), rtol=1e-15)
    assert len(d["poles_open"]) == 4
