"""Tests of dipbalance.core.ip: bands, filters, the eigenvector slope, the compiled
band filter against scipy.signal.sosfiltfilt, and the estimator on synthetic
signals whose intersection point is known."""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, sosfilt_zi, sosfiltfilt, sosfreqz

from dipbalance.core import _kernel, bands
from dipbalance.core.ip import (
    IPSettings,
    band_centers,
    band_covariances,
    bandpass_sos,
    estimate_ip,
    filtfilt_padlen,
    principal_slope_ip,
    window,
)

FS = 1000.0


def test_band_centers():
    c = band_centers()
    assert len(c) == 38
    assert c[0] == 0.5 and c[-1] == 7.9
    np.testing.assert_allclose(np.diff(c), 0.2, atol=1e-9)
    # exact decimal values (masks compare centres like 1.1, 3.1 exactly)
    for v in (0.5, 1.1, 1.3, 2.5, 3.1, 7.9):
        assert v in set(c.tolist())
    np.testing.assert_array_equal(IPSettings().centers(), c)
    np.testing.assert_array_equal(band_centers(1.0, 2.0, 0.5), [1.0, 1.5, 2.0])
    np.testing.assert_array_equal(bands.band_centers(), c)  # the same function re-exported


def test_settings_from_config_ignores_unrelated_keys():
    # the config's analysis section carries keys the estimator does not use
    analysis = {
        "f_min": 0.7,
        "f_max": 5.1,
        "f_step": 0.4,
        "bandwidth": 0.3,
        "filter_order": 3,
        "window": "hann",
        "com_height": "trial_mean",
        "outlier_sd": 3.0,
        "confidence": 0.9,
    }
    s = IPSettings.from_config(analysis)
    assert s == IPSettings(f_min=0.7, f_max=5.1, f_step=0.4, bandwidth=0.3, filter_order=3, window="hann")
    np.testing.assert_allclose(s.centers(), [0.7, 1.1, 1.5, 1.9, 2.3, 2.7, 3.1, 3.5, 3.9, 4.3, 4.7, 5.1], atol=1e-12)
    # every key is required: the defaults are the schema's alone
    with pytest.raises(KeyError, match="f_min"):
        IPSettings.from_config({"window": "none", "other": 1})


@pytest.mark.parametrize("fc", [0.5, 1.1, 3.3, 7.9])
def test_bandpass_sos_is_scipy_butterworth(fc):
    sos = bandpass_sos(fc, 0.2, 2, FS)
    ref = butter(2, [fc - 0.1, fc + 0.1], "bandpass", fs=FS, output="sos")
    np.testing.assert_allclose(sos, ref, rtol=1e-12, atol=0)
    f = np.arange(fc - 0.3, fc + 0.3, 1e-4)
    _, h = sosfreqz(sos, worN=f, fs=FS)
    g = np.abs(h)
    # Butterworth band-pass: unit peak at the (prewarped) geometric centre sqrt(lo hi),
    # which is within 0.01 Hz of fc for a 0.2-Hz band; -3 dB at the band edges
    f_peak = f[np.argmax(g)]
    assert g.max() == pytest.approx(1.0, abs=1e-6)
    assert f_peak == pytest.approx(math.sqrt((fc - 0.1) * (fc + 0.1)), abs=2e-4)
    assert abs(f_peak - fc) < 0.011
    assert np.abs(sosfreqz(sos, worN=[fc], fs=FS)[1][0]) > 0.99
    _, he = sosfreqz(sos, worN=[fc - 0.1, fc + 0.1], fs=FS)
    np.testing.assert_allclose(np.abs(he), 1 / math.sqrt(2), rtol=1e-3)


def test_window():
    np.testing.assert_allclose(window("hamming", 7), 0.54 - 0.46 * np.cos(2 * np.pi * np.arange(7) / 6), atol=1e-15)
    np.testing.assert_allclose(window("hann", 7), 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(7) / 6), atol=1e-15)
    np.testing.assert_array_equal(window("none", 5), np.ones(5))
    with pytest.raises(ValueError, match="hamming"):
        window("blackman", 5)


