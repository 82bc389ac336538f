"""Reliability stages (rules ``reliability_records``, ``reliability_fits``, ``reliability_tables``,
``fig_reliability``, ``reliability_report``; ``workflow/rules/reliability.smk``): the test-retest reliability of the
IP of one recording group's repeated trials (config ``recordings.reliability``), each leg on its own.

The statistics are :mod:`dipbalance.fit.reliability` (on :mod:`dipbalance.core.reliability`), the figure
:mod:`dipbalance.plots.reliability`, the text :mod:`dipbalance.report.reliability`; this module reads and writes.
The IP is estimated by each definition of ``recordings.reliability.definitions`` on the settings of
``recordings.estimator``; the per-record fits are those of ``recordings.estimator.estimator``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from ..core.recordings import RecordingSettings
from ..fit.recordings import FitSettings
from ..fit.reliability import (
    LegRecord,
    ReliabilitySettings,
    cop_velocities,
    length_curves,
    record_fits,
    reliability_tables,
    trial_lengths,
)
from ..io import atomic_path, read_table, write_table
from ..plots.reliability import plot_reliability
from ..plots.style import save_figure
from ..recordings_io import Record, RecordingGroup
from ..report.reliability import reliability_markdown
from .job import Job
from .recordings import leg_signals, readable_records, recording_group_body

__all__ = [
    "TABLES",
    "studied_definitions",
    "run_reliability_records",
    "run_reliability_fits",
    "run_reliability_tables",
    "reliability_figure",
    "write_reliability_report",
]

#: The study tables (``results/tables/``), by their key in :func:`~dipbalance.fit.reliability.reliability_tables`.
TABLES = {"bands": "reliability.csv", "curve": "reliability_curve.csv", "measures": "reliability_measures.csv"}


def _leg_record(group: str, r: Record, leg: str, fap, fvert, cop) -> LegRecord:
    e = r.entry
    return LegRecord(str(e.path), group, Path(e.path).stem, e.subject, e.trial, leg, r.fs, e.height_m, fap, fvert, cop)


def studied_definitions(recordings: Mapping) -> list[str]:
    """The definitions whose reliability is studied: ``recordings.estimator.estimator`` (the per-record fits') and
    then each of ``recordings.reliability.definitions``, each once."""
    return list(dict.fromkeys([recordings["estimator"]["estimator"], *recordings["reliability"]["definitions"]]))


def run_reliability_records(job: Job) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Rule ``reliability_records``: the group ``recordings.reliability.group`` (its spec ``params.group``; its
    files relative to the working directory) cut to each trial length of ``recordings.reliability.trial_lengths``
    (``params.recordings``); each studied definition's (:func:`studied_definitions`) IP ratio per leg-record and
    band -> ``output.curves``, the mean CoP velocity of each leg (each on its own) -> ``output.sway``. A record
    that cannot be read stops the study or, under the group's ``on_bad_record: skip``, is left out (as rule
    ``recording_ip`` leaves it out)."""
    recordings = job.params.recordings
    name = recordings["reliability"]["group"]
    group = RecordingGroup.from_config(name, job.params.group, recordings)
    lengths = trial_lengths(recordings["reliability"]["trial_lengths"])
    records = readable_records(group)
    settings = RecordingSettings.from_config(recordings["estimator"])
    definitions = studied_definitions(recordings)
    # each analysed leg of every record, or the legs' sum (settings.legs)
    legs = [_leg_record(name, r, *s) for r in records for s in leg_signals(r, group.legs, settings)]
    curves = length_curves(definitions, legs, settings, lengths)
    sway = cop_velocities([_leg_record(name, r, leg, *r.legs[leg]) for r in records for leg in group.legs], lengths)
    write_table(curves, job.output.curves, metadata={"group": name, "settings": dict(recordings["estimator"])})
    write_table(sway, job.output.sway, metadata={"group": name})
    return curves, sway


def run_reliability_fits(job: Job) -> pd.DataFrame:
    """Rule ``reliability_fits``: the three-parameter fit at the longest trial length of each record's leg
    ``wildcards.leg`` (of ``input.curves``) by the definition ``recordings.estimator.estimator``
    (:func:`~dipbalance.fit.reliability.record_fits`) with the group's body (as rule ``recording_fit``:
    :func:`~dipbalance.pipeline.recordings.recording_group_body`) and ``recordings.fit`` -> ``output.table``;
    the length from ``recordings.reliability.trial_lengths`` (``params.recordings``)."""
    recordings, leg = job.params.recordings, job.wildcards.leg
    group_body = recording_group_body(job.params)
    length = max(trial_lengths(recordings["reliability"]["trial_lengths"]))
    curves = read_table(job.input.curves)
    mine = (curves["leg"] == leg) & (curves["estimator"] == recordings["estimator"]["estimator"])
    fits = record_fits(curves[mine], group_body, FitSettings.from_config(recordings["fit"]), length)
    write_table(fits, job.output.table)
    return fits


def run_reliability_tables(job: Job) -> dict:
    """Rule ``reliability_tables``: :func:`~dipbalance.fit.reliability.reliability_tables`
    (``params.recordings.reliability``) of the per-record tables (``input.curves``, ``input.sway``, the fits of
    every leg ``input.fits``) -> ``output.bands``, ``output.curve``, ``output.measures`` (:data:`TABLES`)."""
    i = job.input
    settings = ReliabilitySettings.from_config(job.params.recordings["reliability"])
    fits = pd.concat([read_table(p) for p in i.fits], ignore_index=True)
    tables = reliability_tables(read_table(i.curves), read_table(i.sway), fits, settings)
    for key, table in tables.items():
        write_table(table, job.output[key])
    return tables


def _study_tables(job: Job) -> list[pd.DataFrame]:
    """The study tables of a job's inputs: ``bands``, ``curve``, ``measures``."""
    return [read_table(job.input[k]) for k in ("bands", "curve", "measures")]


def reliability_figure(job: Job) -> None:
    """Rule ``fig_reliability``: :func:`~dipbalance.plots.reliability.plot_reliability` of the study tables,
    with the target reliabilities ``recordings.reliability.targets`` (``params.recordings``)."""
    targets = job.params.recordings["reliability"]["targets"]
    save_figure(plot_reliability(*_study_tables(job), job.params.figures, targets), job.output.figures)


def write_reliability_report(job: Job) -> str:
    """Rule ``reliability_report``: :func:`~dipbalance.report.reliability.reliability_markdown` of the study
    tables (``params.recordings.reliability``, the group's ``params.source``) -> ``output.md``
    (``results/report/reliability.md``)."""
    settings = ReliabilitySettings.from_config(job.params.recordings["reliability"])
    text = reliability_markdown(*_study_tables(job), settings, job.params.source["source"])
    with atomic_path(job.output.md) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return text
