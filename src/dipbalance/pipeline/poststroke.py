"""The recording groups' aggregate stages (rules ``poststroke_tables``, ``fig_poststroke``, ``fig_records``,
``poststroke_report``): the study tables of every recording group (with each group's mean +/- SD curve), the
comparisons of the per-subject parameters between groups, the figures and the report section (its text:
:mod:`dipbalance.report.poststroke`).

The per-group stages (each group's ``ip_trials.parquet``, its group and subject fits and the fitted
closed form) are :mod:`dipbalance.pipeline.recordings`; the statistics are :mod:`dipbalance.fit.poststroke`.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from ..fit.poststroke import comparisons, group_mean_sd, simulated_mean_ci, with_simulated_rmse
from ..io import atomic_path, read_table, write_table
from ..plots.recordings import plot_poststroke, plot_records
from ..plots.style import save_figure
from ..report.poststroke import poststroke_markdown
from .job import Job
from .recordings import SKIPPED_COLUMNS

__all__ = [
    "poststroke_tables",
    "poststroke_figure",
    "records_figure",
    "write_poststroke_report",
]


def poststroke_tables(job: Job) -> dict:
    """Rule ``poststroke_tables``: the groups' ``ip_trials``, fits and subject fits (``input.ip``,
    ``input.fits``, ``input.subjects``, in the order of ``params.names``) concatenated into ``output.ip``,
    ``output.fits`` (with :func:`with_simulated_rmse` of the groups' ``simulated.parquet`` in
    ``input.simulated``, if any), ``output.subjects``, the records each group left out (``skipped.csv`` in
    ``input.skipped``, if given) into ``output.skipped``, and :func:`comparisons` (``params.recordings.comparison``)
    into ``output.comparisons`` (CSV); with ``output.curve``, each group's mean +/- SD curve after the 3-SD rule
    (:func:`group_mean_sd`, ratio and metres)."""
    i, out, names = job.input, job.output, job.params.names
    tables = {k: pd.concat([read_table(p) for p in i[k]], ignore_index=True) for k in ("ip", "fits", "subjects")}
    if i.get("skipped"):
        tables["skipped"] = _concat_skipped([read_table(p) for p in i.skipped])
    if i.get("simulated"):
        sim = pd.concat([read_table(p) for p in i.simulated], ignore_index=True)
        tables["fits"] = with_simulated_rmse(tables["fits"], tables["ip"], sim)
    for t in tables.values():
        if not set(t["group"]) <= set(names):
            raise ValueError(f"poststroke tables: groups {sorted(set(t['group']))}, expected {list(names)}")
    tables["comparisons"] = comparisons(tables["subjects"], job.params.recordings["comparison"])
    if "curve" in out:
        tables["curve"] = group_mean_sd(tables["ip"])
    for key, t in tables.items():
        write_table(t, out[key])
    return tables


def _concat_skipped(parts: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """The groups' skipped records in one table (its columns also when no group skipped any)."""
    rows = [t for t in parts if len(t)]
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=SKIPPED_COLUMNS)


def poststroke_figure(job: Job) -> None:
    """Rule ``fig_poststroke``: :func:`~dipbalance.plots.recordings.plot_poststroke` of the study tables
    (``input.ip``, ``input.fits``, ``input.subjects``) and the groups' fitted curves (``input.curves``), with the
    simulated confirmations (mean and 95 % CI of the fitted sets' trials) of ``input.simulated``, if any."""
    i, simulated = job.input, job.input.get("simulated")
    models = pd.concat([read_table(p) for p in i.curves], ignore_index=True)
    sims = simulated_mean_ci(pd.concat([read_table(p) for p in simulated], ignore_index=True)) if simulated else None
    tables = [group_mean_sd(read_table(i.ip)), models, read_table(i.fits), read_table(i.subjects)]
    save_figure(plot_poststroke(*tables, job.params.figures, sims), job.output.figures)


# ============================================================================ report
def records_figure(job: Job) -> None:
    """Rule ``fig_records``: :func:`~dipbalance.plots.recordings.plot_records` of ``input.ip``
    (``recording_ip.csv``) and ``input.curve`` (``recording_curve.csv``)."""
    fig = plot_records(read_table(job.input.ip), read_table(job.input.curve), job.params.figures)
    save_figure(fig, job.output.figures)


def write_poststroke_report(job: Job) -> str:
    """Rule ``poststroke_report``: :func:`dipbalance.report.poststroke.poststroke_markdown` of the tables
    (``input.fits``, ``input.subjects``, ``input.comparisons``; the records left out: ``input.skipped``) ->
    ``output.md`` (``results/report/poststroke.md``); ``params.recordings`` holds the config's
    ``comparison.confidence``, ``poststroke`` and ``mass_bmi``, ``params.sources`` each group's ``source``,
    ``params.masses`` the groups' masses taken from their heights (``{group: kg}``)."""
    i, p = job.input, job.params
    recordings, sources = p.recordings, {g: v["source"] for g, v in p.sources.items()}
    cmp_table = pd.read_csv(i.comparisons) if _has_rows(i.comparisons) else pd.DataFrame()
    fits, subjects, skipped = (read_table(i[k]) for k in ("fits", "subjects", "skipped"))
    about = {"poststroke": recordings["poststroke"], "mass_bmi": recordings["mass_bmi"], "masses_from_height": p.masses}
    level = recordings["comparison"]["confidence"]
    text = poststroke_markdown(fits, subjects, cmp_table, sources, level, skipped, about)
    with atomic_path(job.output.md) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return text


def _has_rows(path) -> bool:
    with open(path) as f:
        return bool(f.read().strip())
