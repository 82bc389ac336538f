"""Tests of dipbalance.simulate: seeding, noise statistics, the compiled step
loop against the Python reference and the semi-implicit Euler update written
out by hand, the output definitions (eq. 8, CoP, theta_F), the stationary
covariance against the discrete Lyapunov equation, and failure reporting."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from dipbalance import noise, simulate
from dipbalance.lqr import design, design_single
from dipbalance.model import BodyParams, com_position, forward_dynamics, linearize, single_from_body
from dipbalance.simulate import (COLUMNS, SimulationError, draw_noise, outputs_python, simulate_single,
                                 simulate_trial, step_loop_python, trial_seed)

from conftest import TABLE1, ref_com

FS = 1000.0
DT = 1.0 / FS


@pytest.fixture(scope="module")
def gains():
    return design(BodyParams(), 1e6, 0.3).K


@pytest.fixture(scope="module")
def trial(gains):
    body = BodyParams()
    w = draw_noise(trial_seed(11, "sim-test", 0), 20000, 0.9, 10.0)
    return body, w, simulate_trial(body, gains, w, FS)


# ----------------------------------------------------------------------------- seeds and noise


def test_trial_seed_is_the_documented_hash():
    import hashlib

    assert trial_seed(3, "alpha=1e6", 5) == hashlib.sha256(b"dipbalance-noise/3/alpha=1e6/5").digest()
    seeds = {(base, pid, t): trial_seed(base, pid, t)
             for base in (3, 4) for pid in ("alpha=1e6", "alpha=1e-4", "beta=2") for t in range(6)}
    assert len(set(seeds.values())) == len(seeds)
    assert trial_seed(4, "beta=2", 3) == seeds[(4, "beta=2", 3)]  # a pure function of its arguments
    with pytest.raises(ValueError):
        trial_seed(3, "x", -1)


def test_xoshiro256pp_first_outputs_by_hand():
    # state (1, 2, 3, 4): out = rotl(s0 + s3, 23) + s0 = 5 * 2^23 + 1; the update then gives
    # s = (7, 0, 2 ^ 2^18, 6 * 2^45), so out = rotl(7 + 6 * 2^45, 23) + 7 = 7 * 2^23 + 6 * 2^4 + 7
    state = [1, 2, 3, 4]
    assert noise.xoshiro256pp(state) == 5 * 2**23 + 1
    assert state == [7, 0, 2 ^ 2**18, 6 * 2**45]
    assert noise.xoshiro256pp(state) == 7 * 2**23 + 96 + 7


def test_compiled_noise_matches_python_reference():
    assert noise._kernel is not None, "compiled kernel dipbalance._kernel is not built"
    seed = trial_seed(8, "ref", 1)
    w = draw_noise(seed, 3000, 0.7, 2.5)
    np.testing.assert_array_equal(w, np.array(noise.noise_python(seed, 3000, 0.7 * 2.5, 2.5)))
    with pytest.raises(ValueError, match="32 bytes"):
        noise.noise_python(b"short", 1, 1.0, 1.0)
    with pytest.raises(ValueError, match="all zero"):
        draw_noise(bytes(32), 4, 1.0, 1.0)


def test_noise_is_gaussian():
    from scipy import stats

    n = 200_000
    z = draw_noise(trial_seed(6, "gauss", 0), n, 1.0, 1.0).ravel()
    # Kolmogorov-Smirnov against N(0, 1), and the tail mass beyond 3 SD against its binomial SE
    assert stats.kstest(z, "norm").pvalue > 1e-3
    p3 = 2 * stats.norm.sf(3.0)
    assert abs(np.mean(np.abs(z) > 3.0) - p3) < 4 * math.sqrt(p3 * (1 - p3) / z.size)
    assert abs(stats.kurtosis(z)) < 4 * math.sqrt(24 / z.size)  # excess kurtosis SE sqrt(24/n)


def test_trial_noise_streams_uncorrelated():
    n = 20000
    w = [draw_noise(trial_seed(1, pid, t), n, 1.0, 1.0)[:, 0] for pid in ("a", "b") for t in range(3)]
    c = np.corrcoef(w)
    off = c[~np.eye(len(w), dtype=bool)]
    assert np.max(np.abs(off)) < 4.5 / math.sqrt(n)  # SE of a correlation ~ 1/sqrt(n)


def test_draw_noise_statistics():
    n, sr, s2 = 200_000, 0.9, 10.0
    w = draw_noise(trial_seed(5, "noise", 0), n, sr, s2)
    assert w.shape == (n, 2)
    sig = np.array([sr * s2, s2])
    # mean SE sigma/sqrt(n); SD SE sigma/sqrt(2n)
    assert np.all(np.abs(w.mean(axis=0)) < 4 * sig / math.sqrt(n))
    assert np.all(np.abs(w.std(axis=0, ddof=1) - sig) < 4 * sig / math.sqrt(2 * n))
    r = np.corrcoef(w.T)[0, 1]
    assert abs(r) < 4 / math.sqrt(n)
    # white: autocorrelation at lags 1..5 and the cross-correlation of w1 and w2 at lag 1
    for k in range(2):
        x = w[:, k]
        for lag in range(1, 6):
            assert abs(np.corrcoef(x[lag:], x[:-lag])[0, 1]) < 4 / math.sqrt(n)
    assert abs(np.corrcoef(w[1:, 0], w[:-1, 1])[0, 1]) < 4 / math.sqrt(n)
    # same seed, same noise
    np.testing.assert_array_equal(w, draw_noise(trial_seed(5, "noise", 0), n, sr, s2))


# ----------------------------------------------------------------------------- step loop


def test_compiled_kernel_matches_python_reference(trial, gains):
    assert simulate._kernel is not None, "compiled step loop dipbalance._kernel is not built"
    body, w, out = trial
    n = 6000
    x, ddq, tau, fail = step_loop_python(body.kernel_constants(), gains, w[:n], DT, math.pi / 2)
    assert fail == -1
    sub = simulate_trial(body, gains, w[:n], FS)
    for i, name in enumerate(("q1", "q2", "dq1", "dq2")):
        np.testing.assert_allclose(sub[name], x[:, i], rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(sub[name], out[name][:n])  # prefix of the longer trial
    np.testing.assert_allclose(sub["tau_ctl1"], tau[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sub["tau_ctl2"], tau[:, 1], rtol=1e-12, atol=1e-12)


def test_compiled_outputs_match_model(trial, gains):
    # the kernel's CoM, force, CoP and theta_F against model.com_position / com_acceleration
    body, w, out = trial
    x = np.column_stack([out["q1"], out["q2"], out["dq1"], out["dq2"]])
    _, ddq, tau, fail = simulate._step_loop(body.kernel_constants(), gains, w, DT, math.pi / 2)
    ref = outputs_python(body, x, ddq, tau, w, DT)
    assert list(out) == list(COLUMNS) == list(ref)
    for name in COLUMNS:
        scale = np.max(np.abs(ref[name]))
        np.testing.assert_allclose(out[name], ref[name], rtol=1e-12, atol=1e-13 * scale, err_msg=name)


def test_semi_implicit_euler_update(trial, gains):
    body, w, out = trial
    x = np.column_stack([out["q1"], out["q2"], out["dq1"], out["dq2"]])
    np.testing.assert_array_equal(x[0], np.zeros(4))
    np.testing.assert_allclose(np.column_stack([out["tau_ctl1"], out["tau_ctl2"]]), -x @ gains.T,
                               rtol=1e-12, atol=1e-12)
    for k in [0, 1, 2, 17, 500, 4321, 12345, len(w) - 2]:
        tau = -gains @ x[k] + w[k]
        ddq = forward_dynamics(body, x[k], tau)[2:]
        dq_next = x[k, 2:] + DT * ddq
        q_next = x[k, :2] + DT * dq_next
        np.testing.assert_allclose(x[k + 1, 2:], dq_next, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(x[k + 1, :2], q_next, rtol=1e-12, atol=1e-15)


def test_python_reference_semi_implicit_euler_by_hand(gains):
    # tiny run of the Python loop against the update written with model functions
    body = BodyParams()
    w = np.random.default_rng(1).normal(0, 10, size=(50, 2))
    xs, dd, tt, fail = step_loop_python(body.kernel_constants(), gains, w, DT, 1.0)
    assert fail == -1
    x = np.zeros(4)
    for k in range(50):
        np.testing.assert_allclose(xs[k], x, rtol=1e-12, atol=1e-16)
        tau = -gains @ x + w[k]
        a = forward_dynamics(body, x, tau)[2:]
        np.testing.assert_allclose(dd[k], a, rtol=1e-11, atol=1e-13)
        dq = x[2:] + DT * a
        x = np.concatenate([x[:2] + DT * dq, dq])


# ----------------------------------------------------------------------------- outputs


def test_output_columns(trial):
    body, w, out = trial
    assert tuple(out) == COLUMNS
    n = len(w)
    for v in out.values():
        assert v.shape == (n,)
    np.testing.assert_allclose(out["t"], np.arange(n) / FS, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(out["w1"], w[:, 0])
    np.testing.assert_array_equal(out["w2"], w[:, 1])
    m = TABLE1["m1"] + TABLE1["m2"]
    # CoP uses the total ankle torque (control + noise); theta_F = -F_x / F_z
    np.testing.assert_allclose(out["cop"], (out["tau_ctl1"] + out["w1"]) / out["fz"], rtol=1e-12)
    np.testing.assert_allclose(out["theta_f"], -out["fx"] / out["fz"], rtol=1e-12)
    ref = np.array([ref_com(TABLE1, a, b) for a, b in zip(out["q1"][::997], out["q2"][::997])])
    np.testing.assert_allclose(out["com_x"][::997], ref[:, 0], rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(out["com_z"][::997], ref[:, 1], rtol=1e-12)
    h_up = (TABLE1["m1"] * TABLE1["c1"] + TABLE1["m2"] * (TABLE1["l1"] + TABLE1["c2"])) / m
    assert np.all(np.abs(out["com_z"] - h_up) < 1e-3)
    assert abs(np.mean(out["com_z"]) - 0.967) < 1e-3
    # F_z stays near m g in quiet standing
    assert np.all(np.abs(out["fz"] / (m * TABLE1["g"]) - 1) < 0.05)


def test_ground_reaction_force_is_m_times_com_acceleration(trial):
    """Semi-implicit Euler makes q_{k+1} - 2 q_k + q_{k-1} = dt^2 ddq_k exactly, so a
    second difference of the CoM position is an independent estimate of r''(t_k)."""
    body, w, out = trial
    m, g = TABLE1["m1"] + TABLE1["m2"], TABLE1["g"]
    # rz = sum of cosines; second difference directly on the position columns
    ax = (out["com_x"][2:] - 2 * out["com_x"][1:-1] + out["com_x"][:-2]) / DT**2
    az = (out["com_z"][2:] - 2 * out["com_z"][1:-1] + out["com_z"][:-2]) / DT**2
    fx, fz = out["fx"][1:-1], out["fz"][1:-1]
    scale_x = np.std(fx)
    assert scale_x > 1.0
    # residual: the second difference sees dq_k and dq_{k+1} in the quadratic terms (O(dt))
    assert np.max(np.abs(m * ax - fx)) < 1e-3 * scale_x
    assert np.max(np.abs(m * (az + g) - fz)) < 1e-3 * scale_x


def test_linear_theory_matches_nonlinear_outputs(trial, gains):
    """Linearised (App. 4) outputs y1 = -F_x and y2 = tau1 are C x + D tau with
    tau = -K x + w; the quiet-standing trial is small enough that they agree."""
    from dipbalance.model import output_matrices

    body, w, out = trial
    C, D = output_matrices(body)
    x = np.column_stack([out["q1"], out["q2"], out["dq1"], out["dq2"]])
    tau = -x @ gains.T + w
    y = x @ C.T + tau @ D.T
    np.testing.assert_allclose(-out["fx"], y[:, 0], atol=1e-3 * np.std(out["fx"]))
    np.testing.assert_allclose(out["tau_ctl1"] + out["w1"], y[:, 1], rtol=1e-12, atol=1e-12)


def _discrete_map(body, K):
    """Semi-implicit Euler of the linearised closed loop, x_{k+1} = Phi x_k + Gam w_k."""
    A, B = linearize(body)
    Acl = A - B @ K
    a, b = Acl[2:], B[2:]          # ddq = a x + b w
    I2 = np.eye(2)
    Phi = np.block([[np.hstack([I2, DT * I2]) + DT**2 * a], [np.hstack([np.zeros((2, 2)), I2]) + DT * a]])
    Gam = np.vstack([DT**2 * b, DT * b])
    return Phi, Gam


@pytest.mark.parametrize("alpha", [1e6, 1e-4])
def test_stationary_covariance_matches_discrete_lyapunov(alpha):
    body = BodyParams()
    K = design(body, alpha, 0.3).K
    sr, s2 = 0.9, 10.0
    Phi, Gam = _discrete_map(body, K)
    Sw = np.diag([(sr * s2) ** 2, s2**2])
    P = solve_discrete_lyapunov(Phi, Gam @ Sw @ Gam.T)
    n_tr, n, skip = 32, 40000, 5000  # discard 5 s of transient from x0 = 0
    stats = []
    for t in range(n_tr):
        w = draw_noise(trial_seed(99, f"lyap{alpha:g}", t), n, sr, s2)
        out = simulate_trial(body, K, w, FS)
        q1, q2 = out["q1"][skip:], out["q2"][skip:]
        stats.append([np.mean(q1 * q1), np.mean(q2 * q2), np.mean(q1 * q2)])  # E[q] = 0 is known
    stats = np.array(stats)
    mean = stats.mean(axis=0)
    se = stats.std(axis=0, ddof=1) / math.sqrt(n_tr)
    expected = np.array([P[0, 0], P[1, 1], P[0, 1]])
    assert np.all(np.abs(mean - expected) < 4 * se), (mean, expected, se)
    # the check has power: the SE is a few per cent of the variances
    assert np.all(se[:2] < 0.06 * expected[:2])


# ----------------------------------------------------------------------------- failures


def test_divergence_raises_with_label_and_time():
    body = BodyParams()
    w = draw_noise(trial_seed(1, "div", 0), 20000, 0.9, 10.0)
    with pytest.raises(SimulationError) as ei:
        simulate_trial(body, np.zeros((2, 4)), w, FS, label="alpha=0/trial 7")
    msg = str(ei.value)
    assert "alpha=0/trial 7" in msg
    m = re.search(r"t = (\d+\.\d+) s", msg)
    assert m, msg
    t_fail = float(m.group(1))
    # unforced upright DIP is unstable: it must fall well inside 20 s, not at the start
    assert 0.1 < t_fail < 20.0


def test_angle_bound_is_first_exceedance(gains):
    body = BodyParams()
    w = draw_noise(trial_seed(1, "bound", 0), 5000, 0.9, 10.0)
    out = simulate_trial(body, gains, w, FS)
    bound = 0.5 * max(np.abs(out["q1"]).max(), np.abs(out["q2"]).max())
    k = int(np.flatnonzero((np.abs(out["q1"]) > bound) | (np.abs(out["q2"]) > bound))[0])
    with pytest.raises(SimulationError, match=rf"t = {k * DT:.3f} s \(sample {k}\)"):
        simulate_trial(body, gains, w, FS, angle_bound=bound, label="bounded")


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_noise_is_caught(gains, bad):
    body = BodyParams()
    w = np.zeros((1000, 2))
    w[100, 1] = bad
    # w_100 makes ddq_100 non-finite, so x_101 is the first bad state: t = 0.101 s
    with pytest.raises(SimulationError, match=r"nan-test.*t = 0\.101 s"):
        simulate_trial(body, gains, w, FS, label="nan-test")
    xs, _, _, fail = step_loop_python(body.kernel_constants(), gains, w, DT, math.pi / 2)
    assert fail == 101


# ----------------------------------------------------------------------------- single pendulum


def test_simulate_single_appendix1_outputs():
    sip = single_from_body(BodyParams())
    K = design_single(sip, 1e6).K
    w = np.random.default_rng(3).normal(0, 10.0, size=(8000, 1))
    out = simulate_single(sip, K, w, FS)
    q, dq, tau = out["q"], out["dq"], out["tau"]
    m, c, g, jp = sip.m, sip.c, sip.g, sip.j_pivot
    assert q[0] == 0.0 and dq[0] == 0.0
    np.testing.assert_allclose(tau, -(K[0, 0] * q + K[0, 1] * dq) + w[:, 0], rtol=1e-12, atol=1e-12)
    # semi-implicit Euler on eq. (11): j' q'' - m g c sin q = tau
    dd = (tau + m * g * c * np.sin(q)) / jp
    np.testing.assert_allclose(dq[1:], dq[:-1] + DT * dd[:-1], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(q[1:], q[:-1] + DT * dq[1:], rtol=1e-12, atol=1e-16)
    # F = m r''_CoM with the CoM at (-c sin q, c cos q): second differences of position
    rx, rz = -c * np.sin(q), c * np.cos(q)
    ax = (rx[2:] - 2 * rx[1:-1] + rx[:-2]) / DT**2
    az = (rz[2:] - 2 * rz[1:-1] + rz[:-2]) / DT**2
    sx = np.std(out["fx"])
    assert sx > 0.1
    assert np.max(np.abs(m * ax - out["fx"][1:-1])) < 1e-3 * sx
    assert np.max(np.abs(m * (az + g) - out["fz"][1:-1])) < 1e-3 * sx
    np.testing.assert_allclose(out["cop"], tau / out["fz"], rtol=1e-12)
    np.testing.assert_allclose(out["theta_f"], -out["fx"] / out["fz"], rtol=1e-12)
    np.testing.assert_allclose(out["com_z"], rz, rtol=1e-14)
    # Appendix 1 linearisation: theta_F ~ (c/g) q'', CoP ~ tau / (m g)
    np.testing.assert_allclose(out["theta_f"], c / g * dd, atol=1e-3 * np.std(out["theta_f"]))
    np.testing.assert_allclose(out["cop"], tau / (m * g), atol=1e-3 * np.std(out["cop"]))


def test_simulate_single_divergence():
    sip = single_from_body(BodyParams())
    w = np.random.default_rng(4).normal(0, 10.0, size=(20000, 1))
    with pytest.raises(SimulationError, match=r"sip-x.*t = \d+\.\d+ s"):
        simulate_single(sip, np.zeros((1, 2)), w, FS, label="sip-x")