def test_principal_slope_matches_eigh(rng):
    for _ in range(200):
        L = rng.standard_normal((2, 2))
        S = L @ L.T + 1e-3 * np.eye(2)
        ev, V = np.linalg.eigh(S)
        v = V[:, np.argmax(ev)]
        expected = v[0] / v[1]
        got = principal_slope_ip(S[0, 0], S[1, 1], S[0, 1])
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-12)
    # elementwise on arrays
    Ls = rng.standard_normal((50, 2, 2))
    Ss = Ls @ np.swapaxes(Ls, 1, 2)
    got = principal_slope_ip(Ss[:, 0, 0], Ss[:, 1, 1], Ss[:, 0, 1])
    ev, V = np.linalg.eigh(Ss)
    v = V[np.arange(50), :, np.argmax(ev, axis=1)]
    np.testing.assert_allclose(got, v[:, 0] / v[:, 1], rtol=1e-9)


def test_principal_slope_simple_cases():
    # perfectly correlated theta = cop / h: covariance [[1, 1/h], [1/h, 1/h^2]]
    for h in (0.3, 1.0, 2.5, -0.8):
        assert principal_slope_ip(1.0, 1 / h**2, 1 / h) == pytest.approx(h, rel=1e-12)


def _broadband(rng, n_tr, n):
    return rng.standard_normal((n_tr, n))


@pytest.mark.parametrize("h", [0.35, 1.0, 2.2])
def test_exact_linear_relation_gives_h_in_every_band(h, rng):
    cop = _broadband(rng, 3, 20000) * 1e-3
    theta = cop / h
    ip = estimate_ip(cop, theta, FS)
    assert ip.shape == (3, 38)
    np.testing.assert_allclose(ip, h, rtol=1e-8)


def test_linear_relation_with_independent_noise(rng):
    """theta = cop / h + e with white e: the band covariance is proportional to
    [[s_c^2, s_c^2 / h], [s_c^2 / h, s_c^2 / h^2 + s_e^2]] (same band-pass for white
    signals), so the expected IP is that matrix's principal-axis ratio."""
    h, s_c, n_tr, n = 0.9, 1e-3, 12, 20000
    s_e = 0.3 * s_c / h
    cop = rng.standard_normal((n_tr, n)) * s_c
    theta = cop / h + rng.standard_normal((n_tr, n)) * s_e
    ip = estimate_ip(cop, theta, FS)
    S = np.array([[s_c**2, s_c**2 / h], [s_c**2 / h, s_c**2 / h**2 + s_e**2]])
    ev, V = np.linalg.eigh(S)
    expected = V[0, 1] / V[1, 1]
    assert abs(expected - h) > 0.02  # the noise moves the population IP measurably
    mean = ip.mean(axis=0)
    se = ip.std(axis=0, ddof=1) / math.sqrt(n_tr)
    assert np.all(np.abs(mean - expected) < 4.5 * se)  # 38 bands: 4.5 SE keeps the family-wise rate < 3e-4


def test_bands_separate_components():
    # CoP at 1.0 Hz (IP 1.8) and 5.0 Hz (IP 0.4); each band sees its own slope
    t = np.arange(int(50 * FS)) / FS
    c1 = 2e-3 * np.sin(2 * np.pi * 1.0 * t + 0.3)
    c5 = 5e-4 * np.sin(2 * np.pi * 5.0 * t - 1.0)
    cop = c1 + c5
    theta = c1 / 1.8 + c5 / 0.4
    ip = estimate_ip(cop, theta, FS)[0]
    c = band_centers()
    assert ip[np.isclose(c, 0.9)][0] == pytest.approx(1.8, rel=1e-3)
    assert ip[np.isclose(c, 1.1)][0] == pytest.approx(1.8, rel=1e-3)
    assert ip[np.isclose(c, 4.9)][0] == pytest.approx(0.4, rel=1e-3)
    assert ip[np.isclose(c, 5.1)][0] == pytest.approx(0.4, rel=1e-3)


