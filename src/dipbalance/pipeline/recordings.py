"""Recording stages: the per-leg IP of a group's force-plate recordings (``ip_trials.parquet``, with the records
left out under ``on_bad_record: skip`` and why in ``skipped.csv``) and the three-parameter fits of the group's and
each subject's curve (the post-stroke study).

Each rule's stage takes its job (:class:`~dipbalance.pipeline.job.Job`) and builds the frozen settings it needs
from the params (:class:`~dipbalance.recordings_io.RecordingGroup`,
:class:`~dipbalance.core.recordings.RecordingSettings`, :class:`~dipbalance.fit.recordings.GroupBody`,
:class:`~dipbalance.fit.recordings.FitSettings`, each with ``from_config``); :func:`group_ip_trials` takes them
directly. The fits themselves are :mod:`dipbalance.fit.recordings`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from ..api import leg_estimates, leg_signals
from ..core.errors import RecordingError
from ..core.recordings import RecordingSettings, group_curve, record_ip
from ..fit.recordings import (
    FitSettings,
    GroupBody,
    fit_group,
    fit_subjects,
    fitted_curve,
    record_curves,
    recording_model,
    simulated_table,
)
from ..io import read_json, read_table, read_trial_columns, read_trial_metadata, write_table
from ..recordings_io import Record, RecordEntry, RecordingGroup, check_rates, read_record
from .job import Job

__all__ = [
    "simulated_recording_ip",
    "run_recording_sim",
    "IP_COLUMNS",
    "SKIPPED_COLUMNS",
    "leg_signals",
    "readable_records",
    "group_ip_trials",
    "run_recording_ip",
    "run_recording_fit",
    "recording_group_body",
]

#: Columns of ``ip_trials.parquet`` (one row per leg-record and band): the estimator (one of the six definitions
#: of :mod:`dipbalance.core.definitions`), its IP ratio, the IP height (``ip_m``, m) and goodness of fit, ``masked``
#: (goodness of fit below
#: ``recordings.estimator.min_gof``) and ``excluded`` (masked, or outside the group curve's 3-SD rule).
IP_COLUMNS = [
    "group",
    "record",
    "subject",
    "trial",
    "leg",
    "estimator",
    "f_hz",
    "ip_ratio",
    "ip_m",
    "gof",
    "masked",
    "excluded",
]
#: Columns of ``skipped.csv`` (one row per record left out under ``on_bad_record: skip``, with the reason).
SKIPPED_COLUMNS = ["group", "record", "subject", "trial", "path", "reason"]


def _record_rows(group: str, record: Record, legs, settings: RecordingSettings) -> tuple[list[dict], list]:
    rows, curves = [], []
    e = record.entry
    for leg, r in leg_estimates(record, legs, settings):
        curves.append(np.where(r.masked, np.nan, r.ip_ratio))
        rec = Path(e.path).stem
        rows += [
            dict(group=group, record=rec, subject=e.subject, trial=e.trial, leg=leg, f_hz=float(fk), ip_ratio=float(v))
            | dict(ip_m=float(h), gof=float(q), masked=bool(m))
            for fk, v, h, q, m in zip(r.f, r.ip_ratio, r.ip_m, r.gof, r.masked)
        ]
    return rows, curves


def _skipped_row(group: str, entry: RecordEntry, reason: str) -> dict:
    return dict(
        group=group,
        record=Path(entry.path).stem,
        subject=entry.subject,
        trial=entry.trial,
        path=entry.path,
        reason=reason,
    )


def _kept(group: RecordingGroup, work) -> tuple[list, list[Record], list[dict]]:
    """``(results, records, skipped)``: ``work(record)`` of each record of ``group`` that can be read and worked
    on, those records, and the skipped ones' rows (:data:`SKIPPED_COLUMNS`). A record whose reading or work
    raises :class:`RecordingError` stops the group, or with ``on_bad_record: skip`` is left out with the error as
    its reason; every record bad is an error either way. The kept records must share one sampling rate."""
    results, records, skipped = [], [], []
    for e in group.records():
        try:
            r = read_record(e, group.source)
            results.append(work(r))
        except RecordingError as err:
            if group.on_bad_record != "skip":
                raise
            skipped.append(_skipped_row(group.name, e, str(err)))
            continue
        records.append(r)
    if not records:
        raise RecordingError(f"recordings group {group.name!r}: every record is bad ({len(skipped)} skipped)")
    check_rates(group.name, records)
    return results, records, skipped


def readable_records(group: RecordingGroup) -> list[Record]:
    """The records of ``group`` that can be read; one that cannot stops the group (:class:`RecordingError`), or
    with ``on_bad_record: skip`` is left out. Every record bad is an error either way."""
    return _kept(group, lambda r: None)[1]


def _analysed(group: RecordingGroup, settings: RecordingSettings) -> tuple[list[dict], list, list[dict]]:
    """``(rows, curves, skipped)``: the IP rows and curves of the group's records that can be analysed, and the
    skipped ones' rows (:data:`SKIPPED_COLUMNS`), under the group's ``on_bad_record`` (:func:`_kept`)."""
    done, _, skipped = _kept(group, lambda r: _record_rows(group.name, r, group.legs, settings))
    return [row for rr, _ in done for row in rr], [c for _, cc in done for c in cc], skipped


def group_ip_trials(group: RecordingGroup, settings: RecordingSettings, out, skipped_out=None) -> pd.DataFrame:
    """Read every record of ``group``, estimate each leg-record's IP ratio and goodness of fit per band, flag
    the masked values (goodness of fit below ``settings.min_gof``) and those the group curve excludes (masked,
    or 3 SD, :func:`~dipbalance.core.recordings.group_curve` of the unmasked values), write ``out``
    (:data:`IP_COLUMNS`) and return it; the records left out (``on_bad_record: skip``) and why go to
    ``skipped_out`` (:data:`SKIPPED_COLUMNS`), if given."""
    rows, curves, skipped = _analysed(group, settings)
    excluded = group_curve(np.array(curves)).excluded.ravel()
    df = pd.DataFrame(rows)
    df["estimator"] = settings.estimator
    df["excluded"] = excluded
    df = df[IP_COLUMNS]
    write_table(df, out, metadata={"settings": asdict(settings), "group": group.name})
    if skipped_out is not None:
        write_table(pd.DataFrame(skipped, columns=SKIPPED_COLUMNS), skipped_out)
    return df


def recording_group_body(p: Mapping) -> GroupBody:
    """The recording group's body of a job's params: ``body.body`` (``{mass_kg, height_m}`` or a body model's
    name, its entry ``body_spec``) with the CoM height factor of ``recordings.estimator``."""
    factor = p.recordings["estimator"]["com_height_factor"]
    return GroupBody.from_config(p.body["body"], p.body_spec, factor)


def run_recording_fit(job: Job) -> dict:
    """Rule ``recording_fit``: the three-parameter fit (``params.recordings.fit``) of one group's curve and of each
    subject's (:func:`~dipbalance.fit.recordings.fit_group`, :func:`~dipbalance.fit.recordings.fit_subjects`: the
    group's body and CoM height, :func:`recording_group_body`, the subjects' masses not being in the data), from
    its ``input.ip``, -> ``output.fit`` (one row) and ``output.subjects``, and the fitted closed form
    (:func:`~dipbalance.fit.recordings.fitted_curve`) -> ``output.curve``. The closed form is that of the table's
    ``estimator``; masked values are left out, and the group's row counts them (``n_masked``)."""
    body, settings = recording_group_body(job.params), FitSettings.from_config(job.params.recordings["fit"])
    df = read_table(job.input.ip)
    f, recs, index = record_curves(df)
    group, estimator = str(df["group"].iloc[0]), str(df["estimator"].iloc[0])
    model = recording_model(body, settings.alpha, f, estimator=estimator)
    row = {**fit_group(group, recs, index["subject"].to_numpy(), model, settings), "estimator": estimator}
    row["n_masked"] = int(df["masked"].astype(bool).sum())
    write_table(pd.DataFrame([row]), job.output.fit)
    write_table(fit_subjects(group, recs, index, model, settings), job.output.subjects)
    f_data = np.unique(df["f_hz"].to_numpy(float))
    write_table(fitted_curve(group, row, f_data, body, settings.alpha, estimator=estimator), job.output.curve)
    return row


