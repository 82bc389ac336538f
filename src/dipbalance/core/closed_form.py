"""Frequency-domain intersection point (Appendices 1 and 4).

Appendix 4 builds the closed loop of eq. (12) with outputs ``y1 = -F_x`` and
``y2 = tau1``; linearised, ``theta_F = y1 / (m g)`` and ``CoP = y2 / (m g)``.
The paper evaluates the two single-noise bounds (``sigma_r = 0``: hip noise
only; ``sigma_r = inf``: ankle noise only). Generalised here: for white noise
with covariance ``diag(sigma1^2, sigma2^2)`` the cross-spectral matrix of ``y``
is ``S(f) = H(i 2 pi f) diag(sigma1^2, sigma2^2) H(i 2 pi f)^*``; the covariance
of two narrow-band signals is the real part (co-spectrum) of ``S`` integrated
over the band, and the IP is ``v_CoP / v_theta`` of its principal eigenvector
(for one harmonic this is the major axis of App. 4's ellipse).

Beyond the paper (its Limitations): a feedback delay ``tau_d`` and sensory
noise ``n`` on the fed-back state, ``u = -K (x(t - tau_d) + n(t - tau_d))``
(:class:`dipbalance.core.delay.Feedback`). With ``e = e^{-s tau_d}`` (exact, no
Pade approximation) and ``M(s) = s I - A + B K e``,

    H_w = (C - D K e) M^-1 B + D,    H_n = -(C - D K e) M^-1 B K e - D K e,

and ``S = H_w Sigma_w H_w^* + H_n Sigma_n H_n^*``. Every function takes these
options as optional arguments; without them (or at zero) it computes exactly
what it did before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import freqz, get_window, sosfreqz

from .delay import Feedback, sensory_psd_factor
from .ip import IPSettings, bandpass_sos, principal_slope_ip
from .model import BodyParams, SingleParams, linearize, output_matrices
from .stability import discrete_frequency_response

__all__ = [
    "frequency_grid",
    "closed_loop",
    "frequency_response",
    "co_spectrum",
    "ip_closed_form",
    "BandWeights",
    "band_weights",
    "window_kernel",
    "welch_weights",
    "noise_components",
    "cospectrum",
    "ip_from_components",
    "ip_band_weighted",
    "ip_band_weighted_discrete",
    "noise_covariance",
    "ip_single_closed_form",
    "delayed_responses",
    "sensory_response",
    "sensory_components",
    "LoopComponents",
    "loop_components",
    "feedback_components",
]


def frequency_grid(f_grid) -> np.ndarray:
    """``[f_lo, f_hi, df]`` of the config's ``closed_form.f_grid`` -> the grid, both ends included."""
    return np.round(np.arange(f_grid[0], f_grid[1] + f_grid[2] / 2, f_grid[2]), 9)


