"""Tests of dipbalance.core.definitions: each of the six IP definitions and its goodness of fit against the
closed form of synthetic records with a known IP and a known coherence.

theta_F is white noise (SD ``S_T``), the CoP is ``h theta_F(t - d) + n`` with ``n`` independent white noise (SD
``S_N``, ``rho = S_N^2 / S_T^2``). Every stage before the definition (detrend, window, Welch segments, band-pass,
trim) is one linear operator applied to each signal, so the expected cross-spectral matrix (and the expected band
scatter matrix) is ``k [[1, h c], [h c*, h^2 + rho]]`` with one factor ``k`` for all entries and
``c = kappa e^{-i w d}``, ``kappa = sum_t w_t w_{t-d} / sum_t w_t^2`` for the Welch segment window ``w``. So, per
frequency: ``cpsd_gain`` -> ``h kappa`` with coherence ``h^2 kappa^2 / (h^2 + rho)``; ``cpsd_sdratio`` ->
``sqrt(h^2 + rho)``; ``cpsd_geom`` -> ``h kappa cos(w d)`` with ``r^2 = h^2 kappa^2 cos^2(w d) / (h^2 + rho)``;
``cpsd_pca`` -> the principal axis of the real part, ``(lambda_1 - 1) / (h kappa cos)`` with variance accounted
for ``lambda_1 / (1 + h^2 + rho)`` (the 2x2 eigenvalues written out); the band-pass ones the same with ``d = 0``.
The pooled estimates over many records are compared with these within a Bonferroni-corrected number of
jackknife standard errors (leave one record out); the per-record band regression, which is unbiased, with the
SE of its mean. Then the masking of a low goodness of fit against a coherence that falls with frequency.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from scipy.signal import get_window

from dipbalance.core import definitions as defs
from dipbalance.core.bands import SpectralSettings
from dipbalance.core.ip import IPSettings, band_covariances, estimate_ip
from dipbalance.core.recordings import RecordingSettings, bandpass_covariances, record_ip
from dipbalance.core.spectral import cross_spectra

FS = 100.0
S_T, S_N, H = 0.01, 0.003, 0.9  # rad, m, m
RHO = (S_N / S_T) ** 2
FAMILY_ALPHA = 0.001  # chance that a correct implementation fails one of a test's comparisons


def _records(seed: int, n_records: int, n: int, delay: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    theta = S_T * rng.standard_normal((n_records, n + delay))
    cop = H * theta[:, :n] + S_N * rng.standard_normal((n_records, n))  # CoP(t) = h theta(t - d) + n(t)
    return theta[:, delay:], cop


def _principal(a, b, c):
    """Slope v_1 / v_0 and variance accounted for of the principal eigenvector of [[a, b], [b, c]], from the
    eigenvalue lambda_1 = (a + c + sqrt((a - c)^2 + 4 b^2)) / 2 and the eigenvector (b, lambda_1 - a)."""
    lam = (a + c + np.sqrt((a - c) ** 2 + 4 * b**2)) / 2
    return (lam - a) / b, lam / (a + c)


def _truth(definition: str, f, delay: int = 0, kappa=1.0) -> tuple[np.ndarray, np.ndarray]:
    wd = 2 * np.pi * np.asarray(f) * delay / FS
    hc = H * kappa * np.cos(wd)
    p22 = H**2 + RHO
    ones = np.ones(np.shape(f))
    if definition == "cpsd_gain":
        return H * kappa * ones, (H * kappa) ** 2 / p22 * ones
    if definition == "cpsd_sdratio":
        return np.sqrt(p22) * ones, np.full(np.shape(f), np.nan)
    if definition.endswith("_geom"):
        return hc, hc**2 / p22
    return _principal(ones, hc, p22 * ones)


def _jackknife(definition: str, M: np.ndarray):
    """Pooled estimate of ``M`` (records first) and its leave-one-record-out jackknife SE, for IP and fit."""
    n = len(M)
    est = defs.estimate(definition, M).pooled
    loo = [defs.estimate(definition, np.delete(M, i, axis=0)).pooled for i in range(n)]
    se = {}
    for k in ("ip", "gof"):
        v = np.array([getattr(x, k) for x in loo])
        se[k] = np.sqrt((n - 1) / n * np.sum((v - v.mean(axis=0)) ** 2, axis=0))
    return est, se


def _check(definition, M, f, delay, kappa, n_comparisons):
    z_crit = stats.norm.isf(FAMILY_ALPHA / (2 * n_comparisons))
    est, se = _jackknife(definition, M)
    want_ip, want_gof = _truth(definition, f, delay, kappa)
    assert np.all(se["ip"] < 0.05 * H)  # the check has power: SE < 5 % of h everywhere
    z = (est.ip - want_ip) / se["ip"]
    assert np.all(np.abs(z) < z_crit), (definition, np.max(np.abs(z)), z_crit)
    if definition == "cpsd_sdratio":
        assert np.isnan(est.gof).all()
        return
    zg = (est.gof - want_gof) / se["gof"]
    assert np.all(np.abs(zg) < z_crit), (definition, "gof", np.max(np.abs(zg)), z_crit)


@pytest.fixture(scope="module")
def spectra():
    """100 records of 60 s at 100 Hz, CoP lagging theta_F by 3 samples (30 ms), and their Welch cross-spectra."""
    delay = 3
    theta, cop = _records(11, 100, 6000, delay)
    ss = SpectralSettings()
    f, G = cross_spectra(theta, cop, FS, ss)
    w = get_window("hann", ss.segment()[0])
    kappa = float(w[delay:] @ w[:-delay] / (w @ w))
    return f, G, delay, kappa


@pytest.mark.parametrize("definition", defs.CROSS_SPECTRAL)
def test_cross_spectral_definitions_against_closed_form(spectra, definition):
    """Every bin 0.49-7.91 Hz: the pooled IP and goodness of fit within the corrected jackknife bound."""
    f, G, delay, kappa = spectra
    _check(definition, G, f, delay, kappa, n_comparisons=2 * len(f))


def test_gain_and_geom_differ_by_the_phase(spectra):
    """With a lag the gain keeps |G_thetaP| and the geometric definition its real part: their ratio is
    cos(2 pi f d), far from 1 at the top bins; the coherence is one for all bins."""
    f, G, delay, _ = spectra
    gain, geom = defs.cpsd_gain(G).pooled, defs.cpsd_geom(G).pooled
    np.testing.assert_allclose(geom.ip / gain.ip, np.cos(2 * np.pi * f * delay / FS), atol=0.02)
    assert np.ptp(gain.gof) < 0.02 and np.ptp(geom.gof) > 0.5


@pytest.fixture(scope="module")
def bands():
    """100 records of 60 s without lag, and the band scatter matrices of the recordings' band-pass filter and
    of the simulation's (core.ip, Hamming window)."""
    theta, cop = _records(12, 100, 6000)
    st = RecordingSettings()
    rec = np.stack([bandpass_covariances(t, c, FS, st) for t, c in zip(theta, cop)])
    ips = IPSettings(f_min=1.0, f_max=6.0, f_step=0.5, bandwidth=0.5)
    c_cc, c_tt, c_ct = band_covariances(cop, theta, FS, ips)
    return st.centers(), rec, defs.as_matrix(c_tt, c_cc, c_ct), (theta, cop, ips)


