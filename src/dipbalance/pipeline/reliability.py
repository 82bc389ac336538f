"""Reliability stages (rules ``reliability_records``, ``reliability_fits``, ``reliability_tables``,
``fig_reliability``, ``reliability_report``; ``workflow/rules/reliability.smk``): the test-retest reliability of the
IP of one recording group's repeated trials (config ``recordings.reliability``), each leg on its own.

The statistics are :mod:`dipbalance.fit.reliability` (on :mod:`dipbalance.core.reliability`), the figure
:mod:`dipbalance.plots.reliability`, the text :mod:`dipbalance.report.reliability`; this module reads and writes.
The IP is estimated by each definition of ``recordings.reliability.definitions`` on the settings of
``recordings.estimator``; the per-record fits are those of ``recordings.estimator.estimator``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import pandas as pd

from ..core.recordings import RecordingSettings
from ..fit.recordings import FitSettings, GroupBody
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
from ..recordings_io import Record
from ..report.reliability import reliability_markdown
from .recordings import RecordingGroup, leg_signals, readable_records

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


def run_reliability_records(
    name: str, spec: Mapping, recordings: Mapping, out_curves, out_sway, base_dir="."
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Rule ``reliability_records``: the group ``name`` (``recordings.groups.<name>`` ``spec``) cut to each trial
    length of ``recordings.reliability.trial_lengths``; each studied definition's (:func:`studied_definitions`)
    IP ratio per leg-record and band -> ``out_curves``, the mean CoP velocity of each leg (each on its own) ->
    ``out_sway``. A record that cannot be read stops the study or, under the group's ``on_bad_record: skip``, is
    left out (as rule ``recording_ip`` leaves it out)."""
    group = RecordingGroup.from_config(name, spec, recordings, base_dir)
    lengths = trial_lengths(recordings["reliability"]["trial_lengths"])
    records = readable_records(group)
    settings = RecordingSettings.from_config(recordings["estimator"])
    definitions = studied_definitions(recordings)
    # each analysed leg of every record, or the legs' sum (settings.legs)
    legs = [_leg_record(name, r, *s) for r in records for s in leg_signals(r, group.legs, settings)]
    curves = length_curves(definitions, legs, settings, lengths)
    sway = cop_velocities([_leg_record(name, r, leg, *r.legs[leg]) for r in records for leg in group.legs], lengths)
    write_table(curves, out_curves, metadata={"group": name, "settings": dict(recordings["estimator"])})
    write_table(sway, out_sway, metadata={"group": name})
    return curves, sway


def run_reliability_fits(curves_path, leg: str, body: tuple, recordings: Mapping, out) -> pd.DataFrame:
    """Rule ``reliability_fits``: the three-parameter fit at the longest trial length of each record's leg ``leg``
    by the definition ``recordings.estimator.estimator`` (:func:`~dipbalance.fit.reliability.record_fits`) with
    the group's body ``body = (body, body_spec, com_height_factor)`` (as rule ``recording_fit``: a
    ``{mass_kg, height_m}`` or a body model name with its entry ``body_spec``) and ``recordings.fit`` -> ``out``;
    the length from ``recordings.reliability.trial_lengths``."""
    group_body = GroupBody.from_config(*body)
    length = max(trial_lengths(recordings["reliability"]["trial_lengths"]))
    curves = read_table(curves_path)
    mine = (curves["leg"] == leg) & (curves["estimator"] == recordings["estimator"]["estimator"])
    fits = record_fits(curves[mine], group_body, FitSettings.from_config(recordings["fit"]), length)
    write_table(fits, out)
    return fits


def run_reliability_tables(curves_path, sway_path, fit_paths: Sequence, rel: Mapping, out: Mapping) -> dict:
    """Rule ``reliability_tables``: :func:`~dipbalance.fit.reliability.reliability_tables` of the per-record
    tables (the fits of every leg, ``fit_paths``) -> ``out["bands"]``, ``out["curve"]``, ``out["measures"]``
    (:data:`TABLES`)."""
    settings = ReliabilitySettings.from_config(rel)
    fits = pd.concat([read_table(p) for p in fit_paths], ignore_index=True)
    tables = reliability_tables(read_table(curves_path), read_table(sway_path), fits, settings)
    for key, table in tables.items():
        write_table(table, out[key])
    return tables


def reliability_figure(bands_csv, curve_csv, measures_csv, figures: Mapping, targets: Sequence, outputs) -> None:
    """Rule ``fig_reliability``: :func:`~dipbalance.plots.reliability.plot_reliability` of the study tables,
    with the target reliabilities ``targets`` (``recordings.reliability.targets``)."""
    fig = plot_reliability(read_table(bands_csv), read_table(curve_csv), read_table(measures_csv), figures, targets)
    save_figure(fig, outputs)


def write_reliability_report(bands_csv, curve_csv, measures_csv, rel: Mapping, source: str, out) -> str:
    """Rule ``reliability_report``: :func:`~dipbalance.report.reliability.reliability_markdown` of the tables ->
    ``results/report/reliability.md``."""
    settings = ReliabilitySettings.from_config(rel)
    text = reliability_markdown(
        read_table(bands_csv), read_table(curve_csv), read_table(measures_csv), settings, source
    )
    with atomic_path(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return text