def closed_loop(body: BodyParams, K) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State-space matrices of eq. (12): ``A_cl = A - B K``, ``B_lin``,
    ``C_cl = C - D K``, ``D`` (outputs ``y1 = -F_x``, ``y2 = tau1``)."""
    K = np.asarray(K, dtype=float)
    A, B = linearize(body)
    C, D = output_matrices(body)
    return A - B @ K, B, C - D @ K, D


def frequency_response(body: BodyParams, K, f_hz, delay: float = 0.0) -> np.ndarray:
    """``H(i 2 pi f)`` of eq. (12), shape ``(n_f, 2, 2)`` (outputs x noise inputs).

    With ``delay > 0`` (s) the motor-noise response ``H_w`` of the loop
    ``u = -K x(t - delay)`` (:func:`delayed_responses`).
    """
    if delay:
        return delayed_responses(body, K, f_hz, delay)[0]
    Acl, B, Ccl, D = closed_loop(body, K)
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    s = 2j * np.pi * f
    eye = np.eye(Acl.shape[0])
    X = np.linalg.solve(s[:, None, None] * eye - Acl, np.broadcast_to(B, (len(f),) + B.shape))
    return Ccl @ X + D


def noise_covariance(sigma_r: float) -> np.ndarray:
    """``diag(sigma_r^2, 1)`` (units of ``sigma2^2``, which cancels in the IP);
    ``sigma_r = inf`` gives ``diag(1, 0)``, ankle noise only."""
    if np.isinf(sigma_r):
        return np.diag([1.0, 0.0])
    return np.diag([float(sigma_r) ** 2, 1.0])


def delayed_responses(body: BodyParams, K, f_hz, delay: float) -> tuple[np.ndarray, np.ndarray]:
    """Responses of ``y = (-F_x, tau1)`` (App. 4, eq. 12) to the motor noise ``w`` and to the
    sensory noise ``n`` of the loop ``u = -K (x(t - delay) + n(t - delay))``.

    With ``e = exp(-i 2 pi f delay)`` (the exact delay) and ``M = s I - A + B K e``:
    the state is ``X = M^-1 (B W - B K e N)`` and the total joint torque
    ``tau = -K e (X + N) + W``, so ``y = C X + D tau`` gives
    ``H_w = (C - D K e) M^-1 B + D`` and ``H_n = -(C - D K e) M^-1 B K e - D K e``.

    Returns
    -------
    H_w : ndarray, shape (n_f, 2, 2)
    H_n : ndarray, shape (n_f, 2, 4)
        Columns: sensory noise on ``q1, q2, dq1, dq2``.
    """
    A, B = linearize(body)
    C, D = output_matrices(body)
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    s = 2j * np.pi * f
    Ke = np.asarray(K, dtype=float)[None] * np.exp(-s * float(delay))[:, None, None]
    MB = np.linalg.solve(s[:, None, None] * np.eye(4) - A + B @ Ke, np.broadcast_to(B, (len(f),) + B.shape))
    G = (C - D @ Ke) @ MB
    return G + D, -G @ Ke - D @ Ke


def sensory_response(body: BodyParams, K, f_hz, delay: float = 0.0) -> np.ndarray:
    """``H_n`` of :func:`delayed_responses`: the response of ``y`` to sensory noise, shape ``(n_f, 2, 4)``."""
    return delayed_responses(body, K, f_hz, delay)[1]


def co_spectrum(body: BodyParams, K, f_hz, sigma_r: float, feedback: Feedback | None = None) -> np.ndarray:
    """``Re[H Sigma H^*]`` per frequency, shape ``(n_f, 2, 2)``, in (y1, y2) order.

    With ``feedback`` (:class:`~dipbalance.core.delay.Feedback`) the delayed loop, plus
    ``Re[H_n Sigma_n H_n^*]`` of its sensory noise (``Sigma_n`` in units of ``sigma2^2``).
    """
    if feedback is None or feedback.is_default:
        H = frequency_response(body, K, f_hz)
        S = H @ noise_covariance(sigma_r) @ np.conj(np.swapaxes(H, 1, 2))
        return S.real
    Hw, Hn = delayed_responses(body, K, f_hz, feedback.delay)
    S = Hw @ noise_covariance(sigma_r) @ np.conj(np.swapaxes(Hw, 1, 2))
    if feedback.has_sensory:
        Sn = feedback.sensory_weights(f_hz)[:, None, :]
        S = S + (Hn * Sn) @ np.conj(np.swapaxes(Hn, 1, 2))
    return S.real


def _ip_from_y_cov(S) -> np.ndarray:
    # y1 ~ theta_F, y2 ~ CoP (both divided by m g, which cancels in the slope)
    return principal_slope_ip(S[..., 1, 1], S[..., 0, 0], S[..., 0, 1])


def ip_closed_form(body: BodyParams, K, f_hz, sigma_r: float, feedback: Feedback | None = None) -> np.ndarray:
    """IP height (m) at each frequency from the co-spectrum (App. 4, any ``sigma_r``;
    with ``feedback``, the delayed loop with sensory noise)."""
    return _ip_from_y_cov(co_spectrum(body, K, f_hz, sigma_r, feedback))


@dataclass(frozen=True)
class BandWeights:
    """Band-pass weights of :func:`dipbalance.closed_form.ip_band_weighted` on one frequency grid.

    Attributes
    ----------
    centers : ndarray, shape (n_bands,)
        Band centres (Hz).
    f : ndarray, shape (n_f,)
        Frequencies (Hz) at which ``H(i 2 pi f)`` is evaluated: the union of
        every band's integration grid ``fc +/- f_span`` (step ``df``).
    W : ndarray, shape (n_bands, n_f)
        ``|H_bp(f)|^4`` of each band's zero-lag Butterworth band-pass on its own
        grid, zero elsewhere, so that ``W @ X`` is the band integral of ``X``.
    """

    centers: np.ndarray
    f: np.ndarray
    W: np.ndarray


def window_kernel(x, fs: float, nperseg: int, window: str = "hann") -> np.ndarray:
    """``|W(x)|^2``, the squared magnitude of the DTFT ``W(x) = sum_n w_n e^{-j 2 pi x n / fs}`` of the Welch
    segment window (``scipy.signal.get_window(window, nperseg)``, periodic, as ``scipy.signal.welch``) at
    frequency offsets ``x`` (Hz)."""
    w = get_window(window, int(nperseg))
    _, h = freqz(w, 1, worN=np.abs(np.atleast_1d(np.asarray(x, dtype=float))), fs=fs)
    return np.abs(h) ** 2


def welch_weights(
    bins, fs: float, nperseg: int, window: str = "hann", df: float = 0.002, f_span: float = 2.0
) -> BandWeights:
    """Weights that make :func:`noise_components` give the expected Welch (cross-)spectrum at each bin.

    A Welch estimate at ``f_k`` has the expectation ``integral S(nu) |W(f_k - nu)|^2 dnu`` over all ``nu``
    (:func:`window_kernel`; the window's leakage). The co-spectrum of a real pair is even in ``nu``, so on
    ``nu > 0`` the weight of bin ``k`` is ``|W(f_k - nu)|^2 + |W(f_k + nu)|^2``, on the grid
    ``df, 2 df, ...`` up to ``max(bins) + f_span`` Hz (the Hann kernel's sidelobes fall as ``x^-6``: beyond
    ``f_span`` = 2 Hz, ten 0.2-Hz bins, they are negligible). The scale cancels in the IP ratio.
    """
    centers = np.asarray(bins, dtype=float)
    f = np.arange(df, centers.max() + f_span, df)
    W = np.stack(
        [window_kernel(f - c, fs, nperseg, window) + window_kernel(f + c, fs, nperseg, window) for c in centers]
    )
    W[np.abs(f[None, :] - centers[:, None]) > f_span] = 0.0
    return BandWeights(centers, f, W)


def band_weights(fs: float, settings, df: float = 0.002, f_span: float = 3.0) -> BandWeights:
    """Weights of every analysis band, as in :func:`~dipbalance.closed_form.ip_band_weighted`.

    Each band uses the grid ``np.arange(max(df, fc - f_span), fc + f_span, df)``
    and the weight ``|H_bp(f)|^4`` of :func:`dipbalance.ip.bandpass_sos`
    (forward-backward filtering squares the magnitude, the covariance squares
    it again; "Frequency-Dependence of the Intersection Point", App. 4). The
    band grids lie on one lattice of step ``df`` (band centres are multiples
    of it), so ``H`` is evaluated once on their union; otherwise on their
    concatenation.

    Parameters
    ----------
    fs : float
        Sampling rate of the simulated signals (Hz).
    settings : dipbalance.ip.IPSettings
        Band centres, width and filter order.
    df, f_span : float
        Integration step and half-span (Hz); defaults of ``ip_band_weighted``.

    Returns
    -------
    BandWeights
    """
    centers = settings.centers()
    grids, wgts = [], []
    for fc in centers:
        f = np.arange(max(df, fc - f_span), fc + f_span, df)
        sos = bandpass_sos(fc, settings.bandwidth, settings.filter_order, fs)
        _, h = sosfreqz(sos, worN=f, fs=fs)
        grids.append(f)
        wgts.append(np.abs(h) ** 4)
    keys = [np.rint(f / df).astype(np.int64) for f in grids]
    aligned = all(np.all(np.abs(f - k * df) <= 1e-9 * df) for f, k in zip(grids, keys))
    if aligned:
        uk = np.unique(np.concatenate(keys))
        f_eval = uk * df
        idx = [np.searchsorted(uk, k) for k in keys]
    else:
        f_eval = np.concatenate(grids)
        starts = np.cumsum([0] + [len(f) for f in grids])
        idx = [np.arange(s, s + len(f)) for s, f in zip(starts, grids)]
    W = np.zeros((len(centers), len(f_eval)))
    for b, (i, w) in enumerate(zip(idx, wgts)):
        W[b, i] = w
    return BandWeights(centers=np.asarray(centers, dtype=float), f=f_eval, W=W)


def noise_components(body: BodyParams, K, weights: BandWeights, delay: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Band-integrated co-spectra of the two noise inputs (App. 4, eq. 12).

    ``A_b = sum_f W_b(f) Re[h_1 h_1^*]`` and ``B_b = sum_f W_b(f) Re[h_2 h_2^*]``
    with ``h_j`` the j-th column (noise input ``w_j``: 1 ankle, 2 hip) of
    :func:`dipbalance.closed_form.frequency_response`. For uncorrelated noise
    with covariance ``diag(sigma_r^2, 1)`` (:func:`~dipbalance.closed_form.noise_covariance`)
    the band co-spectrum of ``(y1, y2) = (-F_x, tau1)`` is ``sigma_r^2 A_b + B_b``.
    With ``delay > 0`` (s), of the delayed loop (:func:`delayed_responses`).

    Returns
    -------
    A, B : ndarray, shape (n_bands, 2, 2)
    """
    return _input_components(weights, frequency_response(body, K, weights.f, delay))


def _input_components(weights: BandWeights, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Band integrals of ``Re[h_j h_j^*]`` for the two columns ``h_j`` of ``H`` (n_f, outputs, inputs)."""
    P = np.real(H[:, :, None, :] * np.conj(H[:, None, :, :]))  # (n_f, a, b, input)
    return _band_integral(weights, P[..., 0]), _band_integral(weights, P[..., 1])


def cospectrum(A: np.ndarray, B: np.ndarray, sigma_rs) -> np.ndarray:
    """The co-spectrum ``S = sigma_r^2 A + B`` of :func:`noise_components` per sigma_r, shape
    ``(n_sigma, n_bands, 2, 2)``; ``sigma_r = inf`` (ankle noise only) gives ``S = A``."""
    s = np.atleast_1d(np.asarray(sigma_rs, dtype=float))
    inf = np.isinf(s)
    a = np.where(inf, 1.0, np.where(inf, 0.0, s) ** 2)[:, None, None, None]
    b = np.where(inf, 0.0, 1.0)[:, None, None, None]
    return a * A[None] + b * B[None]


def ip_from_components(A: np.ndarray, B: np.ndarray, sigma_rs) -> np.ndarray:
    """IP height (m) per sigma_r and band from ``S = sigma_r^2 A + B`` (eq. 10 / App. 4).

    ``y1 = -F_x`` is proportional to theta_F and ``y2 = tau1`` to the CoP (both
    divided by ``m g``, which cancels in the slope), so the IP is
    :func:`dipbalance.ip.principal_slope_ip` of ``(S_22, S_11, S_12)`` of :func:`cospectrum`
    (the ``bpf_pca`` / ``cpsd_pca`` rule of :mod:`dipbalance.core.definitions`).

    Returns
    -------
    ndarray, shape (n_sigma, n_bands)
    """
    return _ip_from_y_cov(cospectrum(A, B, sigma_rs))


def ip_band_weighted_discrete(
    body: BodyParams, K, sigma_r: float, fs: float, weights: BandWeights, delay: int = 0
) -> np.ndarray:
    """Band-weighted IP height (m, App. 4) of the loop the simulation runs: the z-domain response of the
    semi-implicit Euler step with a feedback delay of ``delay`` whole samples
    (:func:`dipbalance.core.stability.discrete_frequency_response`) in place of the continuous one with the
    exact delay; motor noise only. The Monte Carlo mean of the filter estimator near the delay margin
    follows this one (tests/test_discrete_margin.py)."""
    H = discrete_frequency_response(body, K, weights.f, fs, delay)
    return ip_from_components(*_input_components(weights, H), [sigma_r])[0]


def _band_integral(weights: BandWeights, P: np.ndarray) -> np.ndarray:
    """``sum_f W_b(f) P(f)`` for ``P`` of shape ``(n_f, 2, 2)`` -> ``(n_bands, 2, 2)``."""
    return (weights.W @ P.reshape(len(weights.f), 4)).reshape(-1, 2, 2)


def sensory_components(body: BodyParams, K, weights: BandWeights, feedback: Feedback) -> np.ndarray:
    """Band-integrated co-spectrum of the sensory noise, ``sum_f W_b(f) Re[H_n Sigma_n H_n^*]``,
    shape ``(n_bands, 2, 2)``, in the units of :func:`noise_components` (``sigma2^2``)."""
    Hn = sensory_response(body, K, weights.f, feedback.delay)
    Sn = feedback.sensory_weights(weights.f)[:, None, :]
    return _band_integral(weights, ((Hn * Sn) @ np.conj(np.swapaxes(Hn, 1, 2))).real)


@dataclass(frozen=True)
class LoopComponents:
    """Band-integrated co-spectra of every noise input of one (delayed) loop.

    Attributes
    ----------
    A, B : ndarray, shape (n_bands, 2, 2)
        Ankle and hip motor noise, as :func:`noise_components` (units of ``sigma2^2``).
    sensory : dict
        Per sensory-noise kind, shape ``(4, n_bands, 2, 2)``: the co-spectrum of
        sensory noise on one state (``q1, q2, dq1, dq2``) with per-sample SD
        equal to ``sigma2``; a level with SDs ``sd`` adds ``sum_i (sd_i / sigma2)^2``
        times entry ``i`` (:meth:`combined`).
    """

    A: np.ndarray
    B: np.ndarray
    sensory: dict

    def combined(self, feedback: Feedback) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B + sensory)``: the band co-spectrum ``sigma_r^2 A + B`` of the loop with ``feedback``."""
        if not feedback.has_sensory:
            return self.A, self.B
        c = (np.asarray(feedback.sensory_sd) / float(feedback.sigma2)) ** 2
        return self.A, self.B + np.tensordot(c, self.sensory[feedback.kind], axes=1)


def loop_components(
    body: BodyParams, K, weights: BandWeights, delay: float = 0.0, fs: float = 1000.0, kinds=("white", "random_walk")
) -> LoopComponents:
    """:class:`LoopComponents` of the loop ``u = -K (x(t - delay) + n(t - delay))`` from one frequency
    response (:func:`delayed_responses`); the sensory spectra of ``kinds`` use ``fs``
    (:func:`dipbalance.core.delay.sensory_psd_factor`)."""
    Hw, Hn = delayed_responses(body, K, weights.f, delay)
    A, B = _input_components(weights, Hw)
    P = np.real(Hn[:, :, None, :] * np.conj(Hn[:, None, :, :]))  # (n_f, a, b, state)
    nf = len(weights.f)
    sens = {}
    for kind in kinds:
        F = sensory_psd_factor(weights.f, kind, fs)[:, None, None, :]
        sens[kind] = np.moveaxis((weights.W @ (P * F).reshape(nf, 16)).reshape(-1, 2, 2, 4), -1, 0)
    return LoopComponents(A, B, sens)


def feedback_components(
    body: BodyParams, K, weights: BandWeights, feedback: Feedback | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of :func:`noise_components` for the loop with ``feedback``, the sensory
    co-spectrum (:func:`sensory_components`, independent of ``sigma_r``) added to ``B``:
    the band co-spectrum is again ``sigma_r^2 A + B``, for :func:`ip_from_components`
    at finite ``sigma_r`` (its ``sigma_r = inf`` would drop the sensory noise)."""
    if feedback is None or feedback.is_default:
        return noise_components(body, K, weights)
    return loop_components(body, K, weights, feedback.delay, feedback.fs, (feedback.kind,)).combined(feedback)


def ip_band_weighted(
    body: BodyParams,
    K,
    sigma_r: float,
    fs: float,
    settings: IPSettings = IPSettings(),
    weights: BandWeights | None = None,
    feedback: Feedback | None = None,
) -> np.ndarray:
    """IP height (m) per analysis band: the quantity the time-domain estimator
    measures, for long records.

    The co-spectrum is weighted by ``|H_bp(f)|^4`` of the same zero-lag
    (forward-backward) Butterworth band-pass and integrated over
    ``fc +/- f_span`` Hz on a grid of ``df`` Hz before the eigenvector is taken
    (:func:`band_weights`, :func:`noise_components`, :func:`ip_from_components`):
    the weights of :func:`band_weights` for ``fs`` and ``settings`` (3 Hz, 0.002 Hz),
    or ``weights`` precomputed (shared between sets, or on another integration grid).

    Not modelled: the finite record. With the paper's Hamming window (end
    values 0.08) on 50-s records, the band-pass start/stop transients leak
    broadband theta_F variance into the lowest bands, so the simulated mean
    falls below this curve there (tests/test_closed_form.py measures it);
    with a Hann window, or longer records, the two agree.

    With ``feedback`` (:class:`~dipbalance.core.delay.Feedback`): the delayed loop
    with its sensory noise (:func:`feedback_components`; finite ``sigma_r``).
    """
    w = weights if weights is not None else band_weights(fs, settings)
    if feedback is not None and not feedback.is_default:
        return ip_from_components(*feedback_components(body, K, w, feedback), [sigma_r])[0]
    return ip_from_components(*noise_components(body, K, w), [sigma_r])[0]


def ip_single_closed_form(sip: SingleParams, f_hz) -> np.ndarray:
    """Single inverted pendulum, Appendix 1: ``IP(Omega) = (j' Omega^2 + m g c) / (m c Omega^2)``.

    Independent of the controller: linearised, CoP and theta_F are both
    proportional to ``q``, so they are in phase at every frequency.
    """
    om2 = (2 * np.pi * np.asarray(f_hz, dtype=float)) ** 2
    return (sip.j_pivot * om2 + sip.m * sip.g * sip.c) / (sip.m * sip.c * om2)
