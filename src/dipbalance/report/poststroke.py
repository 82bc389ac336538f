"""Section "Post-stroke balance from force-plate recordings" (``results/report/poststroke.md``; for groups of one's
own "Balance from force-plate recordings"): the study
tables (``poststroke_fits.csv``, ``poststroke_subject_fits.csv``, ``poststroke_comparisons.csv``,
``recording_skipped.csv``) in, Markdown out; no files. The prose is ``templates/poststroke.md``."""

from __future__ import annotations

from collections.abc import Mapping

import pandas as pd

from ..fit.recordings import PARAMS
from ..formatting import NOT_AVAILABLE as NA
from .markdown import Section
from .sections import POSTSTROKE, RECORDINGS
from .templates import fill

__all__ = ["poststroke_markdown"]


def _fit_table(fits: pd.DataFrame) -> list[str]:
    sim = "sim_rmse" in fits.columns
    head = "| group | subjects | records | " + " | ".join(PARAMS) + " | RMSE | at a bound |"
    head += " RMSE simulated (trials) |" if sim else ""
    lines = [head, "|" + " --- |" * (len(PARAMS) + 5 + sim)]
    for r in fits.to_dict("records"):
        cells = []
        for p in PARAMS:
            boot = ""
            if f"{p}_boot_lo" in r:
                boot = f"; boot. {NA(r.get(f'{p}_boot_lo'), '.3g')}–{NA(r.get(f'{p}_boot_hi'), '.3g')}"
            cells.append(f"{NA(r[p], '.3g')} (profile {NA(r[f'{p}_lo'], '.3g')}–{NA(r[f'{p}_hi'], '.3g')}{boot})")
        bound = r["at_bound"] if isinstance(r["at_bound"], str) and r["at_bound"] else "–"
        tail = f" {NA(r['sim_rmse'], '.3g')} ({int(r['sim_n_trials'])}) |" if sim else ""
        lines.append(
            f"| {r['group']} | {r['n_subjects']} | {r['n_records']} | {' | '.join(cells)} | {NA(r['rmse'], '.3g')} | "
            f"{bound} |" + tail
        )
    return lines


def _subject_lines(subjects: pd.DataFrame) -> list[str]:
    lines = ["| group | n | " + " | ".join(f"{p} median (IQR)" for p in PARAMS) + " | at a bound |"]
    lines.append("|" + " --- |" * (len(PARAMS) + 3))
    for g, s in subjects.groupby("group", sort=False):
        q = [s[p].quantile([0.5, 0.25, 0.75]).to_numpy() for p in PARAMS]
        bound = int(s["at_bound"].fillna("").astype(str).str.len().gt(0).sum())
        cells = " | ".join(f"{NA(m, '.3g')} ({NA(lo, '.3g')}–{NA(hi, '.3g')})" for m, lo, hi in q)
        lines.append(f"| {g} | {len(s)} | {cells} | {bound} of {len(s)} |")
    return lines


def _paired_line(r: Mapping, pct: str) -> str:
    c = {k: NA(r[k], ".3g") for k in ("median_diff", "median_diff_ci_lo", "median_diff_ci_hi")}
    c |= {k: NA(r[k], ".2g") for k in ("wilcoxon_p", "rank_biserial", "rank_biserial_ci_lo", "rank_biserial_ci_hi")}
    return (
        f"- {r['parameter']}, {r['group']} − {r['reference']} within people (n = {int(r['n_pairs'])}): median "
        f"difference {c['median_diff']} ({pct} CI {c['median_diff_ci_lo']} to {c['median_diff_ci_hi']}), "
        f"Wilcoxon p = {c['wilcoxon_p']}, rank-biserial r = {c['rank_biserial']} ({c['rank_biserial_ci_lo']} to "
        f"{c['rank_biserial_ci_hi']})"
    )


def _reference_line(r: Mapping, pct: str) -> str:
    keys = ("hedges_g", "hedges_g_ci_lo", "hedges_g_ci_hi", "prob_superiority", "mwu_p", "power")
    c = {k: NA(r[k], ".2g") for k in keys}
    return (
        f"- {r['parameter']}, {r['group']} (n = {int(r['n'])}) vs {r['reference']} (n = {int(r['n_reference'])}): "
        f"Hedges' g = {c['hedges_g']} ({pct} CI {c['hedges_g_ci_lo']} to {c['hedges_g_ci_hi']}), P(superiority) = "
        f"{c['prob_superiority']} (U test p = {c['mwu_p']}), power {c['power']} for an effect of this size"
    )


def _comparison_lines(cmp: pd.DataFrame, level: float) -> list[str]:
    pct = f"{100 * level:g} %"
    return [
        _paired_line(r, pct) if r["comparison"] == "paired" else _reference_line(r, pct) for r in cmp.to_dict("records")
    ]


def _skipped_lines(skipped: pd.DataFrame | None) -> list[str]:
    """The records left out (``on_bad_record: skip``): their count, and per group each with its reason; nothing if
    none was."""
    if skipped is None or not len(skipped):
        return []
    lines = ["### Records left out", "", fill("poststroke", "skipped", n=len(skipped)), ""]
    for g, rows in skipped.groupby("group", sort=False):
        lines.append(f"- {g}: {len(rows)} record{'s' if len(rows) != 1 else ''} left out")
        lines += [f"  - {r['path']}: {r['reason']}" for r in rows.to_dict("records")]
    return [*lines, ""]


def _masses_lines(about: Mapping) -> list[str]:
    """The groups whose masses were taken from their heights (``recordings.mass_bmi``), if any."""
    masses = about.get("masses_from_height") or {}
    if not masses:
        return []
    groups = ", ".join(f"{g} ({NA(m, '.3g')} kg)" for g, m in masses.items())
    return [fill("poststroke", "masses", bmi=NA(about["mass_bmi"], ".3g"), groups=groups), ""]


def poststroke_markdown(
    fits, subjects, cmp: pd.DataFrame, sources: Mapping, level: float, skipped=None, about: Mapping | None = None
) -> str:
    """The section on the recording groups as Markdown (first line its ``#`` title): ``sources`` maps each group
    to its source, ``level`` is the comparisons' confidence, ``skipped`` the records left out
    (``recording_skipped.csv``; a subsection listing them if there are any). ``about``: ``poststroke`` (the
    post-stroke study's title and wording, else "Balance from force-plate recordings" naming the groups; None:
    the post-stroke study's), ``masses_from_height`` (``{group: kg}``) and ``mass_bmi``, said when there are any."""
    about = {"poststroke": True} if about is None else about
    own = not about["poststroke"]
    intro = fill("poststroke", "intro_own", groups=", ".join(sources)) if own else fill("poststroke", "intro")
    lines = [
        intro,
        "",
        *[f"- {g}: {src}" for g, src in sources.items()],
        "",
        *_masses_lines(about),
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
    lines += _skipped_lines(skipped)
    title, heading = RECORDINGS if own else POSTSTROKE
    names = dict.fromkeys(fits["estimator"].astype(str)) if "estimator" in fits else ["of `recordings.estimator`"]
    estimator = ", ".join(names)
    lines += [fill("poststroke", "caveats_own" if own else "caveats", estimator=estimator), ""]
    return Section(title, "\n".join(lines), heading).markdown()
