"""The public API, ``import dipbalance as db``: force-plate recordings in, intersection-point (IP) curves out,
the closed form of the model and its fit to a curve, in the field's words.

- :func:`read_recording` -- one force-plate file (text, Parquet, C3D), checked as the workflow checks it;
- :func:`ip_curve` -- the IP ratio per frequency of records or arrays by one of the field's six
  definitions (:data:`METHODS`), each record's and the group's (3-SD exclusion), as the workflow's rule
  ``recording_ip`` computes it (:class:`IPCurve`);
- :func:`predict_ip` -- the closed-form IP ratio of the double inverted pendulum under LQR
  (Shiozawa et al. 2021, App. 4; ``R = alpha [[beta, omega], [omega, 1/beta]]``, optionally a feedback delay);
- :func:`fit_ip_curve` -- the recordings' controller fit (beta, sigma_r and omega, or beta and sigma_r) of a
  curve, as the workflow's rule ``recording_fit``;
- :func:`body_from_mass_height` -- a person's lumped body (de Leva 1996) and CoM height.

Units are SI: forces in N, CoP and heights in m, rates in Hz. The foot force's sign is chosen by name:
``fap`` is the anterior-posterior shear of the plate files (``Fx = -Fap``), ``fx`` the horizontal foot force of
the paper. A value that cannot be right (a CoP or a height not in metres, a NaN sample, signals of different
lengths, an unknown method or setting) is one :class:`~dipbalance.core.errors.RecordingError` or
:class:`~dipbalance.core.errors.ConfigError` naming it and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import pandas as pd

from .core.bands import DEFINITIONS, RecordingSettings
from .core.delay import Feedback
from .core.errors import ConfigError, RecordingError
from .core.recordings import RecordIP, group_curve, record_ip, sum_legs
from .fit.controller import LQR, DelayedLQR, LoopCache
from .fit.model import CurveModel, FitGrid, Layout
from .fit.recordings import SOURCE_ALPHA, SOURCE_GRID, FitSettings, GroupBody, fit_group
from .recordings_io import (
    C3DLeg,
    LegColumns,
    Record,
    RecordEntry,
    RecordingSource,
    check_signals,
    implausible,
    read_legs,
)

__all__ = [
    "METHODS",
    "IPCurve",
    "read_recording",
    "ip_curve",
    "predict_ip",
    "fit_ip_curve",
    "body_from_mass_height",
    "leg_signals",
    "leg_estimates",
]

#: The field's six IP definitions (:mod:`dipbalance.core.definitions`): four read from the cross-spectral
#: matrix of ``[theta_F, CoP]`` (``cpsd_*``), two from its band-passed signals (``bpf_*``).
METHODS = DEFINITIONS

#: The columns of :meth:`IPCurve.table` (one row per record, leg and frequency).
TABLE_COLUMNS = ["record", "subject", "leg", "f_hz", "ip_ratio", "ip_m", "gof", "masked", "excluded"]


def _columns(legs, columns, fmt: str) -> dict:
    if columns is None:
        if fmt == "c3d":
            return {leg: C3DLeg(k + 1) for k, leg in enumerate(legs)}
        return {leg: LegColumns(f"{leg} Fap (N)", f"{leg} Fvert (N)", f"{leg} CPap (m)") for leg in legs}
    kind = C3DLeg if fmt == "c3d" else LegColumns
    try:
        return {leg: v if isinstance(v, kind) else kind(**v) for leg, v in columns.items()}
    except TypeError as e:
        keys = [f.name for f in fields(kind)]
        raise ConfigError(f"columns: {dict(columns)!r} ({e}); each leg needs a mapping with {keys}") from None


def read_recording(path, format="text", legs=("left", "right"), columns=None, time="time (s)", height=None):
    """Read and check one force-plate recording, as the workflow reads each record of a group.

    Parameters
    ----------
    path : str or Path
        The file.
    format : {"text", "parquet", "c3d"}
        Text: one header line, tab- or comma-separated; Parquet; C3D (its force platforms, ezc3d).
    legs : sequence of str
        The legs' names. Without ``columns``, text and Parquet files hold ``"<leg> Fap (N)"``,
        ``"<leg> Fvert (N)"`` and ``"<leg> CPap (m)"`` per leg, C3D files one platform per leg in this order.
    columns : mapping, optional
        Leg -> ``{"fap": ..., "fvert": ..., "cop": ...}`` column names (text, Parquet; ``Fap`` the
        anterior-posterior shear, so ``Fx = -Fap``), or ``{"platform": 1, "ap_axis": "y", "ap_sign": 1}`` (C3D).
    time : str
        Time column (s) of text and Parquet files.
    height : float, optional
        The subject's height (m); else give it to :func:`ip_curve`.

    Returns
    -------
    Record
        :class:`~dipbalance.recordings_io.Record`: ``fs`` (Hz) and ``legs`` ``{leg: (fap, fvert, cop)}``.

    Raises
    ------
    RecordingError
        One line naming the file (and the line and time of a bad sample) and what is allowed.

    Examples
    --------
    >>> import tempfile, numpy as np, dipbalance as db
    >>> t = np.arange(3000) / 100.0
    >>> path = Path(tempfile.mkdtemp()) / "subject1.txt"
    >>> rows = [f"{x:.2f}\\t{np.sin(x):.4f}\\t700\\t{0.2 + 0.01 * np.sin(x):.5f}" for x in t]
    >>> _ = path.write_text("time (s)\\tleft Fap (N)\\tleft Fvert (N)\\tleft CPap (m)\\n" + "\\n".join(rows))
    >>> rec = db.read_recording(path, legs=["left"], height=1.7)
    >>> rec.fs, sorted(rec.legs)
    (100.0, ['left'])
    """
    try:
        source = RecordingSource(format, _columns(legs, columns, format), time)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    fs, signals = read_legs(path, source)
    h = math.nan if height is None else _height(str(path), "height", height)
    return Record(RecordEntry(str(path), Path(path).stem, "0", h), fs, signals)


def _height(name: str, kind: str, value) -> float:
    why = implausible("height" if kind == "height" else "CoM height", float(value))
    if why:
        raise RecordingError(f"recording {name}: {kind} {float(value):g}, which {why}")
    return float(value)


def _settings(method: str, overrides: Mapping) -> RecordingSettings:
    """:class:`~dipbalance.core.bands.RecordingSettings` with the definition ``method`` and the fields of
    ``overrides`` (``bands`` and ``spectral`` as mappings of their fields)."""
    if method not in METHODS:
        raise ConfigError(f"method: {method!r} is not one of {list(METHODS)}")
    allowed = [f.name for f in fields(RecordingSettings) if f.name not in ("estimator", "legs")]
    bad = sorted(set(overrides) - set(allowed))
    if bad:
        raise ConfigError(f"ip_curve: no setting {bad}; settings: {allowed}")
    kw = dict(overrides)
    for key in ("bands", "spectral"):
        if isinstance(kw.get(key), Mapping):
            kw[key] = replace(getattr(RecordingSettings(), key), **kw[key])
    try:
        return RecordingSettings(estimator=method, **kw)
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e)) from None


def _pick(signals: Mapping, names: tuple, name: str):
    given = [n for n in names if n in signals]
    if len(given) != 1:
        raise ConfigError(f"recording {name}: signals {sorted(signals)}; give exactly one of {list(names)}")
    return given[0], np.asarray(signals[given[0]], dtype=float)


def _from_arrays(signals: Mapping, k: int, fs) -> Record:
    """A :class:`Record` of one leg's arrays ``{fap | fx, fvert | fz, cop}`` (``Fx = -Fap``), checked."""
    name = str(signals.get("name", f"arrays[{k}]"))
    unknown = sorted(set(signals) - {"fap", "fx", "fvert", "fz", "cop", "name", "subject"})
    if unknown:
        raise ConfigError(f"recording {name}: no signal {unknown}; signals: fap or fx, fvert or fz, cop")
    kind, force = _pick(signals, ("fap", "fx"), name)
    _, fvert = _pick(signals, ("fvert", "fz"), name)
    _, cop = _pick(signals, ("cop",), name)
    legs = {"leg": (force if kind == "fap" else -force, fvert, cop)}
    check_signals(name, legs)
    if fs is None or not (math.isfinite(float(fs)) and float(fs) > 0):
        raise ConfigError(f"recording {name}: fs {fs!r}; arrays need their sampling rate fs > 0 (Hz)")
    return Record(RecordEntry(name, str(signals.get("subject", name)), "0", math.nan), float(fs), legs)


