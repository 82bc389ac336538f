"""The simulated loop's delay margin (semi-implicit Euler, whole-sample delay) against the compiled step
loop itself, a brute-force spectral-radius scan and the continuous margin it converges to as dt -> 0."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import stats

from dipbalance.core.closed_form import band_weights, frequency_response, ip_band_weighted, ip_band_weighted_discrete
from dipbalance.core.delay import Feedback
from dipbalance.core.ip import IPSettings, band_covariances, estimate_ip, principal_slope_ip
from dipbalance.core.lqr import design
from dipbalance.core.model import body_from_config
from dipbalance.core.noise import motor_noise, trial_rng
from dipbalance.core.simulate import simulate_trial, step_loop
from dipbalance.core.stability import (
    delay_margin,
    discrete_delay_margin,
    discrete_frequency_response,
    discrete_loop,
    discrete_radius,
)


@pytest.fixture(scope="module")
def loop():

    cfg = yaml.safe_load((Path(__file__).parents[1] / "config" / "config.yaml").read_text())
    body = body_from_config("table1", cfg["body_models"]["table1"])
    return body, design(body, 1e6, 0.3).K


def test_discrete_loop_is_the_compiled_step_loop_linearised(loop):
    """A tiny impulse through the compiled loop (nonlinear, delay 7 samples) follows x_{k+1} = Phi x_k + Gamma u_k."""
    body, K = loop
    dt, d, n = 1e-3, 7, 400
    w = np.zeros((n, 2))
    w[0] = [1e-6, -2e-6]
    x, _, tau, fail = step_loop(body.kernel_constants(), K, w, dt, 1.0, d)
    assert fail == -1
    Phi, Gamma = discrete_loop(body, dt)
    y = np.zeros((n, 4))
    for k in range(n - 1):
        u = -K @ y[k - d] if k >= d else np.zeros(2)
        y[k + 1] = Phi @ y[k] + Gamma @ (u + w[k])
    scale = np.abs(y).max()
    np.testing.assert_allclose(x, y, rtol=0, atol=1e-6 * scale)  # nonlinear terms ~ (1e-6)^2


def test_whole_sample_margin_matches_a_brute_force_scan(loop):
    body, K = loop
    fs = 200.0
    m = discrete_delay_margin(body, K, fs)
    Phi, Gamma = discrete_loop(body, 1 / fs)
    radius = [discrete_radius(Phi, Gamma, K, d) for d in range(m.stable + 4)]
    assert all(r < 1 for r in radius[: m.stable + 1]) and radius[m.stable + 1] >= 1
    assert m.stable < m.samples <= m.stable + 1


def test_discrete_margin_converges_to_the_continuous_one(loop):
    """The semi-implicit Euler loop's margin differs from the continuous margin by O(dt)."""
    body, K = loop
    tau = delay_margin(body, K).delay
    err = {fs: discrete_delay_margin(body, K, fs).delay - tau for fs in (250.0, 1000.0)}
    assert abs(err[1000.0]) < 1e-3  # 74.17 ms against 74.70 ms at 1 kHz
    assert abs(err[1000.0]) < abs(err[250.0]) / 2


# ----------------------------------------------------------------------------- z-domain closed form
def test_discrete_response_tends_to_the_continuous_one_at_first_order(loop):
    """The step's response at 0.5-8 Hz with a 50-ms delay approaches the continuous response with the exact
    delay as dt -> 0, its error halving with dt (semi-implicit Euler is first order)."""
    body, K = loop
    f = np.linspace(0.5, 8.0, 16)
    want = frequency_response(body, K, f, 0.05)
    err = [np.abs(discrete_frequency_response(body, K, f, fs, int(0.05 * fs)) - want).max() for fs in (1e3, 2e3, 4e3)]
    assert err[0] < 0.05 * np.abs(want).max()
    assert err[1] / err[0] == pytest.approx(0.5, abs=0.05) and err[2] / err[1] == pytest.approx(0.5, abs=0.05)


MC_N, MC_T, MC_D = 40, 50.0, 75  # authors_code at 75 samples: 2.5 samples inside its discrete margin


