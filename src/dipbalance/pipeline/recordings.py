"""Recording stages: the per-leg IP of a group's force-plate recordings (``ip_trials.parquet``) and the
three-parameter fits of the group's and each subject's curve (the post-stroke study).

The stages take frozen settings (:class:`RecordingGroup`, :class:`~dipbalance.core.recordings.RecordingSettings`,
:class:`FitSettings`, each with ``from_config``) and paths; rules ``recording_ip`` and ``recording_fit``
(``workflow/rules/recordings.smk``) call them per group.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..core.anthropometry import body_from_anthropometry
from ..core.errors import RecordingError
from ..core.model import BodyParams, body_from_config
from ..core.recordings import RecordingSettings, group_curve, record_ip_ratio, sum_legs
from ..fit.recordings import SOURCE_GRID, FitGrid, fit_curve, grid_curves, model_ratio
from ..io import read_metadata, read_table, read_trial_columns, write_table
from ..recordings_io import (
    Record,
    RecordEntry,
    RecordingSource,
    check_rates,
    entries_from_config,
    read_manifest,
    read_record,
    source_from_config,
)

__all__ = [
    "SIMULATED_COLUMNS",
    "simulated_recording_ip",
    "run_recording_sim",
    "IP_COLUMNS",
    "RecordingGroup",
    "FitSettings",
    "leg_signals",
    "group_ip_trials",
    "fit_group",
    "fit_subjects",
    "fit_curves",
    "CURVE_COLUMNS",
]

#: Columns of ``ip_trials.parquet`` (one row per leg-record and band).
IP_COLUMNS = ["group", "record", "subject", "trial", "leg", "estimator", "f_hz", "ip_ratio", "excluded"]


@dataclass(frozen=True)
class RecordingGroup:
    """One analysis group of recordings.

    Attributes
    ----------
    name : str
        Group name (``paretic``, ``nonparetic``, ``controls``).
    manifest : str
        Manifest CSV (``subject, trial, path, height_m``).
    source : RecordingSource
        Format and column map of the files.
    legs : tuple of str
        The legs of each record that belong to the group (the controls pool both legs); with
        ``RecordingSettings.legs = "sum"`` they are summed into one foot force, leg ``"sum"``.
    entries : tuple of RecordEntry
        The records, when not read from ``manifest`` (a config's glob and file-name pattern).
    """

    name: str
    manifest: str
    source: RecordingSource
    legs: tuple
    entries: tuple = ()

    @classmethod
    def from_config(cls, name: str, spec: Mapping, base_dir=".") -> RecordingGroup:
        """A validated ``recordings.groups.<name>`` mapping: its files, format, time column and the legs
        of its column map (paths relative to ``base_dir``)."""
        files = spec["files"]
        entries = () if "manifest" in files else tuple(entries_from_config(files, base_dir))
        manifest = str(Path(base_dir) / files["manifest"]) if "manifest" in files else ""
        source = source_from_config(spec["format"], spec["columns"], spec["time"])
        return cls(name, manifest, source, tuple(spec["columns"]), entries)

    def records(self) -> list[RecordEntry]:
        return list(self.entries) if self.entries else read_manifest(self.manifest)


def leg_signals(record: Record, legs: Sequence[str], settings: RecordingSettings) -> list[tuple]:
    """``(leg, fap, fvert, cop)`` of each analysed leg of a record (or of their sum)."""
    missing = [leg for leg in legs if leg not in record.legs]
    if missing:
        raise RecordingError(f"recording {record.entry.path}: no leg {missing}; legs read: {sorted(record.legs)}")
    if settings.legs == "sum":
        parts = [record.legs[leg] for leg in legs]
        return [("sum", *sum_legs(*(np.stack([p[i] for p in parts]) for i in range(3))))]
    return [(leg, *record.legs[leg]) for leg in legs]


def _record_rows(group: str, record: Record, legs, settings: RecordingSettings) -> tuple[list[dict], list]:
    rows, curves = [], []
    e = record.entry
    for leg, fap, fvert, cop in leg_signals(record, legs, settings):
        try:
            f, ip = record_ip_ratio(fap, fvert, cop, record.fs, e.height_m, settings)
        except RecordingError as err:
            raise RecordingError(f"recording {e.path}, leg {leg!r}: {err}") from None
        curves.append(ip)
        rec = Path(e.path).stem
        rows += [
            dict(group=group, record=rec, subject=e.subject, trial=e.trial, leg=leg, f_hz=float(fk), ip_ratio=float(v))
            for fk, v in zip(f, ip)
        ]
    return rows, curves


def group_ip_trials(group: RecordingGroup, settings: RecordingSettings, out) -> pd.DataFrame:
    """Read every record of ``group``, estimate each leg-record's IP ratio per band, flag the records
    the group curve excludes (3 SD, :func:`~dipbalance.core.recordings.group_curve`), write ``out``
    (:data:`IP_COLUMNS`) and return it."""
    records = [read_record(e, group.source) for e in group.records()]
    check_rates(group.name, records)
    rows, curves = [], []
    for r in records:
        rr, cc = _record_rows(group.name, r, group.legs, settings)
        rows += rr
        curves += cc
    excluded = group_curve(np.array(curves)).excluded.ravel()
    df = pd.DataFrame(rows)
    df["estimator"] = settings.estimator
    df["excluded"] = excluded
    df = df[IP_COLUMNS]
    write_table(df, out, metadata={"settings": asdict(settings), "group": group.name})
    return df


def _curves(df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, pd.DataFrame]:
    """``(f, per-record curves, record index)`` of an ``ip_trials`` table."""
    wide = df.pivot_table(index=["subject", "record", "leg"], columns="f_hz", values="ip_ratio", sort=True)
    return wide.columns.to_numpy(float), wide.to_numpy(float), wide.index.to_frame(index=False)


@dataclass(frozen=True)
class FitSettings:
    """Settings of the fit stages: the group's mean mass (kg) and height (m) (its de Leva body,
    :func:`~dipbalance.core.anthropometry.body_from_anthropometry`), the CoM height factor of the
    normalisation, the grid, and the bootstrap's size and seed. With ``body`` (a config body model)
    instead, that body and its upright CoM height."""

    mass_kg: float | None
    height_m: float | None
    grid: FitGrid = SOURCE_GRID
    n_boot: int = 200
    seed: int = 22
    com_height_factor: float = 0.56
    body: BodyParams | None = None

    @classmethod
    def from_config(cls, fit: Mapping, com_height_factor: float, body, body_spec: Mapping | None = None):
        """From ``recordings.fit``, the estimator's ``com_height_factor`` and a group's ``body``
        (``{mass_kg, height_m}``, or a body model name with its ``body_models`` entry ``body_spec``)."""
        grid = FitGrid(*(tuple(float(v) for v in fit[k]) for k in ("beta", "sigma_r", "omega")), alpha=fit["alpha"])
        return cls.from_body(body, body_spec, com_height_factor, grid=grid, n_boot=fit["n_boot"], seed=fit["seed"])

    @classmethod
    def from_body(cls, body, body_spec: Mapping | None, com_height_factor: float, **kw):
        """From a group's ``body`` (``{mass_kg, height_m}``, or a body model name with its entry ``body_spec``)
        and the CoM height factor; ``kw``: the other fields."""
        if isinstance(body, str):
            return cls(None, None, body=body_from_config(body, body_spec), com_height_factor=com_height_factor, **kw)
        return cls(body["mass_kg"], body["height_m"], com_height_factor=com_height_factor, **kw)

    def body_and_com(self) -> tuple[BodyParams, float]:
        """The fit's body and the CoM height the closed form is divided by (m)."""
        if self.body is not None:
            return self.body, self.body.com_height_upright
        return body_from_anthropometry(self.mass_kg, self.height_m), self.com_height_factor * self.height_m


