"""Intersection point of force-plate recordings: the estimator of the post-stroke analysis.

Shiozawa, Sugimoto-Dimitrova, Gruben & Hogan (under review), "Foot-ground force quantifies impaired
balance control mechanisms post-stroke" (public code: rikasd/zIP_poststroke), analyse each leg on
its own. For one leg with anterior-posterior shear ``Fap``, vertical force ``Fvert`` and centre of
pressure ``CPap`` (every step a field of :class:`RecordingSettings`):

1. foot force ``(Fx, Fz) = (-Fap, Fvert)``, ``CoP = CPap``; ``Fx`` made zero-mean
   (``demean_fx``), then ``theta_F = -Fx / Fz`` (the force angle of eq. 9);
2. ``theta_F`` and CoP detrended (``detrend``: ``mean`` in the source) and multiplied by a window
   over the whole record (``bands.window``: ``"none"``, rectangular, in the source);
3. band-pass per band ``[fc - bandwidth/2, fc + bandwidth/2]`` (``fc`` = 1.0, 1.5, ..., 6.0 Hz,
   bandwidth 0.5 Hz): Butterworth of order 2 in (b, a) form (``scipy.signal.butter``), forward and
   backward with ``scipy.signal.filtfilt`` and the pad length of MATLAB's ``filtfilt``,
   ``3 (max(len a, len b) - 1)`` (:func:`matlab_padlen`; scipy's default is ``3 max(len a, len b)``);
4. of the filtered signals, samples ``i0 ... N - i0`` kept (1-based, inclusive, as MATLAB indexes),
   ``i0 = round(trim_fraction N)`` (MATLAB's round, half away from zero; :func:`matlab_trim`);
5. the IP height and its goodness of fit from the band's scatter matrix (:func:`bandpass_covariances`) by
   the ``estimator``'s definition (:mod:`dipbalance.core.definitions`): ``bpf_geom``, the regression slope
   ``cov(theta_F, CoP) / var(theta_F)`` with ``r^2`` (the source: its estimator is ``bpf_geom`` per record), or
   ``bpf_pca``, the principal axis of eq. (10) with its variance accounted for; divided by the CoM height
   ``com_height_factor x height`` (0.56 x the subject's height).

A ``cpsd_*`` estimator reads the IP from :func:`dipbalance.core.spectral.cross_spectra` of the same prepared
``theta_F`` and CoP instead of steps 3-4. With ``min_gof`` a frequency whose goodness of fit is below it is
masked (:func:`dipbalance.core.definitions.low_fit`; off by default).

A group's curve (:func:`group_curve`): per frequency, records more than 3 SD from the mean are
excluded once, then the mean and SD (``ddof = 1``, MATLAB's ``std``) of the rest. Legs can also be summed
into one whole-body foot force (:func:`sum_legs`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.signal import butter, filtfilt

from .bands import (
    BAND_PASS,
    CROSS_SPECTRAL,
    DEFINITIONS,
    DETRENDS,
    LEGS,
    SOURCE_BANDS,
    RecordingSettings,
    matlab_round,
    matlab_trim,
)
from .definitions import as_matrix, ip_fit, low_fit
from .ip import window
from .spectral import cross_spectra

__all__ = [
    "RecordingSettings",
    "DEFINITIONS",
    "SOURCE_BANDS",
    "DETRENDS",
    "LEGS",
    "force_angle",
    "sum_legs",
    "matlab_round",
    "matlab_trim",
    "matlab_padlen",
    "bandpass_ba",
    "prepare",
    "bandpass_covariances",
    "RecordIP",
    "record_ips",
    "record_ip",
    "record_ip_ratio",
    "GroupCurve",
    "group_curve",
]


def force_angle(fap: np.ndarray, fvert: np.ndarray, demean_fx: bool = True) -> np.ndarray:
    """``theta_F = -Fx / Fz`` with ``(Fx, Fz) = (-Fap, Fvert)``, ``Fx`` zero-mean first if ``demean_fx``."""
    fx = -np.asarray(fap, dtype=float)
    if demean_fx:
        fx = fx - fx.mean(axis=-1, keepdims=True)
    return -fx / np.asarray(fvert, dtype=float)


def sum_legs(fap: Sequence, fvert: Sequence, cop: Sequence) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One whole-body foot force from the plates under each foot: net ``Fap``, net ``Fvert`` and the
    net CoP, each plate's CoP weighted by its vertical force, ``sum_i Fz_i CoP_i / sum_i Fz_i``
    (the plates' CoPs in one frame)."""
    fap, fz, cp = (np.asarray(v, dtype=float) for v in (fap, fvert, cop))
    net_fz = fz.sum(axis=0)
    return fap.sum(axis=0), net_fz, (fz * cp).sum(axis=0) / net_fz


