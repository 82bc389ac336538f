"""Frequency layouts: the analysis bands (0.2-Hz bands, 0.5-7.9 Hz), the comparison windows and the
bins and settings of the co-spectral estimator (:mod:`dipbalance.core.spectral`).

numpy only: the workflow validates the config with these before any job runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np

__all__ = ["band_centers", "window_mask", "SpectralSettings", "METHODS"]

#: IP from the co-spectrum: principal eigenvector (total least squares) or regression of CoP on theta_F.
METHODS = ("tls", "regression")


def band_centers(f_min: float = 0.5, f_max: float = 7.9, f_step: float = 0.2) -> np.ndarray:
    """Band centres in Hz, rounded to 1e-9 so that they compare exactly with
    config and human-data values (paper: 38 bands, 0.5 ... 7.9 Hz)."""
    n = int(round((f_max - f_min) / f_step)) + 1
    return np.round(f_min + f_step * np.arange(n), 9)


def window_mask(centers, lo: float, hi: float) -> np.ndarray:
    """Bands whose centre lies strictly inside ``(lo, hi)`` Hz
    (1.2-2.6 Hz -> 1.3 ... 2.5, N = 7; 3-8 Hz -> 3.1 ... 7.9, N = 25)."""
    c = np.asarray(centers, dtype=float)
    eps = 1e-9
    return (c > lo + eps) & (c < hi - eps)


@dataclass(frozen=True)
class SpectralSettings:
    """Settings of the co-spectral estimator (config ``analysis.spectral``).

    Attributes
    ----------
    fs : float
        Rate (Hz) the records are resampled to before the spectra; 100 Hz in the source.
    window_s : float
        Welch segment length (s); 5.12 s (512 samples at 100 Hz) in the source.
    overlap : float
        Fraction of a segment shared with the next; 0.5.
    nfft_factor : int
        FFT length as a multiple of the segment length (zero padding); 2.
    method : {"tls", "regression"}
        Principal eigenvector of ``Re G_yy`` or ``Re G_thetaP / G_thetatheta``.
    f_min, f_max : float
        Bins kept (Hz): 0.45-7.95 keeps the 77 bins 0.488 ... 7.910 Hz of the human data.
    """

    fs: float = 100.0
    window_s: float = 5.12
    overlap: float = 0.5
    nfft_factor: int = 2
    method: str = "tls"
    f_min: float = 0.45
    f_max: float = 7.95

    @classmethod
    def from_config(cls, spectral: Mapping) -> SpectralSettings:
        """The settings in the config's ``analysis.spectral`` mapping (other keys are ignored; every
        field is required: the schema holds the defaults)."""
        return cls(**{f.name: spectral[f.name] for f in fields(cls)})

    def segment(self) -> tuple[int, int, int]:
        """``(nperseg, noverlap, nfft)`` in samples at :attr:`fs`."""
        nper = int(round(self.window_s * self.fs))
        return nper, int(round(self.overlap * nper)), int(self.nfft_factor) * nper

    def bins(self) -> np.ndarray:
        """The kept bin frequencies (Hz)."""
        nper, _, nfft = self.segment()
        f = np.fft.rfftfreq(nfft, 1.0 / self.fs)
        return f[(f >= self.f_min) & (f <= self.f_max)]
