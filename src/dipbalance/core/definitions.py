"""The field's six intersection-point definitions, each with its goodness of fit, per record and pooled.

Sugimoto-Dimitrova et al., "The intersection-point-height measure of human standing balance" (submitted;
public code rikasd/zIP_methods: ``zIP/getZIPfromData.m`` for data, ``zIP/predictZIPfromModel.m`` for the model)
define six ways to read the IP height per frequency from the foot-force angle ``theta_F`` and the CoP. Each
reads it from a 2x2 second-moment matrix ``M`` of ``y = [theta_F, CoP]`` per frequency (index 0: theta_F,
1: CoP), so each is one rule applied to ``M``:

====================  =========================================  =====================================
name                  IP height                                  goodness of fit
====================  =========================================  =====================================
``cpsd_gain``         ``|G_01| / G_00`` (the source's default)   coherence ``|G_01|^2 / (G_00 G_11)``
``cpsd_sdratio``      ``sqrt(G_11 / G_00)``                      none (the source gives none): NaN
``cpsd_geom``         ``Re G_01 / Re G_00``                      ``(Re G_01)^2 / (Re G_00 Re G_11)``
``cpsd_pca``          ``v_1 / v_0``, principal eigenvector of    variance accounted for,
                      ``Re G``                                   ``lambda_1 / (lambda_1 + lambda_2)``
``bpf_geom``          ``C_01 / C_00`` (cov / var)                squared correlation ``r^2``
``bpf_pca``           ``v_1 / v_0``, principal axis of ``C``     variance accounted for
====================  =========================================  =====================================

- ``cpsd_*``: ``M = G``, the Welch cross-spectral matrix of one record
  (:func:`dipbalance.core.spectral.cross_spectra`: Hann window of 2^9 samples at 100 Hz, nfft twice the window,
  50 % overlap, linear detrend of the record and of each segment, the first five bins dropped, as the source).
  Pooled over records: the mean of their ``G`` (the source averages ``Gyy`` over trials, then applies the rule).
- ``bpf_*``: ``M = C``, the scatter matrix (sum of products) of the band-passed, per-record-centred signals per
  band: :func:`dipbalance.core.ip.band_covariances` for simulated trials (eqs. 9-10),
  :func:`dipbalance.core.recordings.bandpass_covariances` for recordings. Pooled over records: the sum of their
  ``C``, the scatter of the records concatenated, as the source's ``cov`` of the concatenated band-passed
  trials (which centres on the grand mean instead; band-passed signals have means near zero). The source's own
  filter chain (Hann window over the record, zero padding, bands ``[f, f + 0.2]`` Hz) is not reproduced: the
  band-pass filter is this project's.

Every rule is invariant to the scale of ``M`` (so a covariance or a scatter matrix, a density or a sum, give the
same IP and goodness of fit). The project's earlier estimators are special cases: the simulation's filter
method of eqs. 9-10 (:func:`dipbalance.core.ip.estimate_ip`) is ``bpf_pca`` per trial; the post-stroke source's
per-record band-pass regression (:mod:`dipbalance.core.recordings`) is ``bpf_geom`` per record; the co-spectral
estimator of the dos Santos groups (:mod:`dipbalance.core.spectral`) is ``cpsd_pca``.
The closed form of a definition is its rule applied to the model's expected matrix
(:class:`dipbalance.fit.model.Layout`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bands import BAND_PASS, CROSS_SPECTRAL, DEFINITIONS, check_definition
from .ip import principal_slope_ip

__all__ = [
    "DEFINITIONS",
    "CROSS_SPECTRAL",
    "BAND_PASS",
    "IPFit",
    "Estimate",
    "as_matrix",
    "variance_accounted_for",
    "ip_fit",
    "pool",
    "estimate",
    "cpsd_gain",
    "cpsd_sdratio",
    "cpsd_geom",
    "cpsd_pca",
    "bpf_geom",
    "bpf_pca",
    "low_fit",
]


@dataclass(frozen=True)
class IPFit:
    """IP height and goodness of fit per frequency.

    Attributes
    ----------
    ip : ndarray
        IP height in the units of CoP / theta_F (m).
    gof : ndarray
        Goodness of fit in [0, 1] (the definition's: coherence, squared correlation or variance accounted for);
        NaN for ``cpsd_sdratio``, which has none.
    """

    ip: np.ndarray
    gof: np.ndarray


@dataclass(frozen=True)
class Estimate:
    """A definition's estimate of each record and of the records pooled.

    Attributes
    ----------
    records : IPFit
        Shape ``(n_records, n_f)``: each record's own matrix.
    pooled : IPFit
        Shape ``(n_f,)``: the pooled matrix (:func:`pool`).
    """

    records: IPFit
    pooled: IPFit


def as_matrix(c_tt, c_pp, c_tp) -> np.ndarray:
    """The symmetric 2x2 matrices ``[[c_tt, c_tp], [c_tp, c_pp]]`` of ``y = [theta_F, CoP]`` from their three
    entries (any common shape), shape ``(..., 2, 2)``."""
    c_tt, c_pp, c_tp = np.broadcast_arrays(*(np.asarray(c, dtype=float) for c in (c_tt, c_pp, c_tp)))
    M = np.empty(c_tt.shape + (2, 2))
    M[..., 0, 0], M[..., 1, 1] = c_tt, c_pp
    M[..., 0, 1] = M[..., 1, 0] = c_tp
    return M


def variance_accounted_for(c_tt, c_pp, c_tp) -> np.ndarray:
    """Share of the trace of the symmetric positive semi-definite ``[[c_tt, c_tp], [c_tp, c_pp]]`` on its
    principal axis, ``lambda_1 / (lambda_1 + lambda_2) = 1/2 + sqrt((c_tt - c_pp)^2 + 4 c_tp^2) / (2 (c_tt + c_pp))``
    (the eigenvalues of a 2x2 symmetric matrix in closed form; the source takes them from ``eig`` or ``pca``)."""
    c_tt, c_pp, c_tp = (np.asarray(c, dtype=float) for c in (c_tt, c_pp, c_tp))
    return 0.5 + 0.5 * np.hypot(c_tt - c_pp, 2.0 * c_tp) / (c_tt + c_pp)


def _gain(M) -> IPFit:
    g01, g00, g11 = M[..., 0, 1], np.real(M[..., 0, 0]), np.real(M[..., 1, 1])
    return IPFit(np.abs(g01) / g00, np.abs(g01) ** 2 / (g00 * g11))


def _sdratio(M) -> IPFit:
    ratio = np.sqrt(np.real(M[..., 1, 1]) / np.real(M[..., 0, 0]))
    return IPFit(ratio, np.full(ratio.shape, np.nan))


def _geom(M) -> IPFit:
    R = np.real(M)
    return IPFit(R[..., 0, 1] / R[..., 0, 0], R[..., 0, 1] ** 2 / (R[..., 0, 0] * R[..., 1, 1]))


def _pca(M) -> IPFit:
    R = np.real(M)
    ip = principal_slope_ip(R[..., 1, 1], R[..., 0, 0], R[..., 0, 1])
    return IPFit(ip, variance_accounted_for(R[..., 0, 0], R[..., 1, 1], R[..., 0, 1]))


_RULES = {
    "cpsd_gain": _gain,
    "cpsd_sdratio": _sdratio,
    "cpsd_geom": _geom,
    "cpsd_pca": _pca,
    "bpf_geom": _geom,
    "bpf_pca": _pca,
}


def ip_fit(definition: str, M) -> IPFit:
    """The rule of ``definition`` (one of :data:`DEFINITIONS`) on the matrices ``M`` (``(..., 2, 2)``, complex
    for the cross-spectral ones; ``M[..., 0, 1]`` is theta_F x CoP), each on its own: the per-record estimate,
    and the closed form on the model's expected matrix."""
    return _RULES[check_definition(definition, "IP definition")](np.asarray(M))


def pool(definition: str, M) -> np.ndarray:
    """The records' matrices ``M`` (``(n_records, n_f, 2, 2)``) pooled as ``definition`` pools them: the mean
    of the cross-spectra (``cpsd_*``), the sum of the band scatter matrices (``bpf_*``)."""
    M = np.asarray(M)
    if check_definition(definition, "IP definition") in CROSS_SPECTRAL:
        return M.mean(axis=0)
    return M.sum(axis=0)


def estimate(definition: str, M) -> Estimate:
    """``definition`` on each record's matrix and on the pooled matrix (``M``: ``(n_records, n_f, 2, 2)``, or
    ``(n_f, 2, 2)`` for one record)."""
    M = np.asarray(M)
    M = M[None] if M.ndim == 3 else M
    return Estimate(ip_fit(definition, M), ip_fit(definition, pool(definition, M)))


def cpsd_gain(G) -> Estimate:
    """``cpsd_gain`` (rikasd/zIP_methods' default): ``|G_thetaP| / G_thetatheta`` of the cross-spectra ``G``
    (``(n_records, n_f, 2, 2)``) with the coherence ``|G_thetaP|^2 / (G_thetatheta G_PP)``; pooled: mean ``G``."""
    return estimate("cpsd_gain", G)


def cpsd_sdratio(G) -> Estimate:
    """``cpsd_sdratio`` (the "original" definition): ``sqrt(G_PP / G_thetatheta)``, the ratio of the signals'
    spectral SDs; no goodness of fit (NaN; the source defines none); pooled: mean ``G``."""
    return estimate("cpsd_sdratio", G)


def cpsd_geom(G) -> Estimate:
    """``cpsd_geom`` (geometric): the co-spectral regression ``Re G_thetaP / Re G_thetatheta`` with the squared
    correlation ``(Re G_thetaP)^2 / (Re G_thetatheta Re G_PP)``; pooled: mean ``G``."""
    return estimate("cpsd_geom", G)


def cpsd_pca(G) -> Estimate:
    """``cpsd_pca`` (unit-sensitive, PCA-based): ``v_CoP / v_theta`` of the principal eigenvector of ``Re G``
    (:func:`dipbalance.core.ip.principal_slope_ip`; the co-spectral estimator of Sugimoto-Dimitrova et al. 2024)
    with its variance accounted for; pooled: mean ``G``."""
    return estimate("cpsd_pca", G)


def bpf_geom(C) -> Estimate:
    """``bpf_geom``: ``cov(theta_F, CoP) / var(theta_F)`` of the band-passed signals (band scatter matrices
    ``C``, ``(n_records, n_bands, 2, 2)``) with ``r^2``; per record: the post-stroke source's estimator;
    pooled: the records concatenated (sum of ``C``), as rikasd/zIP_methods."""
    return estimate("bpf_geom", C)


def bpf_pca(C) -> Estimate:
    """``bpf_pca``: the principal axis of the band-passed signals' covariance (eq. 10 of the paper), its
    variance accounted for; per trial: the simulation's filter method of eqs. 9-10; pooled: the records
    concatenated (sum of ``C``), as rikasd/zIP_methods."""
    return estimate("bpf_pca", C)


def low_fit(gof, min_gof: float | None) -> np.ndarray:
    """Where the goodness of fit ``gof`` is below ``min_gof`` (None: nowhere): the values a masking rule
    excludes (e.g. a variance accounted for below 0.8, the rule attributed to the post-stroke study). A NaN
    goodness of fit is below no threshold (:class:`~dipbalance.core.bands.RecordingSettings` refuses a threshold
    for a definition without one)."""
    gof = np.asarray(gof, dtype=float)
    if min_gof is None:
        return np.zeros(gof.shape, dtype=bool)
    return gof < float(min_gof)
