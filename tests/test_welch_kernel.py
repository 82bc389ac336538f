"""The Welch estimator's window kernel in the closed form: Parseval, and the exact expectation of a windowed
periodogram of an AR(1) process (from its autocovariance) against the kernel-weighted spectrum."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import get_window

from dipbalance.core.closed_form import welch_weights, window_kernel

FS, NPER = 100.0, 512
BINS = np.fft.rfftfreq(2 * NPER, 1 / FS)[5:82]  # 0.488 ... 7.91 Hz, the human data's bins


def test_window_kernel_obeys_parseval():
    w = get_window("hann", NPER)
    x = np.linspace(-FS / 2, FS / 2, 400001)
    assert np.trapezoid(window_kernel(x, FS, NPER), x) == pytest.approx(FS * np.sum(w**2), rel=1e-6)


def test_kernel_weighted_spectrum_is_the_expected_windowed_periodogram():
    """AR(1), a = 0.97: E|sum_n w_n x_n e^{-j w n}|^2 = sum_tau r(tau) c_w(tau) e^{-j w tau} exactly; the kernel
    weights give it up to one constant (the scale cancels in the IP); the pointwise spectrum does not."""
    a = 0.97
    w = get_window("hann", NPER)
    tau = np.arange(-(NPER - 1), NPER)
    r = a ** np.abs(tau) / (1 - a * a)
    c = np.correlate(w, w, mode="full")  # c_w(tau), tau = -(N-1) ... N-1
    expected = np.real(np.exp(-2j * np.pi * np.outer(BINS, tau) / FS) @ (r * c))
    ww = welch_weights(BINS, FS, NPER)
    S = 1.0 / np.abs(1 - a * np.exp(-2j * np.pi * ww.f / FS)) ** 2  # spectrum of the AR(1), per unit of FS
    ratio = (ww.W @ S) / expected
    assert np.ptp(ratio) / ratio.mean() < 5e-5  # (without the negative-frequency fold: 1.9e-4)
    point = (1.0 / np.abs(1 - a * np.exp(-2j * np.pi * BINS / FS)) ** 2) / expected
    assert np.ptp(point) / point.mean() > 0.02  # leakage matters at the lowest bins