def _ellipse_ip(nu1, phi1, nu2, phi2):
    """App. 4: y1 = nu1 sin(W t + phi1) (~ theta_F m g), y2 = nu2 sin(W t + phi2) (~ CoP m g)
    satisfy sin^2(phi) = [y2, y1] Qf [y2, y1]^T with phi = phi1 - phi2; the minor-eigenvalue
    eigenvector of Qf is the major axis in (y2, y1) = (CoP, theta_F) coordinates."""
    ph = phi1 - phi2
    Qf = np.array([[1 / nu2**2, -np.cos(ph) / (nu1 * nu2)], [-np.cos(ph) / (nu1 * nu2), 1 / nu1**2]])
    ev, V = np.linalg.eigh(Qf)
    v = V[:, np.argmin(ev)]
    return v[0] / v[1], Qf, ph


@pytest.mark.parametrize("win", ["hann", "hamming"])
@pytest.mark.parametrize(
    "fc,nu1,phi1,nu2,phi2",
    [
        (2.1, 1.0, 0.3, 0.6, -0.2),
        (5.3, 0.4, 1.1, 0.9, 0.4),
        (0.9, 0.5, -2.0, 1.3, -2.6),
        (3.7, 1.0, 0.0, 0.7, 2.5),  # cos(phi) < 0: negative IP
    ],
)
def test_harmonic_ellipse_matches_appendix4(win, fc, nu1, phi1, nu2, phi2):
    t = np.arange(int(50 * FS)) / FS
    W = 2 * np.pi * fc
    y1 = nu1 * np.sin(W * t + phi1)
    y2 = nu2 * np.sin(W * t + phi2)
    expected, Qf, ph = _ellipse_ip(nu1, phi1, nu2, phi2)
    # the derivation: every sample is on the ellipse
    z = np.vstack([y2, y1])
    np.testing.assert_allclose(np.einsum("it,ij,jt->t", z, Qf, z), np.sin(ph) ** 2, atol=1e-9)
    scale = 1 / (69.18 * 9.81)  # CoP = y2 / (m g), theta_F = y1 / (m g)
    ip = estimate_ip(y2 * scale, y1 * scale, FS, IPSettings(window=win))[0]
    b = int(np.flatnonzero(np.isclose(band_centers(), fc))[0])
    assert ip[b] == pytest.approx(expected, rel=2e-3)


def test_band_covariances_shapes_and_errors(rng):
    x = rng.standard_normal(5000)
    c_cc, c_tt, c_ct = band_covariances(x, 2 * x, FS)
    assert c_cc.shape == (1, 38)
    np.testing.assert_allclose(c_tt, 4 * c_cc, rtol=1e-10)
    np.testing.assert_allclose(c_ct, 2 * c_cc, rtol=1e-10)
    with pytest.raises(ValueError, match="differ in shape"):
        band_covariances(x, x[:-1], FS)
    # custom band layout
    s = IPSettings(f_min=1.0, f_max=3.0, f_step=1.0, bandwidth=0.4)
    assert estimate_ip(x, x, FS, s).shape == (1, 3)


def test_mean_offset_does_not_matter(rng):
    cop = rng.standard_normal((2, 20000)) * 1e-3
    theta = cop / 0.7 + 1e-4 * rng.standard_normal((2, 20000))
    a = estimate_ip(cop, theta, FS)
    b = estimate_ip(cop + 0.05, theta - 0.02, FS)
    np.testing.assert_allclose(a, b, rtol=1e-7)