@pytest.mark.parametrize("definition", defs.BAND_PASS)
def test_band_pass_definitions_against_closed_form(bands, definition):
    f, rec, sim, _ = bands
    for M in (rec, sim):
        _check(definition, M, f, 0, 1.0, n_comparisons=2 * 2 * len(f))


def test_per_record_band_regression_is_unbiased(bands):
    """cov / var of each record (the post-stroke source's estimate): CoP noise independent of theta_F makes it
    unbiased for h; the mean of 100 records within the corrected bound of SE = SD / sqrt(n)."""
    f, rec, _, _ = bands
    per = defs.bpf_geom(rec).records.ip
    assert per.shape == (100, len(f))
    z = (per.mean(axis=0) - H) / (per.std(axis=0, ddof=1) / np.sqrt(len(per)))
    assert np.all(np.abs(z) < stats.norm.isf(FAMILY_ALPHA / (2 * len(f))))


def test_simulations_filter_method_is_bpf_pca_per_trial(bands):
    """core.ip.estimate_ip (eqs. 9-10) is bpf_pca of each trial's band covariance, bit for bit."""
    _, _, sim, (theta, cop, ips) = bands
    np.testing.assert_array_equal(defs.bpf_pca(sim).records.ip, estimate_ip(cop, theta, FS, ips))


