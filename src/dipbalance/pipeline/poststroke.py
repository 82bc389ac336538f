"""The post-stroke study's aggregate stages (rules ``poststroke_tables``, ``fig_poststroke``,
``poststroke_report``): the study tables of every recording group, the comparisons of the per-subject
parameters between groups, the figure and the report section.

The per-group stages (each group's ``ip_trials.parquet``, its group and subject fits and the fitted
closed form) are :mod:`dipbalance.pipeline.recordings`; the statistics are :mod:`dipbalance.fit.poststroke`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ..fit.poststroke import comparisons, group_mean_sd, simulated_mean_ci, with_simulated_rmse
from ..fit.recordings import PARAMS
from ..io import atomic_path, read_table, write_table
from ..plots.recordings import plot_poststroke
from ..plots.style import save_figure

__all__ = [
    "poststroke_tables",
    "poststroke_figure",
    "poststroke_markdown",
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
) -> dict:
    """Rule ``poststroke_tables``: the groups' ``ip_trials``, fits and subject fits (in the order of ``names``)
    concatenated into ``out["ip"]``, ``out["fits"]`` (with :func:`with_simulated_rmse` of the groups'
    ``simulated.parquet`` in ``simulated_paths``), ``out["subjects"]``, and :func:`comparisons` into
    ``out["comparisons"]`` (CSV)."""
    tables = {
        "ip": pd.concat([read_table(p) for p in ip_paths], ignore_index=True),
        "fits": pd.concat([read_table(p) for p in fit_paths], ignore_index=True),
        "subjects": pd.concat([read_table(p) for p in subject_paths], ignore_index=True),
    }
    if simulated_paths:
        sim = pd.concat([read_table(p) for p in simulated_paths], ignore_index=True)
        tables["fits"] = with_simulated_rmse(tables["fits"], tables["ip"], sim)
    for t in tables.values():
        if not set(t["group"]) <= set(names):
            raise ValueError(f"poststroke tables: groups {sorted(set(t['group']))}, expected {list(names)}")
    tables["comparisons"] = comparisons(tables["subjects"], cmp)
    for key, t in tables.items():
        write_table(t, out[key])
    return tables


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
def _g(x, digits: int = 3) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def _fit_table(fits: pd.DataFrame) -> list[str]:
    sim = "sim_rmse" in fits.columns
    head = "| group | subjects | records | " + " | ".join(PARAMS) + " | RMSE | at a bound |"
    head += " RMSE simulated (trials) |" if sim else ""
    lines = [head, "|" + " --- |" * (len(PARAMS) + 5 + sim)]
    for r in fits.to_dict("records"):
        cells = []
        for p in PARAMS:
            boot = f"; boot. {_g(r.get(f'{p}_boot_lo'))}–{_g(r.get(f'{p}_boot_hi'))}" if f"{p}_boot_lo" in r else ""
            cells.append(f"{_g(r[p])} (profile {_g(r[f'{p}_lo'])}–{_g(r[f'{p}_hi'])}{boot})")
        bound = r["at_bound"] if isinstance(r["at_bound"], str) and r["at_bound"] else "–"
        tail = f" {_g(r['sim_rmse'])} ({int(r['sim_n_trials'])}) |" if sim else ""
        lines.append(
            f"| {r['group']} | {r['n_subjects']} | {r['n_records']} | {' | '.join(cells)} | {_g(r['rmse'])} | {bound} |"
            + tail
        )
    return lines


def _subject_lines(subjects: pd.DataFrame) -> list[str]:
    lines = ["| group | n | " + " | ".join(f"{p} median (IQR)" for p in PARAMS) + " | at a bound |"]
    lines.append("|" + " --- |" * (len(PARAMS) + 3))
    for g, s in subjects.groupby("group", sort=False):
        q = [s[p].quantile([0.5, 0.25, 0.75]).to_numpy() for p in PARAMS]
        bound = int(s["at_bound"].fillna("").astype(str).str.len().gt(0).sum())
        cells = " | ".join(f"{_g(m)} ({_g(lo)}–{_g(hi)})" for m, lo, hi in q)
        lines.append(f"| {g} | {len(s)} | {cells} | {bound} of {len(s)} |")
    return lines


def _comparison_lines(cmp: pd.DataFrame, level: float) -> list[str]:
    pct = f"{100 * level:g} %"
    lines = []
    for r in cmp.to_dict("records"):
        if r["comparison"] == "paired":
            lines.append(
                f"- {r['parameter']}, {r['group']} − {r['reference']} within people (n = {int(r['n_pairs'])}): median "
                f"difference {_g(r['median_diff'])} ({pct} CI {_g(r['median_diff_ci_lo'])} to "
                f"{_g(r['median_diff_ci_hi'])}), Wilcoxon p = {_g(r['wilcoxon_p'], 2)}, rank-biserial r = "
                f"{_g(r['rank_biserial'], 2)} ({_g(r['rank_biserial_ci_lo'], 2)} to {_g(r['rank_biserial_ci_hi'], 2)})"
            )
        else:
            lines.append(
                f"- {r['parameter']}, {r['group']} (n = {int(r['n'])}) vs {r['reference']} "
                f"(n = {int(r['n_reference'])}): "
                f"Hedges' g = {_g(r['hedges_g'], 2)} ({pct} CI {_g(r['hedges_g_ci_lo'], 2)} to "
                f"{_g(r['hedges_g_ci_hi'], 2)}), P(superiority) = {_g(r['prob_superiority'], 2)} (U test p = "
                f"{_g(r['mwu_p'], 2)}), power {_g(r['power'], 2)} for an effect of this size"
            )
    return lines


_CAVEATS = [
    "What this shows and does not show:",
    "",
    "- Shown: each group's mean IP curve from the raw recordings with the source's estimator, the best-fit "
    "(β, σr, ω) of the cross-weighted controller's closed form (pointwise at the band centres, regression "
    "slope) with profile and bootstrap intervals, the same per subject, and the comparisons of the "
    "per-subject parameters.",
    "- The simulated confirmation (column RMSE simulated; figure panel a, crosses): each group's refined "
    "(β, σr, ω) with α = 1e6, Q = I4 and the group's body, simulated with `simulation.trials` trials through "
    "the study's trial path (`results/sim/fitted/recording-<group>/`) and analysed with the recordings' "
    "estimator, but at the simulation's rate and length (`simulation.fs`, `simulation.duration`; the "
    "recordings are 100 Hz and ~60 s), with one foot force (the model has one) and no force-plate noise. "
    "Its RMSE is that of the trials' mean curve against the group mean; it differs from the closed form's "
    "by the estimator's bias and the Monte Carlo error of the mean.",
    "- Not shown: the profile intervals treat the 11 bands as independent, which they are not; "
    "a parameter flagged at a bound (ω near the limit where R stops being positive definite, or a grid edge) "
    "has an optimum at or beyond the grid and its interval is one-sided. The intervals are sets of grid values, "
    "so a refined optimum off the grid can lie outside its profile interval.",
    "- Each subject is fitted with the group's body (de Leva from the group's mean mass and height; the "
    "subjects' masses are not in the data), and a post-stroke subject has one trial, so a subject's bootstrap "
    "is over one or two leg-records at most and left out where there is one.",
    "- The within-person test has as many pairs as post-stroke subjects, and the per-subject parameters it "
    "compares are point estimates, many at a bound; a non-significant test is not evidence of no difference "
    "(the power of each comparison with the reference is given for an effect of the observed size, which "
    "overstates the power for the true effect). No correction for the multiple comparisons is made.",
]


def poststroke_markdown(fits, subjects, cmp: pd.DataFrame, sources: Mapping, level: float) -> str:
    """The report section "Post-stroke balance from force-plate recordings" as markdown (first line its
    ``#`` title)."""
    lines = [
        "# Post-stroke balance from force-plate recordings",
        "",
        'Beyond the paper (its conclusion\'s "aged and impaired populations"): the post-stroke study of '
        "Shiozawa, Sugimoto-Dimitrova, Gruben & Hogan (under review) from the raw force-plate recordings "
        "(tables `results/tables/recording_ip.csv`, `poststroke_fits.csv`, `poststroke_subject_fits.csv`, "
        "`poststroke_comparisons.csv`; figure `fig_poststroke`). Groups and sources:",
        "",
        *[f"- {g}: {src}" for g, src in sources.items()],
        "",
        "### Group fits",
        "",
        *_fit_table(fits),
        "",
        "### Per subject",
        "",
        *_subject_lines(subjects),
        "",
    ]
    if len(cmp):
        lines += ["### Comparisons of the per-subject parameters", "", *_comparison_lines(cmp, level), ""]
    return "\n".join(lines + _CAVEATS + [""])


def write_poststroke_report(fits_csv, subjects_csv, comparisons_csv, sources: Mapping, cmp: Mapping, out) -> str:
    """Rule ``poststroke_report``: :func:`poststroke_markdown` of the tables -> ``results/report/poststroke.md``."""
    cmp_table = pd.read_csv(comparisons_csv) if _has_rows(comparisons_csv) else pd.DataFrame()
    text = poststroke_markdown(read_table(fits_csv), read_table(subjects_csv), cmp_table, sources, cmp["confidence"])
    with atomic_path(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return text


def _has_rows(path) -> bool:
    with open(path) as f:
        return bool(f.read().strip())
