"""Band-wise intersection-point estimator (eqs. 9-10, "Frequency-Dependence of
the Intersection Point").

For each trial: remove the mean of CoP and theta_F, apply a window over the
whole record (Hamming in the paper, Hann in the authors' code), band-pass with
a zero-lag Butterworth filter (forward-backward, second-order sections) in
0.2-Hz bands, and take the principal eigenvector ``v`` of the 2x2 covariance of
(CoP, theta_F). Eq. (10): the slope ``d theta_F / d CoP`` of that axis is
``1 / IP_z``, so ``IP_z = v_CoP / v_theta``.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.signal import butter, sosfilt_zi

from . import _kernel
from .bands import IPSettings, band_centers

__all__ = [
    "IPSettings",
    "band_centers",
    "bandpass_sos",
    "filtfilt_padlen",
    "window",
    "principal_slope_ip",
    "estimate_ip",
    "band_covariances",
]


def bandpass_sos(fc: float, bandwidth: float, order: int, fs: float) -> np.ndarray:
    """Second-order sections of ``butter(order, [fc - bw/2, fc + bw/2], 'bandpass', fs=fs)``.

    (b, a) coefficients are ill-conditioned at these normalised frequencies
    (0.0005 of Nyquist), so only the SOS form is used.
    """
    return butter(order, [fc - bandwidth / 2, fc + bandwidth / 2], btype="bandpass", fs=fs, output="sos")


def filtfilt_padlen(sos: np.ndarray) -> int:
    """Length of the odd extension at each end of the forward-backward filter.

    ``3 (2 n_sections + 1 - min(#(b2 == 0), #(a2 == 0)))``, which is what
    ``scipy.signal.sosfiltfilt`` uses by default (``tests/test_ip.py`` checks
    that the two agree, so a change of scipy's default would show).
    """
    ntaps = 2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * ntaps


def window(kind: str, n: int) -> np.ndarray:
    """Symmetric window of length ``n`` over the whole record."""
    if kind == "hamming":
        return np.hamming(n)
    if kind == "hann":
        return np.hanning(n)
    if kind == "none":
        return np.ones(n)
    raise ValueError(f"analysis.window: {kind!r} is not one of 'hamming', 'hann', 'none'")


def principal_slope_ip(c_cc, c_tt, c_ct):
    """IP height from a 2x2 covariance ``[[c_cc, c_ct], [c_ct, c_tt]]`` of
    (CoP, theta_F): ``v_CoP / v_theta`` of its principal eigenvector (eq. 10).

    Works elementwise on arrays. The principal axis is at angle
    ``phi = atan2(2 c_ct, c_cc - c_tt) / 2`` from the CoP axis, so
    ``IP = cot(phi)``.
    """
    phi = 0.5 * np.arctan2(2.0 * np.asarray(c_ct), np.asarray(c_cc) - np.asarray(c_tt))
    return np.cos(phi) / np.sin(phi)


def band_covariances(
    cop: np.ndarray, theta_f: np.ndarray, fs: float, settings: IPSettings = IPSettings(), workers: int = 1
):
    """Covariances of the band-passed (CoP, theta_F) per trial and band.

    Each trial's signals have their mean removed and the window applied over
    the whole record; each band's filter (:func:`bandpass_sos`) runs forward
    and backward in the compiled helper ``dipbalance.core._kernel.band_cov``
    (the arithmetic of ``scipy.signal.sosfiltfilt(sos, x, padlen=filtfilt_padlen(sos))``,
    checked against it in the tests). The helper runs the recursions of four
    trials side by side and takes each group of four through all bands while
    its record is in the caches, which makes it an order of magnitude faster than ``sosfiltfilt`` over the
    same records (``make bench``: ``analysis_per_trial_s``).

    Parameters
    ----------
    cop, theta_f : ndarray, shape (n_trials, n_samples) or (n_samples,)
        Centre of pressure (m) and force angle (rad).
    fs : float
        Sampling rate (Hz).
    settings : IPSettings
    workers : int
        Threads, each filtering its share of the bands (the helper releases
        the GIL); the result does not depend on it.

    Returns
    -------
    c_cc, c_tt, c_ct : ndarray, shape (n_trials, n_bands)
    """
    cop = np.atleast_2d(np.asarray(cop, dtype=float))
    theta_f = np.atleast_2d(np.asarray(theta_f, dtype=float))
    if cop.shape != theta_f.shape:
        raise ValueError(f"cop {cop.shape} and theta_f {theta_f.shape} differ in shape")
    n_tr, n = cop.shape
    win = window(settings.window, n)
    # signal-major rows: the n_tr CoP records, then the n_tr theta_F records (pair j is rows j, n_tr + j)
    sig = np.ascontiguousarray(
        np.concatenate([cop - cop.mean(axis=1, keepdims=True), theta_f - theta_f.mean(axis=1, keepdims=True)]) * win
    )
    sos = np.array(
        [bandpass_sos(fc, settings.bandwidth, settings.filter_order, fs) for fc in settings.centers()], dtype=float
    )
    zi = np.array([sosfilt_zi(s) for s in sos], dtype=float)
    padlen = np.array([filtfilt_padlen(s) for s in sos], dtype=np.int64)
    n_sections = sos.shape[1]
    out = np.empty((len(sos), 3, n_tr))

    def some_bands(part):  # part: a slice of the bands, so every argument is a contiguous buffer
        _kernel.band_cov(sos[part], zi[part], n_sections, padlen[part], sig, n_tr, out[part])

    split = np.array_split(np.arange(len(sos)), max(1, min(workers, len(sos))))
    parts = [slice(int(p[0]), int(p[-1]) + 1) for p in split]
    if len(parts) > 1:
        with ThreadPoolExecutor(len(parts)) as pool:
            list(pool.map(some_bands, parts))
    else:
        some_bands(parts[0])
    out = out.transpose(1, 2, 0)  # (3, n_trials, n_bands)
    return out[0], out[1], out[2]


def estimate_ip(
    cop: np.ndarray, theta_f: np.ndarray, fs: float, settings: IPSettings = IPSettings(), workers: int = 1
) -> np.ndarray:
    """IP height (m) per trial and band, shape ``(n_trials, n_bands)`` (eqs. 9-10).

    The bands are shared among ``workers`` threads.
    """
    return principal_slope_ip(*band_covariances(cop, theta_f, fs, settings, workers))