def test_out_of_band_content_and_window_edges(rng):
    """Content far outside a band (here > 5 Hz) must not reach the 0.5-Hz band. With
    Hann (zero at both ends) it does not; with the paper's Hamming window the 8 %
    pedestal leaves non-zero record ends, whose band-pass start/stop transients carry
    broadband variance into every band. This edge effect is what makes the Hamming
    estimates at the lowest bands fall short of the closed form
    (test_closed_form.py::test_monte_carlo_low_frequency_bias)."""
    from scipy.signal import sosfiltfilt

    x = rng.standard_normal((8, 50000))
    hp = butter(4, 5.0, "highpass", fs=FS, output="sos")
    xh = sosfiltfilt(hp, x, axis=-1)
    s = IPSettings(f_min=0.5, f_max=0.5)
    v = np.mean(xh**2)
    hann = band_covariances(xh, xh, FS, IPSettings(f_min=0.5, f_max=0.5, window="hann"))[0]
    hamming = band_covariances(xh, xh, FS, s)[0]
    assert np.all(hann < 1e-12 * v)
    assert np.mean(hamming) > 1e-7 * v


def test_threaded_bands_give_identical_results():
    rng = np.random.default_rng(11)
    cop = rng.standard_normal((3, 12000))
    th = 0.7 * cop + 0.2 * rng.standard_normal((3, 12000))
    assert np.array_equal(estimate_ip(cop, th, 1000.0), estimate_ip(cop, th, 1000.0, workers=2))


def _reference_band_covariances(cop, theta, fs, s):
    """The estimator's covariances with scipy and numpy only: mean removal, window, then
    for each band scipy.signal.sosfiltfilt(sos, .) with scipy's default odd padding (which
    is padlen=filtfilt_padlen(sos): test_filtfilt_padlen_is_scipys_default; the default is
    used here so that the reference shares no code with the library) and the (1/n)
    covariances of the filtered, mean-removed signals."""
    cop, theta = np.atleast_2d(cop), np.atleast_2d(theta)
    win = window(s.window, cop.shape[1])
    c = (cop - cop.mean(axis=1, keepdims=True)) * win
    t = (theta - theta.mean(axis=1, keepdims=True)) * win
    out = np.empty((3, cop.shape[0], len(s.centers())))
    for b, fc in enumerate(s.centers()):
        sos = butter(s.filter_order, [fc - s.bandwidth / 2, fc + s.bandwidth / 2], "bandpass", fs=fs, output="sos")
        yc = sosfiltfilt(sos, c, axis=-1)
        yt = sosfiltfilt(sos, t, axis=-1)
        yc = yc - yc.mean(axis=1, keepdims=True)
        yt = yt - yt.mean(axis=1, keepdims=True)
        out[:, :, b] = [np.mean(yc * yc, axis=1), np.mean(yt * yt, axis=1), np.mean(yc * yt, axis=1)]
    return out


@pytest.mark.parametrize("order,bandwidth", [(1, 1.0), (2, 0.2), (3, 0.4)])
@pytest.mark.parametrize("n,win", [(60, "hamming"), (3000, "hann"), (20000, "hamming")])
def test_compiled_filter_matches_scipy_sosfiltfilt(order, bandwidth, n, win):
    """The compiled forward-backward filter and covariances against scipy.signal.sosfiltfilt
    and numpy, for 1, 2 and 3 second-order sections, signals with an offset, and a
    60-sample record (the odd extension, 9 to 21 samples at each end, is a large part of it)."""
    rng = np.random.default_rng(100 * order + n)
    cop = rng.standard_normal((5, n)) * 1e-2 + 0.03
    th = 0.6 * cop + 1e-3 * rng.standard_normal((5, n))
    s = IPSettings(bandwidth=bandwidth, filter_order=order, f_min=0.7, f_max=7.9, f_step=0.8, window=win)
    assert len(bandpass_sos(0.7, bandwidth, order, FS)) == order
    compiled = band_covariances(cop, th, FS, s)
    reference = _reference_band_covariances(cop, th, FS, s)
    for a, b, name in zip(compiled, reference, ("c_cc", "c_tt", "c_ct")):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=0, err_msg=name)
    # the same for one signal pair given as 1-D arrays
    one = band_covariances(cop[2], th[2], FS, s)
    for a, b in zip(one, reference):
        np.testing.assert_allclose(a[0], b[2], rtol=1e-10, atol=0)