def leg_signals(record: Record, legs: Sequence[str], settings: RecordingSettings) -> list[tuple]:
    """``(leg, fap, fvert, cop)`` of each analysed leg of a record (or of their sum, ``settings.legs``)."""
    missing = [leg for leg in legs if leg not in record.legs]
    if missing:
        raise RecordingError(f"recording {record.entry.path}: no leg {missing}; legs read: {sorted(record.legs)}")
    if settings.legs == "sum":
        parts = [record.legs[leg] for leg in legs]
        return [("sum", *sum_legs(*(np.stack([p[i] for p in parts]) for i in range(3))))]
    return [(leg, *record.legs[leg]) for leg in legs]


def leg_estimates(record: Record, legs: Sequence[str], settings: RecordingSettings) -> list[tuple[str, RecordIP]]:
    """``(leg, RecordIP)`` of each analysed leg of a record (:func:`leg_signals`,
    :func:`~dipbalance.core.recordings.record_ip` with the record's rate and height): the estimate of the
    workflow's rule ``recording_ip`` and of :func:`ip_curve`; an error names the file and the leg."""
    out = []
    for leg, fap, fvert, cop in leg_signals(record, legs, settings):
        try:
            out.append((leg, record_ip(fap, fvert, cop, record.fs, record.entry.height_m, settings)))
        except RecordingError as err:
            raise RecordingError(f"recording {record.entry.path}, leg {leg!r}: {err}") from None
    return out


