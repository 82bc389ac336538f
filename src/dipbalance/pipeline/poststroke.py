"""The recording groups' aggregate stages (rules ``poststroke_tables``, ``fig_poststroke``, ``fig_records``,
``poststroke_report``): the study tables of every recording group (with each group's mean +/- SD curve), the
comparisons of the per-subject parameters between groups, the figures and the report section (its text:
:mod:`dipbalance.report.poststroke`).

The per-group stages (each group's ``ip_trials.parquet``, its group and subject fits and the fitted
closed form) are :mod:`dipbalance.pipeline.recordings`; the statistics are :mod:`dipbalance.fit.poststroke`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd

from ..fit.poststroke import comparisons, group_mean_sd, simulated_mean_ci, with_simulated_rmse
from ..io import atomic_path, read_table, write_table
from ..plots.recordings import plot_poststroke, plot_records
from ..plots.style import save_figure
from ..report.poststroke import poststroke_markdown
from .recordings import SKIPPED_COLUMNS

__all__ = [
    "poststroke_tables",
    "poststroke_figure",
    "records_figure",
    "write_poststroke_report",
]


def poststroke_tables(
    names: Sequence[str],
    ip_paths: Sequence,
    fit_paths: Sequence,
    subject_paths: Sequence,
    cmp: Mapping,
    out: Mapping,
    simulated_paths: Sequence = (),
    skipped_paths: Sequence = (),
) -> dict:
    """Rule ``poststroke_tables``: the groups' ``ip_trials``, fits and subject fits (in the order of ``names``)
    concatenated into ``out["ip"]``, ``out["fits"]`` (with :func:`with_simulated_rmse` of the groups'
    ``simulated.parquet`` in ``simulated_paths``), ``out["subjects"]``, the records each group left out
    (``skipped.csv`` in ``skipped_paths``) into ``out["skipped"]``, and :func:`comparisons` into
    ``out["comparisons"]`` (CSV); with ``out["curve"]``, each group's mean +/- SD curve after the 3-SD rule
    (:func:`group_mean_sd`, ratio and metres)."""
    tables = {
        "ip": pd.concat([read_table(p) for p in ip_paths], ignore_index=True),
        "fits": pd.concat([read_table(p) for p in fit_paths], ignore_index=True),
        "subjects": pd.concat([read_table(p) for p in subject_paths], ignore_index=True),
    }
    if skipped_paths:
        tables["skipped"] = _concat_skipped([read_table(p) for p in skipped_paths])
    if simulated_paths:
        sim = pd.concat([read_table(p) for p in simulated_paths], ignore_index=True)
        tables["fits"] = with_simulated_rmse(tables["fits"], tables["ip"], sim)
    for t in tables.values():
        if not set(t["group"]) <= set(names):
            raise ValueError(f"poststroke tables: groups {sorted(set(t['group']))}, expected {list(names)}")
    tables["comparisons"] = comparisons(tables["subjects"], cmp)
    if "curve" in out:
        tables["curve"] = group_mean_sd(tables["ip"])
    for key, t in tables.items():
        write_table(t, out[key])
    return tables


def _concat_skipped(parts: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """The groups' skipped records in one table (its columns also when no group skipped any)."""
    rows = [t for t in parts if len(t)]
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=SKIPPED_COLUMNS)


def poststroke_figure(
    ip_csv, fits_csv, subjects_csv, curve_paths: Sequence, figures: Mapping, outputs, simulated_paths: Sequence = ()
) -> None:
    """Rule ``fig_poststroke``: :func:`~dipbalance.plots.recordings.plot_poststroke` of the study tables, with
    the simulated confirmations (mean and 95 % CI of the fitted sets' trials) of ``simulated_paths``."""
    models = pd.concat([read_table(p) for p in curve_paths], ignore_index=True)
    sims = (
        simulated_mean_ci(pd.concat([read_table(p) for p in simulated_paths], ignore_index=True))
        if simulated_paths
        else None
    )
    fig = plot_poststroke(
        group_mean_sd(read_table(ip_csv)), models, read_table(fits_csv), read_table(subjects_csv), figures, sims
    )
    save_figure(fig, outputs)


# ============================================================================ report
def records_figure(ip_csv, curve_csv, figures: Mapping, outputs) -> None:
    """Rule ``fig_records``: :func:`~dipbalance.plots.recordings.plot_records` of ``recording_ip.csv`` and
    ``recording_curve.csv``."""
    save_figure(plot_records(read_table(ip_csv), read_table(curve_csv), figures), outputs)


def write_poststroke_report(
    fits_csv, subjects_csv, comparisons_csv, skipped_csv, sources: Mapping, recordings: Mapping, out, masses=None
) -> str:
    """Rule ``poststroke_report``: :func:`dipbalance.report.poststroke.poststroke_markdown` of the tables (the
    records left out: ``skipped_csv``) -> ``results/report/poststroke.md``; ``recordings`` holds the config's
    ``comparison.confidence``, ``poststroke`` and ``mass_bmi``, ``masses`` the groups' masses taken from their
    heights (``{group: kg}``)."""
    cmp_table = pd.read_csv(comparisons_csv) if _has_rows(comparisons_csv) else pd.DataFrame()
    fits, subjects, skipped = (read_table(p) for p in (fits_csv, subjects_csv, skipped_csv))
    about = {"poststroke": recordings["poststroke"], "mass_bmi": recordings["mass_bmi"], "masses_from_height": masses}
    level = recordings["comparison"]["confidence"]
    text = poststroke_markdown(fits, subjects, cmp_table, sources, level, skipped, about)
    with atomic_path(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return text


def _has_rows(path) -> bool:
    with open(path) as f:
        return bool(f.read().strip())
