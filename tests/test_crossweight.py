"""Tests of the cross-weighted controller R = alpha [[beta, omega], [omega, 1/beta]] (beyond the paper; the
post-stroke study's model): the LQR gain against a direct Riccati solution, omega = 0 bit-identical to
eq. (7), the positive-definiteness rule, set ids, the closed forms against python-control's frequency
response and against simulation (Monte Carlo, 4 standard errors)."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest
from conftest import TABLE1
from scipy.linalg import solve_continuous_are

from dipbalance.core.closed_form import ip_band_weighted
from dipbalance.core.ip import IPSettings, estimate_ip
from dipbalance.core.lqr import design, lqr_gain, r_matrix
from dipbalance.core.model import BodyParams, linearize, output_matrices
from dipbalance.core.noise import motor_noise, trial_rng
from dipbalance.core.simulate import simulate_trial
from dipbalance.core.study import R_MIN_EIGENVALUE, PSet, beta_interval, omega_limit, parse_pset_id, r_definiteness
from dipbalance.fit.model import pointwise_ip
from dipbalance.pipeline.gains import gains_for_set

BODY = BodyParams()


@pytest.mark.parametrize("alpha,beta,omega", [(1e6, 0.3, 0.5), (1e6, 1.0, -0.9), (1.0, 2.0, 0.3), (1e4, 0.1, 0.2)])
def test_gain_with_omega_solves_riccati(alpha, beta, omega):
    A, B = linearize(BODY)
    R = alpha * np.array([[beta, omega], [omega, 1 / beta]])
    np.testing.assert_array_equal(r_matrix(alpha, beta, omega), R)
    P = solve_continuous_are(A, B, np.eye(4), R)
    K_ref = np.linalg.solve(R, B.T @ P)
    K = design(BODY, alpha, beta, omega=omega).K
    assert np.max(np.abs(K - K_ref)) / np.max(np.abs(K_ref)) < 1e-6
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)
    # the cross-weight changes the gain (the test would not pass with omega dropped)
    assert np.max(np.abs(K - design(BODY, alpha, beta).K)) / np.max(np.abs(K_ref)) > 1e-3


def test_omega_zero_is_bit_identical_to_eq7():
    A, B = linearize(BODY)
    for alpha, beta in ((1e6, 0.3), (1.0, 2.0)):
        K7 = lqr_gain(A, B, np.eye(4), alpha * np.diag([beta, 1.0 / beta]))
        np.testing.assert_array_equal(design(BODY, alpha, beta, omega=0.0).K, K7)
        np.testing.assert_array_equal(design(BODY, alpha, beta).K, K7)


def test_not_positive_definite_rejected():
    assert float(r_definiteness(1.0, 1.0)) == pytest.approx(0.0, abs=1e-15)
    lam = float(r_definiteness(0.3, 0.6))
    assert lam == pytest.approx(np.linalg.eigvalsh([[0.3, 0.6], [0.6, 1 / 0.3]])[0], rel=1e-12)
    for beta, omega in ((1.0, 1.0), (1.0, -1.0), (0.5, 1.0), (1.0, 0.99995)):
        with pytest.raises(ValueError, match="positive definite"):
            r_matrix(1e6, beta, omega)
        with pytest.raises(ValueError, match="positive definite"):
            PSet("table1", 1e6, beta, 0.9, omega=omega)
    r_matrix(1e6, 1.0, 0.9998)  # smallest eigenvalue 2e-4: allowed


@pytest.mark.parametrize("beta", [0.01, 0.268, 1.0, 3.0])
def test_the_edge_of_the_valid_region_is_where_the_smallest_eigenvalue_reaches_its_limit(beta):
    """omega_limit(beta) and the ends of beta_interval(omega) are where numpy's smallest eigenvalue of
    [[beta, omega], [omega, 1/beta]] equals R_MIN_EIGENVALUE (to rounding); just inside they are accepted by
    r_matrix, just outside rejected."""
    lim = float(omega_limit(beta))
    assert np.linalg.eigvalsh([[beta, lim], [lim, 1 / beta]])[0] == pytest.approx(R_MIN_EIGENVALUE, abs=1e-12)
    r_matrix(1e6, beta, lim * (1 - 1e-9))
    with pytest.raises(ValueError, match="positive definite"):
        r_matrix(1e6, beta, lim * (1 + 1e-9))
    lo, hi = beta_interval(-lim)
    assert min(abs(lo - beta), abs(hi - beta)) <= 1e-6 * beta and lo * hi == pytest.approx(1.0, rel=1e-12)
    for b in (lo, hi):
        assert np.linalg.eigvalsh([[b, lim], [lim, 1 / b]])[0] == pytest.approx(R_MIN_EIGENVALUE, abs=1e-12)
    assert beta_interval(0.0) == (0.0, math.inf) and beta_interval(0.99995) == (1.0, 1.0)


def test_set_ids_gain_omega_only_when_nonzero():
    old = PSet("table1", 1e6, 0.3, 0.9)
    assert old.id == "table1/alpha=1e+06_beta=0.3_sigma_r=0.9" == PSet("table1", 1e6, 0.3, 0.9, omega=0.0).id
    assert "omega" not in old.as_dict()
    new = PSet("table1", 1e6, 0.3, 0.9, delay=0.05, omega=-0.3)
    assert new.id == "table1/alpha=1e+06_beta=0.3_sigma_r=0.9_omega=-0.3_delay=0.05"
    assert parse_pset_id(new.id) == {
        "body_model": "table1",
        "alpha": 1e6,
        "beta": 0.3,
        "sigma_r": 0.9,
        "omega": -0.3,
        "delay": 0.05,
    }
    assert new.as_dict()["omega"] == -0.3


def test_pointwise_regression_against_python_control():
    """The post-stroke study's closed form (fit.model.pointwise_ip, bpf_geom) with omega: Re S_12 / S_11,
    S = H diag(sigma_r^2, 1) H^* with H from python-control's state-space response."""
    K = design(BODY, 1e6, 0.4, omega=0.4).K
    A, B = linearize(BODY)
    C, D = output_matrices(BODY)
    sys = control.ss(A - B @ K, B, C - D @ K, D)
    f = np.arange(1.0, 6.01, 0.5)
    sr = 1.3
    ref = []
    for fk in f:
        H = np.asarray(sys(2j * np.pi * fk))
        S = H @ np.diag([sr**2, 1.0]) @ H.conj().T
        ref.append(S[0, 1].real / S[0, 0].real)
    np.testing.assert_allclose(pointwise_ip(BODY, K, f, sr, "bpf_geom"), ref, rtol=1e-10)


