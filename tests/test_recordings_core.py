"""Tests of dipbalance.core.recordings: the post-stroke analysis' band-pass estimator against an
independent re-derivation (a hand-written MATLAB filtfilt, explicit 1-based indices, numpy's cov),
synthetic records with a known slope (Monte Carlo, tolerance from the standard error), MATLAB's
trimming and pad-length semantics, the group curve's exclusion rule and the sum of legs."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np
import pytest
from scipy.signal import butter, lfilter, lfilter_zi

from dipbalance.core.bands import SpectralSettings
from dipbalance.core.errors import RecordingError
from dipbalance.core.recordings import (
    SOURCE_BANDS,
    RecordingSettings,
    bandpass_ba,
    force_angle,
    group_curve,
    matlab_padlen,
    matlab_round,
    matlab_trim,
    record_ip,
    record_ip_ratio,
    record_ips,
    sum_legs,
)

FS = 100.0
FZ = 350.0  # N on one plate


def _matlab_filtfilt(b, a, x):
    """MATLAB's filtfilt written out: odd reflection of nfact = 3 (max(len a, len b) - 1) samples at each
    end, the steady-state initial condition scaled by the first sample of each pass, forward, reverse."""
    nfact = 3 * (max(len(a), len(b)) - 1)
    ext = np.concatenate([2 * x[0] - x[nfact:0:-1], x, 2 * x[-1] - x[-2 : -nfact - 2 : -1]])
    zi = lfilter_zi(b, a)
    y, _ = lfilter(b, a, ext, zi=zi * ext[0])
    y = y[::-1]
    y, _ = lfilter(b, a, y, zi=zi * y[0])
    return y[::-1][nfact:-nfact]


def _reference_ip_ratio(fap, fvert, cop, fs, height):
    """The source's steps re-derived with the helpers above (defaults of RecordingSettings)."""
    fx = -fap
    fx = fx - fx.mean()
    theta = -fx / fvert
    theta = theta - theta.mean()
    cp = cop - cop.mean()
    n = len(cp)
    i0 = int(np.floor(0.06 * n + 0.5))
    idx = np.arange(i0, n - i0 + 1) - 1  # MATLAB i0:(N - i0), 1-based
    out = []
    for lo in np.arange(0.75, 5.76, 0.5):
        b, a = butter(2, [lo / (fs / 2), (lo + 0.5) / (fs / 2)], "bandpass")
        th, cf = _matlab_filtfilt(b, a, theta)[idx], _matlab_filtfilt(b, a, cp)[idx]
        c = np.cov(th, cf)
        out.append(c[0, 1] / c[0, 0])
    return np.array(out) / (0.56 * height)


def _synthetic(rng, n, z, noise=2e-3, fz_sd=5.0):
    """A leg record with CoP = z theta_F + independent noise (m); theta_F band-limited (AR(2)-like)."""
    theta = lfilter([1.0], [1.0, -1.6, 0.7], rng.standard_normal(n)) * 2e-3
    cop = z * theta + noise * rng.standard_normal(n) + 0.05
    fvert = FZ + fz_sd * rng.standard_normal(n)
    fap = theta * fvert + 3.0  # theta_F = Fap / Fvert once Fx is zero-mean (exactly so if Fvert is constant)
    return fap, fvert, cop


def test_matches_independent_rederivation():
    rng = np.random.default_rng(1)
    fap, fvert, cop = _synthetic(rng, 6037, 0.9)
    f, ip = record_ip_ratio(fap, fvert, cop, FS, 1.7)
    np.testing.assert_allclose(f, np.arange(1.0, 6.01, 0.5))
    np.testing.assert_allclose(ip, _reference_ip_ratio(fap, fvert, cop, FS, 1.7), rtol=1e-10, atol=0)


def test_known_slope_monte_carlo():
    """CoP = z theta_F + independent noise: the regression slope is unbiased for z in every band; the mean
    over 40 records is within 4 standard errors (from the records' spread) of z / (0.56 h)."""
    rng = np.random.default_rng(7)
    z, h = 0.8, 1.65
    ips = np.array([record_ip_ratio(*_synthetic(rng, 6000, z, noise=4e-3), FS, h)[1] for _ in range(40)])
    mean, se = ips.mean(axis=0), ips.std(axis=0, ddof=1) / np.sqrt(len(ips))
    assert np.all(se > 0)
    assert np.all(np.abs(mean - z / (0.56 * h)) < 4 * se), (mean, se)