def _trial_ratio(path, meta: Mapping, estimator: RecordingSettings, com: float):
    """The :class:`~dipbalance.core.recordings.RecordIP` of one simulated trial (``meta``: its metadata), None
    for a failed trial."""
    if meta.get("status") != "ok":
        return None
    c = read_trial_columns(path, ("fx", "fz", "cop"))
    # the foot force (Fx, Fz) = (-Fap, Fvert), as the recordings' columns map it
    height = com / estimator.com_height_factor
    return record_ip(-c["fx"], c["fz"], c["cop"], float(meta["fs"]), height, estimator)


def simulated_recording_ip(
    group: str, trial_paths: Sequence, pset: str, base_seed: int, estimator: RecordingSettings, body: GroupBody, out
):
    """Rule ``recording_sim``: the recording estimator (``estimator``: its definition, bands, detrend, trimming,
    masking, as for the group's records) on every simulated trial of the group's fitted set
    (``fitted/recording-<group>``: ``trial_paths[k]`` its trial ``k``, parameter-set id ``pset``, simulated under
    ``base_seed``; another set's, trial's or seed's file is refused, :func:`~dipbalance.io.read_trial_metadata`),
    divided by the CoM height of the group's fit (:class:`~dipbalance.fit.recordings.GroupBody`), and the 3-SD
    rule of the group curve over the trials' unmasked values (``excluded``). What differs from the records: the
    trials' own rate and length (``simulation.fs``, ``simulation.duration``), both legs in one foot force (the
    model has one), no noise of a force plate. A failed trial keeps rows with NaN and its status. Writes
    :data:`~dipbalance.fit.recordings.SIMULATED_COLUMNS` (:func:`~dipbalance.fit.recordings.simulated_table`)."""
    metas = read_trial_metadata(trial_paths, pset, base_seed)
    done = [_trial_ratio(p, m, estimator, body.com_height) for p, m in zip(trial_paths, metas)]
    table = simulated_table(group, metas, done, estimator.centers(), estimator.estimator)
    write_table(table, out)
    return table