MC_TRIALS, MC_T, FS, SR, SIGMA2 = 24, 50.0, 1000.0, 0.9, 10.0


def test_closed_form_with_omega_matches_simulation():
    """40-trial-style Monte Carlo with omega = 0.5: the band-weighted closed form (principal axis, Hann
    window) within 4 SE of the mean simulated IP in every band 1.1-5.9 Hz."""
    omega, beta = 0.5, 0.3
    K = design(BODY, 1e6, beta, omega=omega).K
    st = IPSettings(f_min=1.1, f_max=5.9, f_step=0.4, window="hann")
    n = int(MC_T * FS)
    cop, theta = np.empty((MC_TRIALS, n)), np.empty((MC_TRIALS, n))
    for t in range(MC_TRIALS):
        w = motor_noise(trial_rng(22, "mc-omega0.5", t), n, SR, SIGMA2)
        r = simulate_trial(BODY, K, w, FS, label=f"omega/{t}")
        cop[t], theta[t] = r["cop"], r["theta_f"]
    ip = estimate_ip(cop, theta, FS, st)
    mean, se = ip.mean(axis=0), ip.std(axis=0, ddof=1) / math.sqrt(MC_TRIALS)
    theory = ip_band_weighted(BODY, K, SR, FS, st)
    assert np.all(np.abs(mean - theory) < 4 * se), (mean, theory, se)
    # power: omega moves the curve by more than the tolerance somewhere
    theory0 = ip_band_weighted(BODY, design(BODY, 1e6, beta).K, SR, FS, st)
    assert np.max(np.abs(theory - theory0) / (4 * se)) > 1


def test_the_gains_stage_designs_a_set_with_its_cross_weight(tmp_path):
    """Rule gains (pipeline/gains.py) passes the set's omega to the LQR: its K is the direct Riccati
    solution with the cross-weighted R (as in test_gain_with_omega_solves_riccati), the record names
    omega; a set without it gets no omega key (the paper's records are unchanged)."""
    ps = PSet("table1", 1e4, 0.5, 0.9, omega=0.4)
    rec = gains_for_set(ps.as_dict(), dict(TABLE1), [1.0] * 4, tmp_path / "g.json")
    A, B = linearize(BodyParams())
    R = 1e4 * np.array([[0.5, 0.4], [0.4, 2.0]])
    P = solve_continuous_are(A, B, np.eye(4), R)
    np.testing.assert_allclose(rec["K"], np.linalg.solve(R, B.T @ P), rtol=1e-6)
    assert rec["status"] == "ok" and rec["omega"] == 0.4
    assert json.loads((tmp_path / "g.json").read_text())["pset"].endswith("_omega=0.4")
    plain = gains_for_set(PSet("table1", 1e4, 0.5, 0.9).as_dict(), dict(TABLE1), [1.0] * 4, tmp_path / "p.json")
    assert "omega" not in plain and not np.allclose(plain["K"], rec["K"], rtol=1e-3)