@pytest.mark.parametrize("n_trials", [1, 4, 8, 9])
@pytest.mark.parametrize("order", [2, 8])
def test_compiled_filter_strips_of_pairs(n_trials, order):
    """The helper filters four signal pairs side by side: pair counts that fill its strips
    exactly (4, 8) and that leave a partial strip (1, 9), and the schema's largest order (8
    sections), against scipy.signal.sosfiltfilt; every pair must get its own covariances."""
    rng = np.random.default_rng(7 * n_trials + order)
    n = 4000
    cop = rng.standard_normal((n_trials, n)) * 1e-2 * np.arange(1, n_trials + 1)[:, None]
    th = 0.5 * cop + 1e-3 * rng.standard_normal((n_trials, n))
    s = IPSettings(bandwidth=1.0, filter_order=order, f_min=2.0, f_max=6.0, f_step=2.0, window="hamming")
    compiled = band_covariances(cop, th, FS, s)
    reference = _reference_band_covariances(cop, th, FS, s)
    for a, b, name in zip(compiled, reference, ("c_cc", "c_tt", "c_ct")):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=0, err_msg=name)


def test_vector_clones_agree_bit_for_bit(tmp_path):
    """On x86-64 the helper's filter is compiled twice (AVX2 and the baseline instruction
    set) and picked at load time. A build with only the baseline (DIPBALANCE_BASELINE_ONLY)
    must give the installed module's covariances bit for bit (no fused multiply-add, the
    same order of operations per signal)."""
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "CFLAGS": "-DDIPBALANCE_BASELINE_ONLY"}
    cmd = [sys.executable, "setup.py", "-q", "build_ext", "--build-lib", str(tmp_path / "lib")]
    subprocess.run(cmd + ["--build-temp", str(tmp_path / "tmp")], cwd=root, env=env, check=True, capture_output=True)
    (built,) = (tmp_path / "lib").rglob("_kernel*")
    spec = importlib.util.spec_from_file_location("baseline._kernel", built)
    baseline = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(baseline)
    rng = np.random.default_rng(5)
    sig = np.ascontiguousarray(rng.standard_normal((2 * 6, 3000)))
    sos = np.array([bandpass_sos(fc, 0.2, 2, FS) for fc in (0.5, 3.1, 7.9)])
    zi = np.array([sosfilt_zi(x) for x in sos])
    pad = np.full(3, filtfilt_padlen(sos[0]), dtype=np.int64)
    out = [np.empty((3, 3, 6)) for _ in range(2)]
    for module, o in zip((_kernel, baseline), out):
        module.band_cov(sos, zi, 2, pad, sig, 6, o)
    assert np.array_equal(out[0], out[1])


def test_band_covariances_rejects_too_short_record():
    s = IPSettings(filter_order=2)
    x = np.ones(15)  # 2 sections: padlen 15 needs at least 16 samples
    assert filtfilt_padlen(bandpass_sos(0.5, 0.2, 2, FS)) == 15
    with pytest.raises(ValueError, match="padlen"):
        band_covariances(x, x, FS, s)


@pytest.mark.parametrize(
    "sos",
    [bandpass_sos(2.0, 0.2, order, FS) for order in (1, 2, 3)]
    + [butter(order, 5.0, "lowpass", fs=FS, output="sos") for order in (1, 3, 4)],
    ids=["bp1", "bp2", "bp3", "lp1", "lp3", "lp4"],
)
def test_filtfilt_padlen_is_scipys_default(sos):
    """Odd-order low-pass filters have a first-order section (b2 = a2 = 0), which shortens
    scipy's default pad; band-pass sections never do."""
    p = filtfilt_padlen(sos)
    x = np.random.default_rng(0).standard_normal(200)
    # scipy's default equals the explicit padlen, bit for bit, and one sample fewer is a different filter
    np.testing.assert_array_equal(sosfiltfilt(sos, x), sosfiltfilt(sos, x, padlen=p))
    assert not np.array_equal(sosfiltfilt(sos, x), sosfiltfilt(sos, x, padlen=p - 1))