def run_recording_sim(job: Job) -> pd.DataFrame:
    """Rule ``recording_sim``: :func:`simulated_recording_ip` of the group ``wildcards.group``'s fitted set (the
    trials ``input.trials`` of the set of ``input.gains``, under the ``base_seed`` of ``params.simulation``) with
    the settings ``params.recordings.estimator`` and the group's body (:func:`recording_group_body`) ->
    ``output.table``."""
    p = job.params
    est, pset = RecordingSettings.from_config(p.recordings["estimator"]), read_json(job.input.gains)["pset"]
    base_seed = p.simulation["base_seed"]
    return simulated_recording_ip(
        job.wildcards.group, job.input.trials, pset, base_seed, est, recording_group_body(p), job.output.table
    )


def run_recording_ip(job: Job) -> pd.DataFrame:
    """Rule ``recording_ip``: :func:`group_ip_trials` of the config group ``params.group``
    (``recordings.groups.<wildcards.group>``; its files relative to the working directory) with the settings
    ``recordings.estimator`` and ``recordings.on_bad_record`` (``params.recordings``) -> ``output.ip`` and
    ``output.skipped``."""
    recordings = job.params.recordings
    return group_ip_trials(
        RecordingGroup.from_config(job.wildcards.group, job.params.group, recordings),
        RecordingSettings.from_config(recordings["estimator"]),
        job.output.ip,
        job.output.get("skipped"),
    )
