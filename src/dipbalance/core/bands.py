"""Frequency layouts and estimator settings: the analysis bands (0.2-Hz bands, 0.5-7.9 Hz) and the
band-pass estimator's settings (:class:`IPSettings`, :mod:`dipbalance.core.ip`), the comparison windows,
the bins and settings of the co-spectral estimator (:mod:`dipbalance.core.spectral`), those of the
recording estimator (:class:`RecordingSettings`, :mod:`dipbalance.core.recordings`) with the length a
record needs for it (:meth:`RecordingSettings.check_length`) and the source's MATLAB trimming it rests on,
and the names of the field's six IP definitions (:data:`DEFINITIONS`, computed by
:mod:`dipbalance.core.definitions`).

numpy only: the workflow validates the config with these at every start, before any job runs, and
importing scipy.signal would lengthen each start (docs/speed.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from .errors import RecordingError

__all__ = [
    "band_centers",
    "window_mask",
    "IPSettings",
    "SpectralSettings",
    "RecordingSettings",
    "DEFINITIONS",
    "CROSS_SPECTRAL",
    "BAND_PASS",
    "NO_CLOSED_FORM",
    "check_definition",
    "SOURCE_BANDS",
    "DETRENDS",
    "LEGS",
    "matlab_round",
    "matlab_trim",
]

#: The field's six IP definitions (Sugimoto-Dimitrova et al., submitted; rikasd/zIP_methods,
#: ``zIP/getZIPfromData.m``), each computed with its goodness of fit by :mod:`dipbalance.core.definitions`:
#: four from the cross-spectral matrix of ``[theta_F, CoP]``, two from its band-passed signals.
DEFINITIONS = ("cpsd_gain", "cpsd_sdratio", "cpsd_geom", "cpsd_pca", "bpf_geom", "bpf_pca")
CROSS_SPECTRAL = DEFINITIONS[:4]
BAND_PASS = DEFINITIONS[4:]
#: Definitions whose expectation has no closed form in this project's curve model, and why
#: (:class:`dipbalance.fit.model.Layout` raises it; the config check names it before any job runs).
NO_CLOSED_FORM = {
    "cpsd_gain": (
        "its |G_thetaP| needs the quadrature spectrum Im G_thetaP, and the curve model's noise components are "
        "co-spectra (Re, App. 4)"
    ),
}


def check_definition(value, key: str, allowed=DEFINITIONS) -> str:
    """``value`` if it is one of ``allowed`` (default the six :data:`DEFINITIONS`), else ValueError naming
    ``key``, the value and the allowed names."""
    if value not in allowed:
        raise ValueError(f"{key}: {value!r} is not one of {list(allowed)}")
    return value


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
    f_min, f_max : float
        Bins kept (Hz): 0.45-7.95 keeps the 77 bins 0.488 ... 7.910 Hz of the human data (at 100 Hz the
        first five bins, 0-0.39 Hz, are dropped, as rikasd/zIP_methods does).

    Which of the four cross-spectral definitions reads the IP from these spectra is not a field: it is
    config ``analysis.spectral.estimator`` for the simulated sets, a human group's ``estimator`` for its fit,
    ``recordings.estimator.estimator`` for recordings.
    """

    fs: float = 100.0
    window_s: float = 5.12
    overlap: float = 0.5
    nfft_factor: int = 2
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


@dataclass(frozen=True)
class IPSettings:
    """Analysis settings (config ``analysis``).

    Attributes
    ----------
    f_min, f_max, f_step : float
        Band centres ``f_min, f_min + f_step, ..., f_max`` (Hz); paper: 0.5 to 7.9 by 0.2.
    bandwidth : float
        Width of each band (Hz); band edges ``fc -/+ bandwidth / 2``; paper: 0.2.
    filter_order : int
        Order ``N`` passed to ``scipy.signal.butter(N, [lo, hi], 'bandpass')``; paper: 2.
    window : {"hamming", "hann", "none"}
        Window over the whole record; paper: Hamming.
    """

    f_min: float = 0.5
    f_max: float = 7.9
    f_step: float = 0.2
    bandwidth: float = 0.2
    filter_order: int = 2
    window: str = "hamming"

    def centers(self) -> np.ndarray:
        return band_centers(self.f_min, self.f_max, self.f_step)

    @classmethod
    def from_config(cls, analysis: Mapping) -> IPSettings:
        """The settings in the config's ``analysis`` mapping (other keys are ignored; every field is
        required: the schema holds the defaults)."""
        return cls(**{f.name: analysis[f.name] for f in fields(cls)})