def matlab_padlen(b: np.ndarray, a: np.ndarray) -> int:
    """Pad length of MATLAB's ``filtfilt``: ``3 (max(len a, len b) - 1)``."""
    return 3 * (max(len(a), len(b)) - 1)


@lru_cache(maxsize=256)
def bandpass_ba(fc: float, bandwidth: float, order: int, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """``butter(order, [fc - bw/2, fc + bw/2] / (fs/2))`` band-pass in (b, a) form, as the source; designed
    once per band and rate (every record of a group shares them), read-only."""
    b, a = butter(order, [(fc - bandwidth / 2) / (fs / 2), (fc + bandwidth / 2) / (fs / 2)], btype="bandpass")
    b.setflags(write=False)
    a.setflags(write=False)
    return b, a


def _detrend(x: np.ndarray, kind: str) -> np.ndarray:
    if kind == "none":
        return x
    x = x - x.mean(axis=-1, keepdims=True)
    if kind == "mean":
        return x
    t = np.arange(x.shape[-1]) - (x.shape[-1] - 1) / 2.0
    return x - (x @ t)[..., None] * (t / (t @ t))


def prepare(fap, fvert, cop, settings: RecordingSettings = RecordingSettings()) -> tuple[np.ndarray, np.ndarray]:
    """Steps 1-2 for one leg: ``(theta_F, CoP)``, detrended and windowed."""
    theta = force_angle(fap, fvert, settings.demean_fx)
    y = _detrend(np.stack([theta, np.asarray(cop, dtype=float)]), settings.detrend)
    y = y * window(settings.bands.window, y.shape[-1])
    return y[0], y[1]


def bandpass_covariances(
    theta_f: np.ndarray, cop: np.ndarray, fs: float, settings: RecordingSettings = RecordingSettings()
) -> np.ndarray:
    """Scatter matrix of the band-passed ``y = [theta_F, CoP]`` per band of one prepared record (steps 3-4):
    each band's filtered signals, trimmed and centred, ``sum_t y_i(t) y_j(t)``; the ``bpf_*`` definitions of
    :mod:`dipbalance.core.definitions` read the IP from it.

    Parameters
    ----------
    theta_f, cop : ndarray, shape (n_samples,)
        Output of :func:`prepare`.
    fs : float
        Sampling rate (Hz).

    Returns
    -------
    ndarray, shape (n_bands, 2, 2)
    """
    y = np.stack([np.asarray(theta_f, dtype=float), np.asarray(cop, dtype=float)])
    n = y.shape[-1]
    keep = matlab_trim(n, settings.trim_fraction)
    c = np.empty((len(settings.centers()), 3))
    for i, fc in enumerate(settings.centers()):
        b, a = bandpass_ba(float(fc), settings.bands.bandwidth, settings.bands.filter_order, fs)
        pad = matlab_padlen(b, a) if settings.padlen == "matlab" else 3 * max(len(a), len(b))
        if i == 0:
            settings.check_length(n, fs)
        yf = filtfilt(b, a, y, axis=-1, padtype="odd", padlen=pad)[:, keep]
        yf = yf - yf.mean(axis=-1, keepdims=True)
        c[i] = (yf[0] @ yf[0]), (yf[1] @ yf[1]), (yf[0] @ yf[1])
    return as_matrix(c[:, 0], c[:, 1], c[:, 2])


@dataclass(frozen=True)
class RecordIP:
    """One leg-record's estimate (:func:`record_ip`).

    Attributes
    ----------
    f : ndarray
        Band centres (``bpf_*``) or the kept bins of the co-spectral estimator (``cpsd_*``), Hz.
    ip_ratio : ndarray
        IP height divided by ``com_height_factor x height_m``.
    gof : ndarray
        The definition's goodness of fit (NaN for ``cpsd_sdratio``).
    masked : ndarray of bool
        Goodness of fit below ``min_gof`` (all False without a threshold).
    ip_m : ndarray
        The IP height itself (m), of which ``ip_ratio`` is the ratio.
    """

    f: np.ndarray
    ip_ratio: np.ndarray
    gof: np.ndarray
    masked: np.ndarray
    ip_m: np.ndarray


def record_ips(
    fap, fvert, cop, fs: float, height_m: float, settings: RecordingSettings = RecordingSettings(), estimators=None
) -> dict[str, RecordIP]:
    """:func:`record_ip` of one leg-record by each definition of ``estimators`` (default: the six), the band
    scatter matrices and the cross-spectra computed once for all: ``{definition: RecordIP}``."""
    estimators = tuple(DEFINITIONS if estimators is None else estimators)
    com = settings.com_height_factor * float(height_m)
    theta, cp = prepare(fap, fvert, cop, settings)
    matrices = {}
    if set(estimators) & set(BAND_PASS):
        matrices["bpf"] = (settings.centers(), bandpass_covariances(theta, cp, fs, settings))
    if set(estimators) & set(CROSS_SPECTRAL):
        f, G = cross_spectra(theta, cp, fs, settings.spectral)
        matrices["cpsd"] = (f, G[0])
    out = {}
    for name in estimators:
        f, M = matrices["bpf" if name in BAND_PASS else "cpsd"]
        fit = ip_fit(name, M)
        ip = np.asarray(fit.ip, float)
        out[name] = RecordIP(f, ip / com, fit.gof, low_fit(fit.gof, settings.min_gof), ip)
    return out


def record_ip(fap, fvert, cop, fs: float, height_m: float, settings: RecordingSettings = RecordingSettings()):
    """IP height / CoM height of one leg-record (or a summed record) per band or bin by the definition
    ``settings.estimator``, with its goodness of fit and the frequencies ``settings.min_gof`` masks."""
    return record_ips(fap, fvert, cop, fs, height_m, settings, (settings.estimator,))[settings.estimator]


def record_ip_ratio(fap, fvert, cop, fs: float, height_m: float, settings: RecordingSettings = RecordingSettings()):
    """``(f, ip_ratio)`` of :func:`record_ip`: the frequencies and the IP height / CoM height alone."""
    r = record_ip(fap, fvert, cop, fs, height_m, settings)
    return r.f, r.ip_ratio


@dataclass(frozen=True)
class GroupCurve:
    """A group's IP curve (:func:`group_curve`).

    Attributes
    ----------
    mean, sd : ndarray, shape (n_f,)
        Mean and SD (``ddof = 1``) over the records kept at each frequency.
    excluded : ndarray of bool, shape (n_records, n_f)
        Records more than ``n_sd`` SD from the first mean (or not finite).
    n : ndarray of int, shape (n_f,)
        Records kept per frequency.
    """

    mean: np.ndarray
    sd: np.ndarray
    excluded: np.ndarray
    n: np.ndarray


def group_curve(ip_ratio: np.ndarray, n_sd: float = 3.0) -> GroupCurve:
    """Per frequency, exclude once the records outside ``mean +/- n_sd SD`` (strictly), then take the
    mean and SD of the rest (the source's ``std(..., 'omitnan')``, ``ddof = 1``)."""
    x = np.asarray(ip_ratio, dtype=float)
    bad = ~np.isfinite(x)
    m0 = np.nanmean(np.where(bad, np.nan, x), axis=0)
    s0 = np.nanstd(np.where(bad, np.nan, x), axis=0, ddof=1)
    excluded = bad | (x < m0 - n_sd * s0) | (x > m0 + n_sd * s0)
    kept = np.where(excluded, np.nan, x)
    return GroupCurve(
        mean=np.nanmean(kept, axis=0),
        sd=np.nanstd(kept, axis=0, ddof=1),
        excluded=excluded,
        n=(~excluded).sum(axis=0),
    )
