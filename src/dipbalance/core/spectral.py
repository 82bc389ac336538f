"""Co-spectral intersection-point estimator (Sugimoto-Dimitrova, Shiozawa, Gruben & Hogan 2024,
J Neurophysiol 132:1445; as used for the dos Santos 2017 groups by Shiozawa et al. 2024).

Instead of band-pass filtering (eqs. 9-10), the IP is taken per frequency bin from the cross-power
spectral density of ``y = [theta_F, CoP]``:

1. linear detrend of each whole record;
2. resampling to ``settings.fs`` (100 Hz, the rate of the human data's source; both signals pass
   the same anti-alias filter, which cancels in the IP, and the FFTs become 10x shorter);
3. Welch cross-power spectral density ``G_yy(f)`` with ``scipy.signal.csd``: Hann window of
   ``window_s`` (5.12 s), ``overlap`` (50 %), ``nfft = nfft_factor x window`` (2x), linear detrend
   per segment, one-sided;
4. IP per bin from ``G_yy(f)`` by one of the four cross-spectral definitions of
   :mod:`dipbalance.core.definitions` (``cpsd_gain``, ``cpsd_sdratio``, ``cpsd_geom``: the regression
   ``Re G_thetaP / G_thetatheta``; ``cpsd_pca``: the principal eigenvector of ``Re G_yy``, the source's
   choice and the default), each with its goodness of fit.

The spectra of a set's trials can be averaged before step 4 (:func:`spectral_ip` returns both the
per-trial and the pooled estimate). The closed-form counterpart is the pointwise
:func:`dipbalance.core.closed_form.ip_closed_form` at the bins.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from scipy.signal import csd, resample_poly

from .bands import CROSS_SPECTRAL, SpectralSettings, check_definition
from .definitions import Estimate, estimate

__all__ = [
    "SpectralSettings",
    "linear_detrend",
    "resample",
    "cross_spectra",
    "spectral_ip",
]


def linear_detrend(x: np.ndarray) -> np.ndarray:
    """``x`` minus its least-squares line along the last axis.

    The same result as ``scipy.signal.detrend(x, type="linear")`` (tested to 1e-12), computed as a
    projection on the centred ramp; passed to ``scipy.signal.csd`` as its per-segment ``detrend``,
    where scipy's own (a least-squares solve per call) was most of the estimator's time
    (``python -m cProfile``); used for the whole-record detrend too.
    """
    n = x.shape[-1]
    t = np.arange(n) - (n - 1) / 2.0
    x = x - x.mean(axis=-1, keepdims=True)
    return x - (x @ t)[..., None] * (t / (t @ t))


def resample(x: np.ndarray, fs_in: float, fs_out: float) -> np.ndarray:
    """``x`` (last axis: time) from ``fs_in`` to ``fs_out`` with ``scipy.signal.resample_poly``
    (polyphase FIR with its default Kaiser anti-alias filter); returned unchanged if the rates agree."""
    ratio = Fraction(float(fs_out) / float(fs_in)).limit_denominator(1000)
    if ratio == 1:
        return np.asarray(x, dtype=float)
    return resample_poly(x, ratio.numerator, ratio.denominator, axis=-1)


def cross_spectra(theta_f: np.ndarray, cop: np.ndarray, fs: float, settings: SpectralSettings = SpectralSettings()):
    """Welch cross-power spectral densities of ``y = [theta_F, CoP]`` per trial (steps 1-3).

    Parameters
    ----------
    theta_f, cop : ndarray, shape (n_trials, n_samples) or (n_samples,)
        Force angle (rad) and centre of pressure (m) at ``fs`` Hz.

    Returns
    -------
    f : ndarray, shape (n_bins,)
        The kept bins (:meth:`SpectralSettings.bins`).
    G : ndarray of complex, shape (n_trials, n_bins, 2, 2)
        ``G[..., i, j]`` is ``csd(y_i, y_j)``, ``y_0 = theta_F``, ``y_1 = CoP``.
    """
    y = linear_detrend(np.stack([np.atleast_2d(theta_f), np.atleast_2d(cop)]).astype(float))
    y = resample(y, fs, settings.fs)
    nper, nover, nfft = settings.segment()
    kw = dict(
        fs=settings.fs,
        window="hann",
        nperseg=nper,
        noverlap=nover,
        nfft=nfft,
        detrend=linear_detrend,
        return_onesided=True,
        scaling="density",
        axis=-1,
    )
    f, g_tt = csd(y[0], y[0], **kw)
    _, g_pp = csd(y[1], y[1], **kw)
    _, g_tp = csd(y[0], y[1], **kw)
    keep = (f >= settings.f_min) & (f <= settings.f_max)
    G = np.empty(g_tt.shape[:-1] + (int(keep.sum()), 2, 2), dtype=complex)
    G[..., 0, 0], G[..., 1, 1] = g_tt[..., keep], g_pp[..., keep]
    G[..., 0, 1], G[..., 1, 0] = g_tp[..., keep], np.conj(g_tp[..., keep])
    return f[keep], G


def spectral_ip(
    theta_f: np.ndarray,
    cop: np.ndarray,
    fs: float,
    settings: SpectralSettings = SpectralSettings(),
    estimator: str = "cpsd_pca",
) -> tuple[np.ndarray, Estimate]:
    """Co-spectral IP of every trial and of the set (spectra averaged over trials) by the cross-spectral
    definition ``estimator`` (:data:`~dipbalance.core.bands.CROSS_SPECTRAL`), with its goodness of fit.

    Returns
    -------
    f : ndarray, shape (n_bins,)
    estimate : Estimate
        ``records``: IP height (m) and goodness of fit of each trial's own spectra, ``(n_trials, n_bins)``;
        ``pooled``: of the trial-averaged spectra, ``(n_bins,)``.
    """
    check_definition(estimator, "analysis.spectral.estimator", CROSS_SPECTRAL)
    f, G = cross_spectra(theta_f, cop, fs, settings)
    return f, estimate(estimator, G)
