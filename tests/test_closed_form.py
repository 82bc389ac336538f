"""Tests of dipbalance.core.closed_form: the transfer matrix against python-control,
Appendix 4's ellipse formula, Appendix 1's closed form, and Monte Carlo
comparisons of the time-domain estimator with the frequency-domain prediction."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from conftest import TABLE1
from scipy import stats
from scipy.signal import butter, sosfreqz

from dipbalance.core.closed_form import (
    band_weights,
    closed_loop,
    co_spectrum,
    frequency_response,
    ip_band_weighted,
    ip_closed_form,
    ip_from_components,
    ip_single_closed_form,
    noise_components,
    noise_covariance,
)
from dipbalance.core.ip import IPSettings, band_centers, estimate_ip
from dipbalance.core.lqr import design, design_single
from dipbalance.core.model import BodyParams, linearize, output_matrices, single_from_body
from dipbalance.core.noise import motor_noise, trial_rng
from dipbalance.core.simulate import simulate_single, simulate_trial

FS = 1000.0
F_TEST = np.array([0.3, 0.5, 1.1, 1.7, 2.5, 3.9, 5.3, 7.9, 12.0])


@pytest.fixture(scope="module", params=[(1e6, 0.3), (1e-4, 0.3), (1e6, 2.0)], ids=lambda p: f"a{p[0]:g}-b{p[1]:g}")
def plant(request):
    alpha, beta = request.param
    body = BodyParams()
    return body, design(body, alpha, beta).K


def _ss_by_hand(body, K):
    # eq. (12) assembled here from linearize/output_matrices (validated in test_model)
    A, B = linearize(body)
    C, D = output_matrices(body)
    return A - B @ K, B, C - D @ K, D


def _H_control(body, K, f):
    sys = control.ss(*_ss_by_hand(body, K))
    return np.array([np.asarray(sys(2j * np.pi * fi)) for fi in f])


def _H_by_hand(body, K, f):
    # C (sI - A)^-1 B + D, vectorised; agrees with python-control (test below)
    Acl, B, Ccl, D = _ss_by_hand(body, K)
    s = 2j * np.pi * np.asarray(f)
    return Ccl @ np.linalg.solve(s[:, None, None] * np.eye(4) - Acl, np.broadcast_to(B, (len(s), 4, 2))) + D


def test_closed_loop_matrices(plant):
    body, K = plant
    for got, ref in zip(closed_loop(body, K), _ss_by_hand(body, K)):
        np.testing.assert_allclose(got, ref, rtol=1e-14, atol=1e-14)


def test_frequency_response_matches_python_control(plant):
    body, K = plant
    H = frequency_response(body, K, F_TEST)
    assert H.shape == (len(F_TEST), 2, 2)
    np.testing.assert_allclose(H, _H_control(body, K, F_TEST), rtol=1e-9, atol=1e-12)
    # and C (sI - A)^-1 B + D with an explicit inverse
    Acl, B, Ccl, D = _ss_by_hand(body, K)
    for k, f in enumerate(F_TEST):
        Hk = Ccl @ np.linalg.inv(2j * np.pi * f * np.eye(4) - Acl) @ B + D
        np.testing.assert_allclose(H[k], Hk, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(_H_by_hand(body, K, F_TEST), _H_control(body, K, F_TEST), rtol=1e-9, atol=1e-12)


def test_high_frequency_limit_is_feedthrough(plant):
    body, K = plant
    _, _, _, D = _ss_by_hand(body, K)
    # the strictly proper part decays like 1/s: ~1e-10 at 1e9 Hz
    np.testing.assert_allclose(frequency_response(body, K, 1e9)[0], D, rtol=1e-6, atol=1e-8)


def _ellipse_ip(h_theta, h_cop):
    """Appendix 4: y1 = nu1 sin(W t + phi1), y2 = nu2 sin(W t + phi2); quadratic form in
    (y2, y1) = (CoP, theta_F) m g coordinates; minor-eigenvalue eigenvector = major axis;
    IP = v_CoP / v_theta."""
    nu1, phi1 = abs(h_theta), np.angle(h_theta)
    nu2, phi2 = abs(h_cop), np.angle(h_cop)
    cph = np.cos(phi1 - phi2)
    Qf = np.array([[1 / nu2**2, -cph / (nu1 * nu2)], [-cph / (nu1 * nu2), 1 / nu1**2]])
    ev, V = np.linalg.eigh(Qf)
    v = V[:, np.argmin(ev)]
    return v[0] / v[1]


@pytest.mark.parametrize("sigma_r,col", [(np.inf, 0), (0.0, 1)])
def test_single_noise_limits_match_appendix4_ellipse(plant, sigma_r, col):
    body, K = plant
    f = np.linspace(0.3, 8.0, 40)
    H = _H_control(body, K, f)
    expected = np.array([_ellipse_ip(H[k, 0, col], H[k, 1, col]) for k in range(len(f))])
    np.testing.assert_allclose(ip_closed_form(body, K, f, sigma_r), expected, rtol=1e-8)


@pytest.mark.parametrize("sigma_r", [0.5, 0.9, 2.0])
def test_general_sigma_r_is_the_noise_weighted_co_spectrum(plant, sigma_r):
    """For independent noises the output co-spectrum is sigma1^2 Re(h1 h1^*) + sigma2^2 Re(h2 h2^*)
    (h_i the columns of H); the IP is the principal-axis ratio of that matrix."""
    body, K = plant
    f = np.linspace(0.3, 8.0, 25)
    H = _H_control(body, K, f)
    got = ip_closed_form(body, K, f, sigma_r)
    for k in range(len(f)):
        h1, h2 = H[k, :, 0], H[k, :, 1]
        S = (sigma_r**2 * np.outer(h1, h1.conj()) + np.outer(h2, h2.conj())).real  # (y1, y2) order
        Scop_theta = np.array([[S[1, 1], S[0, 1]], [S[0, 1], S[0, 0]]])
        ev, V = np.linalg.eigh(Scop_theta)
        v = V[:, np.argmax(ev)]
        assert got[k] == pytest.approx(v[0] / v[1], rel=1e-8)
    # limits: sigma_r -> inf gives ankle noise only, sigma_r -> 0 hip noise only
    np.testing.assert_allclose(ip_closed_form(body, K, f, 1e6), ip_closed_form(body, K, f, np.inf), rtol=1e-6)
    np.testing.assert_allclose(ip_closed_form(body, K, f, 1e-6), ip_closed_form(body, K, f, 0.0), rtol=1e-6)


def test_noise_covariance():
    np.testing.assert_array_equal(noise_covariance(0.9), np.diag([0.81, 1.0]))
    np.testing.assert_array_equal(noise_covariance(np.inf), np.diag([1.0, 0.0]))
    np.testing.assert_array_equal(noise_covariance(0.0), np.diag([0.0, 1.0]))


def test_co_spectrum_is_real_part_of_cross_spectrum(plant):
    body, K = plant
    H = _H_control(body, K, F_TEST)
    Sw = np.diag([0.81, 1.0])
    ref = np.einsum("fij,jk,flk->fil", H, Sw, H.conj()).real
    np.testing.assert_allclose(co_spectrum(body, K, F_TEST, 0.9), ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_ip_band_weighted_matches_independent_integration():
    body = BodyParams()
    K = design(body, 1e6, 0.3).K
    s = IPSettings()
    got = ip_band_weighted(body, K, 0.9, FS, s)
    assert got.shape == (38,)
    for b in [0, 3, 10, 25, 37]:
        fc = s.centers()[b]
        f = np.linspace(max(1e-3, fc - 2.5), fc + 2.5, 4001)
        _, h = sosfreqz(butter(2, [fc - 0.1, fc + 0.1], "bandpass", fs=FS, output="sos"), worN=f, fs=FS)
        H = _H_by_hand(body, K, f)
        S = np.einsum("fij,jk,flk->fil", H, np.diag([0.81, 1.0]), H.conj()).real
        Sb = np.trapezoid(np.abs(h)[:, None, None] ** 4 * S, f, axis=0)
        ev, V = np.linalg.eigh(np.array([[Sb[1, 1], Sb[0, 1]], [Sb[0, 1], Sb[0, 0]]]))
        v = V[:, np.argmax(ev)]
        assert got[b] == pytest.approx(v[0] / v[1], rel=2e-3)


def test_band_weights_and_components():
    """The weights are |H_bp|^4 of each band's Butterworth on its own grid (zero elsewhere);
    the components A, B are the weighted sums of Re[h_j h_j^*] of the two noise columns, so
    that sigma_r^2 A + B is the band co-spectrum of diag(sigma_r^2, 1) noise."""
    body = BodyParams()
    K = design(body, 1e6, 0.3).K
    s = IPSettings(f_min=0.9, f_max=2.1, f_step=0.6)
    w = band_weights(FS, s, df=0.002, f_span=1.0)
    np.testing.assert_array_equal(w.centers, [0.9, 1.5, 2.1])
    assert w.W.shape == (3, len(w.f))
    for b, fc in enumerate(w.centers):
        f = np.arange(max(0.002, fc - 1.0), fc + 1.0, 0.002)
        on = np.isin(np.rint(w.f / 0.002), np.rint(f / 0.002))
        assert on.sum() == len(f)
        _, h = sosfreqz(butter(2, [fc - 0.1, fc + 0.1], "bandpass", fs=FS, output="sos"), worN=w.f[on], fs=FS)
        # (the union grid is k * df, the band grid arange(...): frequencies agree to ~1e-16)
        np.testing.assert_allclose(w.W[b, on], np.abs(h) ** 4, rtol=1e-9)
        assert not np.any(w.W[b, ~on])
    A, B = noise_components(body, K, w)
    H = _H_control(body, K, w.f)
    for b in range(3):
        for j, X in ((0, A), (1, B)):
            h = H[:, :, j]
            ref = np.einsum("f,fa,fb->ab", w.W[b], h, h.conj()).real
            np.testing.assert_allclose(X[b], ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    S = 0.81 * A + B  # (y1, y2) = (theta_F, CoP) x m g; principal axis in (CoP, theta_F) coordinates
    v = np.array(
        [np.linalg.eigh(np.array([[S[b, 1, 1], S[b, 0, 1]], [S[b, 0, 1], S[b, 0, 0]]]))[1][:, 1] for b in range(3)]
    )
    expected = v[:, 0] / v[:, 1]
    np.testing.assert_allclose(ip_from_components(A, B, [0.9])[0], expected, rtol=1e-9)
    np.testing.assert_allclose(
        ip_band_weighted(body, K, 0.9, FS, s, weights=band_weights(FS, s, df=0.002, f_span=1.0)), expected, rtol=1e-9
    )
    np.testing.assert_allclose(ip_band_weighted(body, K, 0.9, FS, s, weights=w), expected, rtol=1e-9)
    # sigma_r = inf: ankle noise only, S = A
    np.testing.assert_allclose(
        ip_from_components(A, B, [np.inf])[0], ip_from_components(A, 0 * B, [1.0])[0], rtol=1e-12
    )


# ----------------------------------------------------------------------------- Appendix 1


def test_ip_single_closed_form():
    sip = single_from_body(BodyParams())
    m = TABLE1["m1"] + TABLE1["m2"]
    c = (TABLE1["m1"] * TABLE1["c1"] + TABLE1["m2"] * (TABLE1["l1"] + TABLE1["c2"])) / m
    jp = (
        TABLE1["j1"]
        + TABLE1["m1"] * TABLE1["c1"] ** 2
        + TABLE1["j2"]
        + TABLE1["m2"] * (TABLE1["l1"] + TABLE1["c2"]) ** 2
    )
    f = np.array([0.5, 1.0, 2.3, 7.9, 30.0])
    W = 2 * np.pi * f
    np.testing.assert_allclose(ip_single_closed_form(sip, f), (jp * W**2 + m * 9.81 * c) / (m * c * W**2), rtol=1e-12)
    # |COP(iW)| / |Theta_F(iW)| with Theta_F = (c/g) s^2 Q, COP = (j'/(m g) s^2 - c) Q
    s = 1j * W
    ratio = np.abs(jp / (m * 9.81) * s**2 - c) / np.abs(c / 9.81 * s**2)
    np.testing.assert_allclose(ip_single_closed_form(sip, f), ratio, rtol=1e-12)
    hf = ip_single_closed_form(sip, 1e5)
    assert hf == pytest.approx(sip.c + sip.j / (sip.m * sip.c), rel=1e-9)
    assert np.all(np.diff(ip_single_closed_form(sip, np.linspace(0.3, 10, 50))) < 0)
    assert np.all(ip_single_closed_form(sip, np.linspace(0.3, 100, 50)) > sip.c)


# ----------------------------------------------------------------------------- Monte Carlo (DIP)

MC_SETS = {"alpha1e6": 1e6, "alpha1e-4": 1e-4}
MC_TRIALS, MC_T, MC_SIGMA2, MC_SR, MC_BETA = 40, 50.0, 10.0, 0.9, 0.3
HANN_LOW = IPSettings(f_min=0.5, f_max=1.9, window="hann")  # bands 0.5 ... 1.9 Hz


@pytest.fixture(scope="module")
def dip_monte_carlo():
    body = BodyParams()
    n = int(MC_T * FS)
    out = {}
    for name, alpha in MC_SETS.items():
        K = design(body, alpha, MC_BETA).K
        cop = np.empty((MC_TRIALS, n))
        theta = np.empty((MC_TRIALS, n))
        for t in range(MC_TRIALS):
            w = motor_noise(trial_rng(2021, f"mc-{name}-beta0.3-sr0.9", t), n, MC_SR, MC_SIGMA2)
            r = simulate_trial(body, K, w, FS, label=f"{name}/{t}")
            cop[t], theta[t] = r["cop"], r["theta_f"]
        out[name] = {
            "ip": estimate_ip(cop, theta, FS),  # paper settings: Hamming window
            "ip_hann": estimate_ip(cop, theta, FS, HANN_LOW),
            "theory": ip_band_weighted(body, K, MC_SR, FS),
            "theory_hann": ip_band_weighted(body, K, MC_SR, FS, HANN_LOW),
        }
    return out


@pytest.mark.parametrize("name", list(MC_SETS))
def test_monte_carlo_ip_matches_band_weighted_closed_form(dip_monte_carlo, name):
    d = dip_monte_carlo[name]
    ip, theory = d["ip"], d["theory"]
    centers = band_centers()
    assert ip.shape == (MC_TRIALS, 38) and np.all(np.isfinite(ip))
    mean = ip.mean(axis=0)
    se = ip.std(axis=0, ddof=1) / math.sqrt(MC_TRIALS)
    z = (mean - theory) / se
    hi = centers >= 1.1 - 1e-9
    print(
        f"\n[{name}] z = (mean - theory)/SE at bands >= 1.1 Hz: "
        + " ".join(f"{c:.1f}:{v:+.1f}" for c, v in zip(centers[hi], z[hi]))
    )
    bad = [(float(c), float(v)) for c, v in zip(centers[hi], z[hi]) if abs(v) >= 4]
    assert not bad, f"{name}: bands where |mean - theory| >= 4 SE: {bad}"
    # the test has power: the SE is a few per cent of the IP (CV of one trial ~ 40 %)
    assert np.all(se[hi] < 0.08 * theory[hi])


@pytest.mark.parametrize("name", list(MC_SETS))
def test_monte_carlo_low_frequency_bias(dip_monte_carlo, name):
    d = dip_monte_carlo[name]
    centers = band_centers()
    lo = centers < 1.1 - 1e-9
    mean = d["ip"].mean(axis=0)
    se = d["ip"].std(axis=0, ddof=1) / math.sqrt(MC_TRIALS)
    bias = mean[lo] - d["theory"][lo]
    print(f"\n[{name}] low-frequency bias of the per-trial estimator (Hamming), mean - theory (m):")
    for c, b, s, th in zip(centers[lo], bias, se[lo], d["theory"][lo]):
        print(f"  {c:.1f} Hz: {b:+.4f} m ({100 * b / th:+.1f} %, {b / s:+.1f} SE)")
    assert np.all(np.isfinite(bias))


@pytest.mark.parametrize("name", list(MC_SETS))
def test_monte_carlo_hann_window_agrees_at_low_frequency(dip_monte_carlo, name):
    """With a window that reaches zero at the record's ends (Hann), the estimator
    agrees with the closed form also in the bands below 1.1 Hz: the
    low-frequency shortfall under Hamming comes from its 8 % pedestal (the edges of
    the record still carry the large low-frequency CoP sway into the band-pass)."""
    d = dip_monte_carlo[name]
    ip = d["ip_hann"]
    mean = ip.mean(axis=0)
    se = ip.std(axis=0, ddof=1) / math.sqrt(MC_TRIALS)
    z = (mean - d["theory_hann"]) / se
    print(f"\n[{name}] Hann z (0.5-1.9 Hz): " + " ".join(f"{v:+.1f}" for v in z))
    assert np.all(np.abs(z) < 4), z


# ----------------------------------------------------------------------------- Monte Carlo (App. 1)

SIP_TRIALS = 8


@pytest.mark.parametrize("alpha", [1e6, 1e-4])
def test_single_pendulum_monte_carlo(alpha):
    sip = single_from_body(BodyParams())
    K = design_single(sip, alpha).K
    n = int(50 * FS)
    cop = np.empty((SIP_TRIALS, n))
    theta = np.empty((SIP_TRIALS, n))
    for t in range(SIP_TRIALS):
        w = motor_noise(trial_rng(2021, f"sip-alpha{alpha:g}", t), n, 1.0, 10.0)[:, 1:]  # sigma = 10 N m
        r = simulate_single(sip, K, w, FS)
        cop[t], theta[t] = r["cop"], r["theta_f"]
    ip = estimate_ip(cop, theta, FS)
    centers = band_centers()
    mean = ip.mean(axis=0)
    assert np.all(mean > sip.c), "App. 1: the SIP's IP is above its CoM at every frequency"
    assert np.all(ip > sip.c)
    hi = centers >= 2.0
    se = ip.std(axis=0, ddof=1)[hi] / math.sqrt(SIP_TRIALS)
    theory = ip_single_closed_form(sip, centers[hi])
    # (mean - theory)/SE is t-distributed with 7 dof; Bonferroni over the bands at 1e-3
    tol = stats.t.ppf(1 - 1e-3 / (2 * hi.sum()), SIP_TRIALS - 1)
    z = (mean[hi] - theory) / se
    assert np.all(np.abs(z) < tol), (tol, np.round(z, 2))
    # the tolerance is tight in absolute terms: within 1 % of the closed form, against the 15 %
    # between c and c + j/(mc) that App. 1 is about (with 8 trials the SE of one band can be a few
    # times its neighbours'; 2.0 Hz at alpha 1e-4 reaches 0.503 %)
    assert np.all(tol * se < 1e-2 * theory)