@dataclass(frozen=True)
class IPCurve:
    """IP curves of records (:func:`ip_curve`): each leg-record's and the group's.

    Attributes
    ----------
    f_hz : ndarray, shape (n_f,)
        Band centres (``bpf_*``) or co-spectral bins (``cpsd_*``), Hz.
    ip_ratio, sd : ndarray, shape (n_f,)
        The group's mean IP height / CoM height and its SD (``ddof = 1``) over the leg-records kept at each
        frequency (masked values and those more than 3 SD from the first mean excluded).
    n : ndarray of int, shape (n_f,)
        Leg-records kept per frequency.
    record_ip_ratio, record_gof : ndarray, shape (n_records, n_f)
        Each leg-record's IP ratio and the definition's goodness of fit (NaN for ``cpsd_sdratio``).
    masked, excluded : ndarray of bool, shape (n_records, n_f)
        Goodness of fit below ``min_gof``; masked or outside the 3-SD rule.
    record, subject, leg : tuple of str
        Each leg-record's file name (without its suffix), subject and leg.
    com_height : ndarray, shape (n_records,)
        Each leg-record's CoM height (m) the IP was divided by.
    method : str
        The definition (:data:`METHODS`).
    """

    f_hz: np.ndarray
    ip_ratio: np.ndarray
    sd: np.ndarray
    n: np.ndarray
    record_ip_ratio: np.ndarray
    record_gof: np.ndarray
    masked: np.ndarray
    excluded: np.ndarray
    record: tuple
    subject: tuple
    leg: tuple
    com_height: np.ndarray
    method: str

    @property
    def record_ip_m(self) -> np.ndarray:
        """Each leg-record's IP height (m)."""
        return self.record_ip_ratio * self.com_height[:, None]

    @property
    def ip_m(self) -> np.ndarray:
        """The mean IP height (m) of the kept leg-records per frequency."""
        return np.nanmean(np.where(self.excluded, np.nan, self.record_ip_m), axis=0)

    @property
    def gof(self) -> np.ndarray:
        """The mean goodness of fit of the kept leg-records per frequency."""
        kept = np.where(self.excluded, np.nan, self.record_gof)
        return np.full(len(self.f_hz), np.nan) if np.isnan(kept).all() else np.nanmean(kept, axis=0)

    def table(self) -> pd.DataFrame:
        """One row per leg-record and frequency: :data:`TABLE_COLUMNS`."""
        n_rec, n_f = self.record_ip_ratio.shape
        rep = {k: np.repeat(np.asarray(getattr(self, k), dtype=object), n_f) for k in ("record", "subject", "leg")}
        values = dict(ip_ratio=self.record_ip_ratio, ip_m=self.record_ip_m, gof=self.record_gof)
        flags = dict(masked=self.masked, excluded=self.excluded)
        cols = rep | {"f_hz": np.tile(self.f_hz, n_rec)} | {k: v.ravel() for k, v in (values | flags).items()}
        return pd.DataFrame(cols)[TABLE_COLUMNS]

    @classmethod
    def combine(cls, curves: Sequence[IPCurve]) -> IPCurve:
        """One curve of the leg-records of ``curves`` (of one method and frequencies), the group's mean, SD and
        exclusion computed again over all of them, as :func:`ip_curve` of all their records at once."""
        first = curves[0]
        if any(c.method != first.method or not np.array_equal(c.f_hz, first.f_hz) for c in curves):
            raise ConfigError("IPCurve.combine: curves of different methods or frequencies")
        est = [
            RecordIP(first.f_hz, r, q, m, h)
            for c in curves
            for r, q, m, h in zip(c.record_ip_ratio, c.record_gof, c.masked, c.record_ip_m)
        ]
        labels = [lab for c in curves for lab in zip(c.record, c.subject, c.leg)]
        return _curve(est, np.concatenate([c.com_height for c in curves]), labels, first.method)

    def summary(self) -> pd.DataFrame:
        """The group curve, one row per frequency: ``f_hz, n, ip_ratio, sd, ip_m, gof``."""
        return pd.DataFrame(dict(f_hz=self.f_hz, n=self.n, ip_ratio=self.ip_ratio, sd=self.sd, ip_m=self.ip_m))