def test_exact_proportional_cop_every_definition():
    """CoP = 1.1 theta_F exactly: every definition reads 1.1 m in every band or bin with a perfect fit (goodness
    of fit 1; none for cpsd_sdratio)."""
    rng = np.random.default_rng(3)
    fap, fvert, cop = _synthetic(rng, 6000, 1.1, noise=0.0, fz_sd=0.0)
    for st in (
        RecordingSettings(),
        RecordingSettings(estimator="bpf_pca"),
        RecordingSettings(bands=replace(SOURCE_BANDS, window="hann")),
    ):
        r = record_ip(fap, fvert, cop, FS, 1.0, st)
        np.testing.assert_allclose(r.ip_ratio, 1.1 / 0.56, rtol=1e-8)
        np.testing.assert_allclose(r.gof, 1.0, rtol=1e-8)
    for est in ("cpsd_gain", "cpsd_sdratio", "cpsd_geom", "cpsd_pca"):
        r = record_ip(fap, fvert, cop, FS, 1.0, RecordingSettings(estimator=est))
        assert len(r.f) > 10 and not r.masked.any()
        np.testing.assert_allclose(r.ip_ratio, 1.1 / 0.56, rtol=1e-6)
        if est == "cpsd_sdratio":
            assert np.isnan(r.gof).all()
        else:
            np.testing.assert_allclose(r.gof, 1.0, rtol=1e-6)


def test_all_six_at_once_are_each_on_its_own():
    """record_ips computes the band matrices and the spectra once; each definition's result is record_ip's."""
    rng = np.random.default_rng(8)
    fap, fvert, cop = _synthetic(rng, 6000, 0.9)
    st = RecordingSettings(min_gof=0.5)
    every = record_ips(fap, fvert, cop, FS, 1.7, st)
    assert list(every) == ["cpsd_gain", "cpsd_sdratio", "cpsd_geom", "cpsd_pca", "bpf_geom", "bpf_pca"]
    for name, r in every.items():
        one = record_ip(
            fap, fvert, cop, FS, 1.7, replace(st, estimator=name, min_gof=None if "sdratio" in name else 0.5)
        )
        for k in ("f", "ip_ratio", "gof"):
            np.testing.assert_array_equal(getattr(r, k), getattr(one, k))
        np.testing.assert_array_equal(r.masked, r.gof < 0.5)


def test_matlab_round_and_trim_by_hand():
    assert [matlab_round(v) for v in (0.5, 1.5, 2.5, 4.5, -2.5, 2.4)] == [1, 2, 3, 5, -3, 2]
    # N = 100: i0 = 6, MATLAB keeps 6..94 -> 0-based 5..93
    assert matlab_trim(100, 0.06) == slice(5, 94)
    # N = 75: 0.06 N = 4.5 -> MATLAB round 5 (Python's round gives 4): 5..70 -> 0-based 4..69
    assert matlab_trim(75, 0.06) == slice(4, 70)
    assert matlab_trim(6000, 0.06) == slice(359, 5640)
    assert len(range(6000)[matlab_trim(6000, 0.06)]) == 5640 - 360 + 1
    assert matlab_trim(50, 0.0) == slice(0, 50)


def test_pad_length_is_matlabs():
    b, a = bandpass_ba(1.0, 0.5, 2, FS)
    assert len(a) == len(b) == 5
    assert matlab_padlen(b, a) == 12  # scipy's default would be 15
    rng = np.random.default_rng(0)
    x = rng.standard_normal(3000)
    from scipy.signal import filtfilt

    np.testing.assert_allclose(filtfilt(b, a, x, padlen=12), _matlab_filtfilt(b, a, x), rtol=0, atol=1e-12)
    assert np.max(np.abs(filtfilt(b, a, x) - _matlab_filtfilt(b, a, x))) > 1e-6  # the two pads differ
    # the scipy choice gives another (still valid) answer
    fap, fvert, cop = _synthetic(rng, 2000, 0.7)
    m = record_ip_ratio(fap, fvert, cop, FS, 1.7)[1]
    s = record_ip_ratio(fap, fvert, cop, FS, 1.7, RecordingSettings(padlen="scipy"))[1]
    assert not np.allclose(m, s, rtol=1e-9)