def matlab_round(x: float) -> int:
    """MATLAB's ``round``: halves away from zero (Python's ``round`` goes to even)."""
    return int(np.sign(x) * np.floor(abs(x) + 0.5))


def matlab_trim(n: int, fraction: float) -> slice:
    """The 0-based slice of MATLAB's ``i0:(N - i0)`` (1-based, inclusive), ``i0 = round(fraction N)``.

    ``i0 = 0`` (MATLAB would fail on index 0) keeps the whole record. ``N = 100, fraction = 0.06``:
    ``i0 = 6``, MATLAB samples 6 ... 94, i.e. ``slice(5, 94)`` (89 samples).
    """
    i0 = matlab_round(fraction * n)
    if i0 == 0:
        return slice(0, n)
    return slice(i0 - 1, n - i0)


DETRENDS = ("none", "mean", "linear")
LEGS = ("each", "sum")
#: The bands of the post-stroke analysis: 1.0 ... 6.0 Hz by 0.5, 0.5 Hz wide, order 2, rectangular window.
SOURCE_BANDS = IPSettings(f_min=1.0, f_max=6.0, f_step=0.5, bandwidth=0.5, filter_order=2, window="none")


@dataclass(frozen=True)
class RecordingSettings:
    """Settings of the recording estimator; the defaults are the post-stroke analysis' exactly.

    Attributes
    ----------
    estimator : str
        One of the six :data:`DEFINITIONS`: ``bpf_geom`` (the source's, cov(theta_F, CoP) / var(theta_F) of each
        band-passed record) or ``bpf_pca`` (the principal axis, eq. 10) on the band-pass filter of
        :mod:`dipbalance.core.recordings`, or a ``cpsd_*`` definition on the co-spectral estimator's spectra
        (:mod:`dipbalance.core.spectral` with ``spectral``).
    bands : IPSettings
        Band centres ``f_min ... f_max`` by ``f_step`` (1.0 ... 6.0 by 0.5 Hz, 11 bands), ``bandwidth``
        (0.5 Hz), ``filter_order`` (2, passed to ``scipy.signal.butter``) and the ``window`` over the
        whole record (``"none"``: rectangular), as the simulated study's :class:`~dipbalance.core.ip.IPSettings`.
    padlen : {"matlab", "scipy"}
        ``filtfilt`` pad length: MATLAB's ``3 (max(len a, len b) - 1)`` or scipy's default.
    detrend : {"none", "mean", "linear"}
        Applied to theta_F and CoP before the window: mean.
    demean_fx : bool
        Remove the mean of ``Fx`` before ``theta_F = -Fx / Fz``: True.
    trim_fraction : float
        ``i0 = round(trim_fraction N)`` samples dropped at each end after filtering: 0.06.
    com_height_factor : float
        CoM height = factor x subject height: 0.56.
    legs : {"each", "sum"}
        Each leg on its own (the source) or both summed into one foot force.
    min_cycles : float
        A record must keep at least this many cycles of its lowest band's lower edge after trimming.
    spectral : SpectralSettings
        Settings of the co-spectral estimator (the ``cpsd_*`` definitions).
    min_gof : float or None
        A leg-record's frequency whose goodness of fit (the definition's, :mod:`dipbalance.core.definitions`)
        is below this is masked (excluded from the group curve and the fits); None: nothing is masked (the
        default; 0.8 with ``bpf_pca`` is the variance-accounted-for rule attributed to the post-stroke study, which
        its public code does not apply).
    """

    estimator: str = "bpf_geom"
    bands: IPSettings = field(default_factory=lambda: SOURCE_BANDS)
    padlen: str = "matlab"
    detrend: str = "mean"
    demean_fx: bool = True
    trim_fraction: float = 0.06
    com_height_factor: float = 0.56
    legs: str = "each"
    min_cycles: float = 5.0
    spectral: SpectralSettings = field(default_factory=SpectralSettings)
    min_gof: float | None = None

    def __post_init__(self):
        for name, allowed in (
            ("estimator", DEFINITIONS),
            ("detrend", DETRENDS),
            ("legs", LEGS),
            ("padlen", ("matlab", "scipy")),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"recordings.{name}: {getattr(self, name)!r} is not one of {list(allowed)}")
        if not (0 <= self.trim_fraction < 0.5):
            raise ValueError(f"recordings.trim_fraction: {self.trim_fraction!r}; allowed: 0 <= value < 0.5")
        if not (0 < self.bands.bandwidth / 2 < self.bands.f_min):
            raise ValueError(f"recordings.bands.bandwidth: {self.bands.bandwidth!r}; allowed: 0 < bandwidth < 2 f_min")
        if self.min_gof is not None and not (0 < self.min_gof <= 1):
            raise ValueError(f"recordings.min_gof: {self.min_gof!r}; allowed: null or 0 < value <= 1")
        if self.min_gof is not None and self.estimator == "cpsd_sdratio":
            raise ValueError(
                f"recordings.min_gof: {self.min_gof!r} needs a goodness of fit, and estimator 'cpsd_sdratio' has "
                "none (rikasd/zIP_methods defines none for it); allowed with it: null"
            )

    def centers(self) -> np.ndarray:
        """Band centres (Hz)."""
        return self.bands.centers()

    def filter_padlen(self) -> int:
        """``filtfilt``'s pad length for the bands' Butterworth band-pass of order ``N``, whose ``b`` and ``a``
        have ``2 N + 1`` coefficients each: MATLAB's ``3 (2 N + 1 - 1)`` or scipy's default ``3 (2 N + 1)``."""
        n_coef = 2 * self.bands.filter_order + 1
        return 3 * (n_coef - 1) if self.padlen == "matlab" else 3 * n_coef

    def check_length(self, n: int, fs: float) -> None:
        """Raise :class:`~dipbalance.core.errors.RecordingError` unless a record of ``n`` samples at ``fs`` Hz
        keeps ``min_cycles`` cycles of the lowest band's lower edge after trimming (:func:`matlab_trim`) and is
        longer than the filter's pad (:meth:`filter_padlen`): the band-pass estimator's requirement, checked by
        the estimator and, from the record's length and rate alone, before any job runs."""
        kept = matlab_trim(n, self.trim_fraction)
        n_kept = kept.stop - kept.start
        f_low = float(self.centers()[0]) - self.bands.bandwidth / 2
        need = int(np.ceil(self.min_cycles * fs / f_low))
        pad = self.filter_padlen()
        if n <= pad or n_kept < need:
            raise RecordingError(
                f"{n} samples ({n / fs:g} s at {fs:g} Hz) keep {n_kept} after trimming; the lowest band "
                f"({f_low:g} Hz) needs at least {need} ({self.min_cycles:g} cycles) and the filter more than {pad}"
            )

    @classmethod
    def from_config(cls, section: Mapping) -> RecordingSettings:
        """From a validated config mapping (keys of this class; ``bands`` and ``spectral`` mappings)."""
        nested = {"bands": IPSettings, "spectral": SpectralSettings}
        kw = {f.name: section[f.name] for f in fields(cls) if f.name in section and f.name not in nested}
        for key, kind in nested.items():
            if key in section:
                kw[key] = kind.from_config(section[key])
        return cls(**kw)