def _as_records(records, fs) -> list[Record]:
    if isinstance(records, (Record, Mapping)):
        records = [records]
    out = [r if isinstance(r, Record) else _from_arrays(r, k, fs) for k, r in enumerate(records)]
    if not out:
        raise ConfigError("ip_curve: no record given; give a Record, a mapping of arrays or a list of them")
    return out


def _with_height(r: Record, height, com_height, factor: float) -> Record:
    name = r.entry.path
    if height is not None and com_height is not None:
        raise ConfigError(f"recording {name}: give height (the subject's, m) or com_height (m), not both")
    if com_height is not None:
        h = _height(name, "com_height", com_height) / factor
    elif height is not None:
        h = _height(name, "height", height)
    elif math.isnan(r.entry.height_m):
        raise RecordingError(f"recording {name}: no height; give height= (the subject's, m) or com_height= (m)")
    else:
        h = r.entry.height_m
    return replace(r, entry=replace(r.entry, height_m=h))


def ip_curve(records, *, fs=None, height=None, com_height=None, method="bpf_geom", legs=None, **settings):
    """The IP ratio per frequency of force-plate records, each leg on its own, and the group's curve.

    The estimator of the workflow's rule ``recording_ip`` (:mod:`dipbalance.core.recordings`:
    ``theta_F = -Fx / Fz``, detrended, band-passed or cross-spectra, the definition ``method``, divided by the
    CoM height), then
    per frequency the mean and SD of the leg-records within 3 SD of the first mean
    (:func:`~dipbalance.core.recordings.group_curve`).

    Parameters
    ----------
    records : Record, mapping of arrays, or a sequence of them
        Records of :func:`read_recording`, or one leg's arrays each: ``{"fap": ..., "fvert": ..., "cop": ...}``
        (``Fap`` the plate's anterior-posterior shear) or ``{"fx": ..., "fz": ..., "cop": ...}`` (the foot
        force, ``Fx = -Fap``), N and m, with an optional ``"name"`` and ``"subject"``.
    fs : float, optional
        Sampling rate (Hz) of arrays (records know their own).
    height : float, optional
        The subject's height (m), for every record; the CoM height is ``com_height_factor`` (0.56) x height.
    com_height : float, optional
        The CoM height (m) itself, instead of ``height``.
    method : str
        One of :data:`METHODS`: ``bpf_geom`` (the post-stroke study's), ``bpf_pca``, ``cpsd_gain``,
        ``cpsd_sdratio``, ``cpsd_geom``, ``cpsd_pca``.
    legs : sequence of str or "sum", optional
        The legs of each record to analyse (default: all), or ``"sum"``: all legs summed into one foot force.
    **settings
        Fields of :class:`~dipbalance.core.bands.RecordingSettings` (``detrend``, ``trim_fraction``,
        ``min_gof``, ``com_height_factor``, ``bands={"f_min": ...}``, ``spectral={...}``, ...); the defaults
        are the post-stroke study's, as the workflow's ``recordings.estimator``.

    Returns
    -------
    IPCurve

    Examples
    --------
    A CoP that follows the force angle 0.9 m above the ground: the IP is 0.9 m in every band.

    >>> import numpy as np, dipbalance as db
    >>> theta = 0.01 * np.random.default_rng(0).standard_normal(6000)
    >>> leg = {"fap": 700.0 * theta, "fvert": np.full(6000, 700.0), "cop": 0.2 + 0.9 * theta}
    >>> curve = db.ip_curve(leg, fs=100.0, height=1.7)
    >>> curve.f_hz
    array([1. , 1.5, 2. , 2.5, 3. , 3.5, 4. , 4.5, 5. , 5.5, 6. ])
    >>> np.round(curve.ip_m, 6)
    array([0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9])
    >>> round(float(curve.ip_ratio[0]), 4), curve.n[0]  # 0.9 / (0.56 x 1.7)
    (0.9454, np.int64(1))
    """
    combine = isinstance(legs, str) and legs == "sum"
    rs = replace(_settings(method, settings), legs="sum" if combine else "each")
    estimates, heights, labels = [], [], []
    for r in _as_records(records, fs):
        r = _with_height(r, height, com_height, rs.com_height_factor)
        names = sorted(r.legs) if legs is None or combine else list(legs)
        for leg, est in leg_estimates(r, names, rs):
            estimates.append(est)
            heights.append(rs.com_height_factor * r.entry.height_m)
            labels.append((Path(r.entry.path).stem, r.entry.subject, leg))
    return _curve(estimates, np.array(heights), labels, method)