def _prepare(ip_trials, settings: FitSettings):
    df = read_table(ip_trials)
    f, recs, index = _curves(df)
    body, com = settings.body_and_com()
    return str(df["group"].iloc[0]), recs, index, body, com, grid_curves(body, f, com, settings.grid)


def fit_group(ip_trials, settings: FitSettings, out) -> dict:
    """Three-parameter fit of a group's curve (:func:`dipbalance.fit.recordings.fit_curve`) with the
    group's body and CoM height (:class:`FitSettings`), bootstrap over subjects. Writes one row (CSV or
    Parquet) to ``out`` and returns it."""
    group, recs, index, body, com, curves = _prepare(ip_trials, settings)
    row = {"group": group, "n_subjects": int(index["subject"].nunique()), "n_records": len(recs)}
    rng = np.random.default_rng(settings.seed)
    row.update(
        fit_curve(curves, body, com, group_curve(recs).mean, recs, index["subject"].to_numpy(), rng, settings.n_boot)
    )
    write_table(pd.DataFrame([row]), out)
    return row


def fit_subjects(ip_trials, settings: FitSettings, out) -> pd.DataFrame:
    """The same fit for each subject's curve (mean of the subject's leg-records; the group's body and CoM
    height: the subjects' masses are not in the data), the bootstrap over the subject's records where
    there is more than one. Writes one row per subject to ``out``."""
    group, recs, index, body, com, curves = _prepare(ip_trials, settings)
    rows = []
    rng = np.random.default_rng(settings.seed)
    for subject, idx in index.groupby("subject", sort=False).groups.items():
        sub = recs[np.asarray(idx)]
        labels = (index.loc[idx, "record"].astype(str) + "/" + index.loc[idx, "leg"].astype(str)).to_numpy()
        row = {"group": group, "subject": subject, "n_records": len(sub)}
        row.update(fit_curve(curves, body, com, sub.mean(axis=0), sub, labels, rng, settings.n_boot))
        rows.append(row)
    table = pd.DataFrame(rows)
    write_table(table, out)
    return table


#: Columns of a group's ``curve.parquet``: the fitted closed form on a fine grid and at the data's frequencies.
CURVE_COLUMNS = ["group", "f_hz", "ip_ratio", "at_data"]