def test_band_pooling_is_the_records_concatenated(bands):
    """The pooled band scatter matrix is that of the records' band-passed signals concatenated: for two
    records, the sum of their scatter matrices, whatever their lengths (a 60-s and a 30-s record)."""
    theta, cop = _records(13, 2, 6000)
    st = RecordingSettings()
    short = bandpass_covariances(theta[1, :3000], cop[1, :3000], FS, st)
    both = np.stack([bandpass_covariances(theta[0], cop[0], FS, st), short])
    np.testing.assert_allclose(defs.pool("bpf_geom", both), both[0] + both[1], rtol=1e-14)
    want = defs.ip_fit("bpf_geom", both[0] + both[1])
    np.testing.assert_array_equal(defs.bpf_geom(both).pooled.ip, want.ip)


def test_unit_scale_and_definitions_checked():
    """Every rule is invariant to the matrix's scale; a name outside the six is one error listing them."""
    M = defs.as_matrix([2.0, 1.0], [3.0, 0.5], [1.5, -0.2])
    for d in defs.DEFINITIONS:
        a, b = defs.ip_fit(d, M), defs.ip_fit(d, 7.5 * M)
        np.testing.assert_allclose(b.ip, a.ip, rtol=1e-14)
        np.testing.assert_allclose(b.gof, a.gof, rtol=1e-14)
    with pytest.raises(ValueError, match=r"IP definition: 'tls' is not one of \['cpsd_gain', 'cpsd_sdratio', "):
        defs.ip_fit("tls", M)


def test_masking_follows_the_coherence():
    """CoP = h theta_F + differenced white noise: the coherence h^2 S_T^2 / (h^2 S_T^2 + 4 S_N^2 sin^2(pi f / fs))
    falls through 0.8 near 4 Hz. With min_gof = 0.8 the bins whose closed-form coherence is below 0.8 by more than
    five SDs of the estimate (Var = 2 g (1 - g)^2 / K, Bendat & Piersol, K = N / nperseg segments, fewer than the
    overlapped ones) are masked, those above by as much are not; without a threshold nothing is."""
    rng = np.random.default_rng(21)
    n, s_n = 60000, 2.0 * H * S_T
    theta = S_T * rng.standard_normal(n)
    e = s_n * rng.standard_normal(n + 1)
    cop = H * theta + (e[1:] - e[:-1])
    fvert = np.full(n, 350.0)
    fap = theta * fvert + 3.0  # theta_F = Fap / Fvert once Fx is zero-mean
    st = RecordingSettings(estimator="cpsd_gain", min_gof=0.8)
    r = record_ip(fap, fvert, cop + 0.05, FS, 1.0, st)
    g = (H * S_T) ** 2 / ((H * S_T) ** 2 + 4 * s_n**2 * np.sin(np.pi * r.f / FS) ** 2)
    sd = np.sqrt(2 * g * (1 - g) ** 2 / (n / st.spectral.segment()[0]))
    far = np.abs(g - 0.8) > 5 * sd
    assert (g[far] < 0.8).sum() >= 10 and (g[far] > 0.8).sum() >= 10
    np.testing.assert_array_equal(r.masked[far], g[far] < 0.8)
    np.testing.assert_array_equal(r.masked, r.gof < 0.8)
    assert not record_ip(fap, fvert, cop, FS, 1.0, RecordingSettings(estimator="cpsd_gain")).masked.any()
    np.testing.assert_array_equal(defs.low_fit([0.5, 0.9, np.nan], 0.8), [True, False, False])
    assert not defs.low_fit([0.1], None).any()