def test_force_angle_sign_and_demean():
    fap = np.array([1.0, 3.0])
    fz = np.array([100.0, 100.0])
    np.testing.assert_allclose(force_angle(fap, fz), [-0.01, 0.01])  # Fx = -Fap, demeaned, theta = -Fx/Fz
    np.testing.assert_allclose(force_angle(fap, fz, demean_fx=False), [0.01, 0.03])


def test_group_curve_excludes_once_beyond_3_sd():
    rng = np.random.default_rng(5)
    x = 1.0 + 0.1 * rng.standard_normal((20, 2))
    x[3, 0] = 9.0  # an outlier in the first frequency only
    g = group_curve(x)
    assert g.excluded[:, 0].tolist() == [i == 3 for i in range(20)]
    assert not g.excluded[:, 1].any()
    keep = np.delete(x[:, 0], 3)
    assert g.mean[0] == pytest.approx(keep.mean(), rel=1e-12)
    assert g.sd[0] == pytest.approx(keep.std(ddof=1), rel=1e-12)
    assert g.n.tolist() == [19, 20]
    assert g.mean[1] == pytest.approx(x[:, 1].mean(), rel=1e-12)


def test_sum_legs_moment_balance():
    rng = np.random.default_rng(2)
    fz = rng.uniform(200, 400, (2, 50))
    cop = rng.uniform(-0.05, 0.1, (2, 50))
    fap = rng.normal(0, 5, (2, 50))
    net_fap, net_fz, net_cop = sum_legs(fap, fz, cop)
    np.testing.assert_allclose(net_fz, fz.sum(0))
    np.testing.assert_allclose(net_fap, fap.sum(0))
    np.testing.assert_allclose(net_cop * net_fz, (fz * cop).sum(0), rtol=1e-12)  # moment about the origin
    same = sum_legs(fap, fz, np.vstack([cop[0], cop[0]]))[2]
    np.testing.assert_allclose(same, cop[0], rtol=1e-12)


def test_too_short_record_is_rejected():
    rng = np.random.default_rng(4)
    fap, fvert, cop = _synthetic(rng, 600, 0.9)  # 6 s: 4.2 cycles of 0.75 Hz after trimming
    with pytest.raises(RecordingError, match="lowest band"):
        record_ip_ratio(fap, fvert, cop, FS, 1.7)


def test_settings_validated():
    with pytest.raises(ValueError, match=r"recordings.estimator: 'tls' is not one of \['cpsd_gain', 'cpsd_sdratio'"):
        RecordingSettings(estimator="tls")
    with pytest.raises(ValueError, match="trim_fraction"):
        RecordingSettings(trim_fraction=0.6)
    with pytest.raises(ValueError, match=r"recordings.min_gof: 1.5; allowed: null or 0 < value <= 1"):
        RecordingSettings(min_gof=1.5)
    with pytest.raises(ValueError, match="recordings.min_gof: 0.8 needs a goodness of fit"):
        RecordingSettings(estimator="cpsd_sdratio", min_gof=0.8)
    assert len(RecordingSettings().centers()) == 11


def test_settings_from_config_nested():
    # the nested settings take every field (IPSettings/SpectralSettings.from_config: the schema's defaults)
    bands = {"f_min": 0.5, "f_max": 2.0, "f_step": 0.5, "bandwidth": 0.4, "filter_order": 2, "window": "none"}
    spectral = {**dataclasses.asdict(SpectralSettings()), "window_s": 2.56}
    spec = {"estimator": "bpf_pca", "bands": bands, "spectral": spectral, "min_gof": 0.8}
    st = RecordingSettings.from_config(spec)
    assert st.estimator == "bpf_pca" and st.centers().tolist() == [0.5, 1.0, 1.5, 2.0]
    assert st.bands.bandwidth == 0.4 and st.spectral.window_s == 2.56 and st.min_gof == 0.8
    assert RecordingSettings.from_config({}) == RecordingSettings()