def fit_curves(group: str, fit_row: Mapping, f_data, settings: FitSettings, out, n_fine: int = 200) -> pd.DataFrame:
    """The closed form of a group's refined fit (``beta, sigma_r, omega``) at ``n_fine`` frequencies across
    the data's range and at the data's own frequencies (``at_data``); writes ``out``."""
    body, com = settings.body_and_com()
    f_data = np.asarray(f_data, dtype=float)
    fine = np.linspace(f_data.min(), f_data.max(), n_fine)
    p = [fit_row[k] for k in ("beta", "sigma_r", "omega")]
    parts = []
    for f, at in ((fine, False), (f_data, True)):
        ratio = model_ratio(body, f, com, settings.grid.alpha, *p)
        parts.append(pd.DataFrame({"group": group, "f_hz": f, "ip_ratio": ratio, "at_data": at}))
    table = pd.concat(parts, ignore_index=True)[CURVE_COLUMNS]
    write_table(table, out)
    return table


#: Columns of a group's ``simulated.parquet``: the recording estimator on each trial of its fitted set.
SIMULATED_COLUMNS = ["group", "pset", "trial", "f_hz", "ip_ratio", "excluded", "status"]


def _trial_ratio(path, estimator: RecordingSettings, com: float):
    """``(metadata, f, ip_ratio)`` of one simulated trial (``f, ip_ratio`` None for a failed trial)."""
    meta = read_metadata(path)
    if meta.get("status") != "ok":
        return meta, None, None
    c = read_trial_columns(path, ("fx", "fz", "cop"))
    # the foot force (Fx, Fz) = (-Fap, Fvert), as the recordings' columns map it
    height = com / estimator.com_height_factor
    f, ratio = record_ip_ratio(-c["fx"], c["fz"], c["cop"], float(meta["fs"]), height, estimator)
    return meta, f, ratio


def simulated_recording_ip(group: str, trial_paths: Sequence, estimator: RecordingSettings, settings: FitSettings, out):
    """Rule ``recording_sim``: the recording estimator (``estimator``: bands, detrend, trimming, slope, as for
    the group's records) on every simulated trial of the group's fitted set (``fitted/recording-<group>``),
    divided by the CoM height of the group's fit (:meth:`FitSettings.body_and_com`), and the 3-SD rule of the
    group curve over the trials (``excluded``). What differs from the records: the trials' own rate and length
    (``simulation.fs``, ``simulation.duration``), both legs in one foot force (the model has one), no noise of
    a force plate. A failed trial keeps rows with NaN and its status. Writes :data:`SIMULATED_COLUMNS`."""
    _, com = settings.body_and_com()
    done = [_trial_ratio(p, estimator, com) for p in trial_paths]
    metas = [m for m, _, _ in done]
    f = next((fk for _, fk, _ in done if fk is not None), estimator.centers())
    R = np.asarray([np.full(len(f), np.nan) if r is None else r for _, _, r in done]).reshape(len(done), len(f))
    excluded = group_curve(R).excluded if np.isfinite(R).any() else np.ones(R.shape, dtype=bool)
    rows = [
        {
            "group": group,
            "pset": str(m.get("pset", "")),
            "trial": int(m.get("trial", k)),
            "f_hz": float(f[j]),
            "ip_ratio": float(R[k, j]),
            "excluded": bool(excluded[k, j]),
            "status": str(m.get("status", "missing")),
        }
        for k, m in enumerate(metas)
        for j in range(len(f))
    ]
    table = pd.DataFrame(rows, columns=SIMULATED_COLUMNS)
    write_table(table, out)
    return table


def run_recording_sim(group: str, trial_paths: Sequence, estimator: Mapping, body, body_spec, out) -> pd.DataFrame:
    """Rule ``recording_sim``: :func:`simulated_recording_ip` with the settings ``recordings.estimator`` and
    the group's ``body`` (``{mass_kg, height_m}``, or a body model name with its entry ``body_spec``)."""
    est = RecordingSettings.from_config(estimator)
    return simulated_recording_ip(
        group, trial_paths, est, FitSettings.from_body(body, body_spec, est.com_height_factor), out
    )


def run_recording_ip(name: str, spec: Mapping, estimator: Mapping, out, base_dir=".") -> pd.DataFrame:
    """Rule ``recording_ip``: :func:`group_ip_trials` of the config group ``spec`` (``recordings.groups.<name>``)
    with the settings ``recordings.estimator``."""
    return group_ip_trials(
        RecordingGroup.from_config(name, spec, base_dir), RecordingSettings.from_config(estimator), out
    )


def run_recording_fit(ip_trials, settings: FitSettings, out_fit, out_subjects, out_curve) -> dict:
    """Rule ``recording_fit``: :func:`fit_group`, :func:`fit_subjects` and :func:`fit_curves` of one group."""
    row = fit_group(ip_trials, settings, out_fit)
    fit_subjects(ip_trials, settings, out_subjects)
    f = np.unique(read_table(ip_trials)["f_hz"].to_numpy(float))
    fit_curves(row["group"], row, f, settings, out_curve)
    return row