def _curve(estimates: list[RecordIP], com: np.ndarray, labels: list, method: str) -> IPCurve:
    ratio = np.array([e.ip_ratio for e in estimates])
    masked = np.array([e.masked for e in estimates])
    g = group_curve(np.where(masked, np.nan, ratio))
    gof = np.array([e.gof for e in estimates])
    record, subject, leg = (tuple(x) for x in zip(*labels))
    return IPCurve(estimates[0].f, g.mean, g.sd, g.n, ratio, gof, masked, g.excluded, record, subject, leg, com, method)


def body_from_mass_height(mass_kg, height_m, com_height_factor=0.56) -> GroupBody:
    """A person's double-inverted-pendulum body from mass (kg) and height (m), de Leva (1996), and the CoM height
    ``com_height_factor x height`` the IP is divided by (the post-stroke study's 0.56).

    Examples
    --------
    >>> import dipbalance as db
    >>> b = db.body_from_mass_height(70.0, 1.75)
    >>> round(b.com_height, 3), round(b.body.m1 + b.body.m2, 1)
    (0.98, 68.1)
    """
    for kind, v in (("mass", mass_kg), ("height", height_m)):
        why = implausible(kind, v)
        if why:
            raise ConfigError(f"body_from_mass_height: {kind} {float(v):g}, which {why}")
    return GroupBody.from_config({"mass_kg": float(mass_kg), "height_m": float(height_m)}, None, com_height_factor)


def _model(body: GroupBody, alpha: float, f_hz, method: str, delay) -> CurveModel:
    if method not in METHODS:
        raise ConfigError(f"method: {method!r} is not one of {list(METHODS)}")
    layout = Layout.pointwise(np.asarray(f_hz, dtype=float), method)
    if delay is None:
        controller = LQR(alpha, None, solver="batch")
    else:
        controller = DelayedLQR(LoopCache(body.body, alpha, weights=layout.weights), Feedback(delay=float(delay)))
    return CurveModel(body.body, controller, layout, body.com_height, strict=False)


def predict_ip(body, alpha, beta, sigma_r, omega=0.0, delay=None, frequencies=(1.0, 6.0, 0.5), method="bpf_geom"):
    """The closed-form IP ratio (IP height / CoM height) of the model at given frequencies.

    Shiozawa et al. (2021), App. 4: the double inverted pendulum of ``body`` under LQR with ``Q = I4`` and
    ``R = alpha [[beta, omega], [omega, 1/beta]]`` (omega = 0: eq. 7), motor noise ``diag(sigma_r^2, 1)``, the
    co-spectrum at each frequency read by the definition ``method``; with ``delay`` (s) the gain fed back late
    (:class:`~dipbalance.fit.controller.DelayedLQR`, omega = 0 only).

    Parameters
    ----------
    body : GroupBody
        :func:`body_from_mass_height`.
    alpha, beta, sigma_r, omega : float
        Controller cost, relative joint cost, motor-noise ratio sigma_1 / sigma_2, cross-weight.
    delay : float, optional
        Feedback delay (s).
    frequencies : array_like or (start, stop, step)
        Frequencies (Hz); a 3-tuple is ``start, start + step, ..., stop`` (default the post-stroke bands).
    method : str
        One of :data:`METHODS` with a closed form (all but ``cpsd_gain``).

    Returns
    -------
    (ndarray, ndarray)
        ``(f_hz, ip_ratio)``.

    Examples
    --------
    >>> import dipbalance as db
    >>> body = db.body_from_mass_height(70.0, 1.75)
    >>> f, ratio = db.predict_ip(body, alpha=1e6, beta=1.0, sigma_r=0.9)
    >>> len(f), bool(ratio[0] > ratio[-1])
    (11, True)
    """
    f = _frequencies(frequencies)
    model = _model(body, float(alpha), f, method, delay)
    if model.components(float(beta), float(omega)) is None:
        raise ConfigError(f"predict_ip: no stabilising LQR for beta={beta!r}, omega={omega!r} (delay {delay!r})")
    return f, model.ratio(float(beta), [float(sigma_r)], float(omega))[0]