@pytest.fixture(scope="module")
def near_margin():
    """40 trials of 50 s of the authors_code best-fit set with a 75-sample delay (fixed seeds), the per-trial
    filter-method IP per band, and the two closed forms."""
    cfg = yaml.safe_load((Path(__file__).parents[1] / "config" / "config.yaml").read_text())
    body = body_from_config("authors_code", cfg["body_models"]["authors_code"])
    K = design(body, 1e6, 0.3).K
    fs, n, ips = 1000.0, int(MC_T * 1000), IPSettings()
    cop, th = np.empty((MC_N, n)), np.empty((MC_N, n))
    for t in range(MC_N):
        r = simulate_trial(body, K, motor_noise(trial_rng(7, "discrete-delay-mc", t), n, 0.9, 10.0), fs, delay=MC_D)
        cop[t], th[t] = r["cop"], r["theta_f"]
    cov = np.stack(band_covariances(cop, th, fs, ips))  # (c_cc, c_tt, c_ct), each (trials, bands)
    ip = principal_slope_ip(*cov)
    assert np.array_equal(ip, estimate_ip(cop, th, fs, ips))
    w = band_weights(fs, ips)
    cont = ip_band_weighted(body, K, 0.9, fs, ips, weights=w, feedback=Feedback(MC_D / fs, sigma2=10.0, fs=fs))
    disc = ip_band_weighted_discrete(body, K, 0.9, fs, w, MC_D)
    return ips.centers(), ip, cont, disc, cov


def test_monte_carlo_near_the_margin_follows_the_discrete_closed_form(near_margin):
    """Near the delay margin the loop has a lightly damped mode (~2.2 Hz) where the per-band SE is smallest, and
    there the discretised loop differs from the continuous one by several SE: the Monte Carlo mean follows the
    z-domain closed form (every band from 1.1 Hz within 4 SE; chi-square over the 35 bands not rejected at 1e-3)
    and not the continuous one (chi-square rejected at 1e-3; at the resonance band > 3 SE)."""
    c, ip, cont, disc, _ = near_margin
    hi = c >= 1.1 - 1e-9
    m, se = ip.mean(axis=0), ip.std(axis=0, ddof=1) / np.sqrt(len(ip))
    z_d, z_c = ((m - disc) / se)[hi], ((m - cont) / se)[hi]
    print(f"\nmax |z| discrete {np.abs(z_d).max():.2f}, continuous {np.abs(z_c).max():.2f}")
    assert np.abs(z_d).max() < 4
    assert stats.chi2.sf(np.sum(z_d**2), hi.sum()) > 1e-3
    assert stats.chi2.sf(np.sum(z_c**2), hi.sum()) < 1e-3
    k = int(np.argmin(se[hi]))  # the resonance band: the sharpest peak gives the smallest spread
    assert 2.0 < c[hi][k] < 2.6 and abs(z_c[k]) > 3 and abs(z_d[k]) < 2


def _jackknife_se(values: np.ndarray) -> float:
    n = len(values)
    return float(np.sqrt((n - 1) / n * np.sum((values - values.mean()) ** 2)))


def test_the_asymptote_offset_near_the_margin_is_the_per_trial_estimators_bias(near_margin):
    """The 3-8 Hz asymptote near the margin: the IP of the trial-averaged band covariances (the estimator's
    large-sample limit) is within 3 jackknife SE of the z-domain closed form, while the mean of the per-trial IPs
    (what the pipeline reports) lies above it by more than 2 SE of the difference (a ratio estimator's bias)."""
    c, _, _, disc, cov = near_margin
    hw = (c > 3.0 + 1e-9) & (c < 8.0 - 1e-9)

    def pooled(C):
        return principal_slope_ip(*C.mean(axis=1))[hw].mean()

    def per_trial(C):
        return principal_slope_ip(*C)[:, hw].mean()

    loo = np.array([[f(np.delete(cov, i, axis=1)) for f in (pooled, per_trial)] for i in range(cov.shape[1])])
    p, t = pooled(cov), per_trial(cov)
    assert abs(p - disc[hw].mean()) < 3 * _jackknife_se(loo[:, 0])
    assert t - p > 2 * _jackknife_se(loo[:, 1] - loo[:, 0])