def _frequencies(frequencies) -> np.ndarray:
    if isinstance(frequencies, tuple) and len(frequencies) == 3:
        start, stop, step = (float(v) for v in frequencies)
        return np.round(start + step * np.arange(int(round((stop - start) / step)) + 1), 9)
    return np.asarray(frequencies, dtype=float)


def fit_ip_curve(curve: IPCurve, body, parameters=3, alpha=SOURCE_ALPHA, n_boot=0, seed=0) -> dict:
    """The recordings' controller fit of a curve (:func:`~dipbalance.fit.recordings.fit_group`, the workflow's
    rule ``recording_fit``): the closed form of ``body`` (:func:`predict_ip`) by the curve's method over the
    post-stroke study's grid (:data:`~dipbalance.fit.recordings.SOURCE_GRID`), RMSE over its frequencies, then
    Nelder-Mead, profile intervals and, with ``n_boot``, a bootstrap over the curve's subjects.

    Parameters
    ----------
    curve : IPCurve
    body : GroupBody
        :func:`body_from_mass_height` (the group's mean mass and height).
    parameters : {3, 2}
        Beta, sigma_r and omega (the post-stroke study), or beta and sigma_r with omega = 0 (the paper).
    alpha : float
        Controller cost (1e6).
    n_boot, seed : int
        Bootstrap replicates over subjects (0: none) and their seed.

    Returns
    -------
    dict
        ``beta, sigma_r, omega, rmse``, their grid values (``*_grid``), profile intervals (``*_lo``, ``*_hi``),
        ``at_bound`` and, with a bootstrap, ``*_boot_lo``, ``*_boot_hi``.

    Examples
    --------
    A curve made by the model itself is fitted back (omega = 0, beta and sigma_r on the grid):

    >>> import numpy as np, dipbalance as db
    >>> body = db.body_from_mass_height(70.0, 1.75)
    >>> f, ratio = db.predict_ip(body, alpha=1e6, beta=1.0, sigma_r=0.9)
    >>> curve = db.IPCurve(f, ratio, 0 * f, np.ones(11, int), ratio[None], ratio[None], np.zeros((1, 11), bool),
    ...                    np.zeros((1, 11), bool), ("model",), ("model",), ("sum",), np.array([0.98]), "bpf_geom")
    >>> fit = db.fit_ip_curve(curve, body, parameters=2)
    >>> round(fit["beta"], 2), round(fit["sigma_r"], 2), fit["omega"]
    (1.0, 0.9, 0.0)
    """
    if parameters not in (2, 3):
        raise ConfigError(f"fit_ip_curve: parameters {parameters!r}; allowed: 3 (beta, sigma_r, omega) or 2")
    grid = SOURCE_GRID if parameters == 3 else FitGrid(SOURCE_GRID.beta, SOURCE_GRID.sigma_r, (0.0,))
    model = _model(body, float(alpha), curve.f_hz, curve.method, None)
    records = np.where(curve.masked, np.nan, curve.record_ip_ratio)
    subjects = np.asarray(curve.subject if n_boot else ("",) * len(records))  # one subject: no bootstrap
    row = fit_group("curve", records, subjects, model, FitSettings(alpha, grid, n_boot, seed))
    row["n_subjects"] = len(set(curve.subject))
    if parameters == 2:  # omega is fixed, not at a bound
        row["at_bound"] = ",".join(p for p in row["at_bound"].split(",") if p and p != "omega")
    return row
