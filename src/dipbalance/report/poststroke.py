"""Section "Post-stroke balance from force-plate recordings" (``results/report/poststroke.md``; for groups of one's
own "Balance from force-plate recordings"): the study
tables (``poststroke_fits.csv``, ``poststroke_subject_fits.csv``, ``poststroke_comparisons.csv``,
``recording_skipped.csv``) in, Markdown out; no files. The prose is ``templates/poststroke.md``."""

from __future__ import annotations

import math
from collections.abc import Mapping

import pandas as pd

from ..fit.recordings import PARAMS
from ..formatting import NOT_AVAILABLE as NA
from .markdown import Section
from .sections import POSTSTROKE, RECORDINGS
from .templates import fill

__all__ = ["poststroke_markdown"]


#: How the report names a bound (:func:`dipbalance.fit.engine.optimum_bounds`).
BOUND_LABELS = {"grid_min": "grid min", "grid_max": "grid max", "valid_min": "R edge", "valid_max": "R edge"}
#: Significant digits per parameter: omega's valid edge (core.study.omega_limit) lies so close to +/-1 that three
#: digits would round it to the invalid +/-1.
DIGITS = {"beta": ".3g", "sigma_r": ".3g", "omega": ".4g"}


def _end(r: Mapping, p: str, end: str) -> str:
    """One end of a profile interval, marked with what sets it when not the data alone: the parameter's own
    bound (an open end), or another parameter's bound at that end (``omega:valid_max``)."""
    v = NA(r[f"{p}_{end}"], DIGITS[p])
    b = r[f"{p}_{end}_bound"] if isinstance(r[f"{p}_{end}_bound"], str) else ""
    if not b:
        return v
    marks = [f"{o} at {BOUND_LABELS[k]}" for o, k in (x.split(":") for x in b.split(","))] if ":" in b else []
    return f"{v} [{'; '.join(marks) or BOUND_LABELS[b]}]"


def _bounds(r: Mapping) -> str:
    """The parameters whose optimum lies at a bound, each with the bound's name; "–" for none."""
    named = [
        f"{p} at {BOUND_LABELS[r[f'{p}_bound']]}"
        for p in PARAMS
        if isinstance(r[f"{p}_bound"], str) and r[f"{p}_bound"]
    ]
    return ", ".join(named) or "–"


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
                boot = f"; boot. {NA(r.get(f'{p}_boot_lo'), '.3g')} to {NA(r.get(f'{p}_boot_hi'), '.3g')}"
            cells.append(f"{NA(r[p], DIGITS[p])} (profile {_end(r, p, 'lo')} to {_end(r, p, 'hi')}{boot})")
        tail = f" {NA(r['sim_rmse'], '.3g')} ({int(r['sim_n_trials'])}) |" if sim else ""
        lines.append(
            f"| {r['group']} | {r['n_subjects']} | {r['n_records']} | {' | '.join(cells)} | {NA(r['rmse'], '.3g')} | "
            f"{_bounds(r)} |" + tail
        )
    return lines


def _subject_lines(subjects: pd.DataFrame) -> list[str]:
    lines = [
        "| group | n | "
        + " | ".join(f"{p} median (IQR)" for p in PARAMS)
        + f" | at a bound ({', '.join(PARAMS)}; any) |"
    ]
    lines.append("|" + " --- |" * (len(PARAMS) + 3))
    for g, s in subjects.groupby("group", sort=False):
        q = [s[p].quantile([0.5, 0.25, 0.75]).to_numpy() for p in PARAMS]
        per = [int(s[f"{p}_bound"].fillna("").astype(str).str.len().gt(0).sum()) for p in PARAMS]
        bound = int(s["at_bound"].fillna("").astype(str).str.len().gt(0).sum())
        cells = " | ".join(f"{NA(m, '.3g')} ({NA(lo, '.3g')}–{NA(hi, '.3g')})" for m, lo, hi in q)
        lines.append(f"| {g} | {len(s)} | {cells} | {', '.join(map(str, per))}; {bound} of {len(s)} |")
    return lines


def _holm(r: Mapping, p: str, level: float) -> str:
    """The test's p, its Holm-adjusted p and the wording the adjusted p supports at ``level``."""
    c = {k: NA(r[k], ".2g") for k in (p, "holm_p")}
    if not math.isfinite(r[p]):
        return "p not available"
    if r["holm_p"] < level:
        verdict = f"differs after Holm's correction (adjusted p < {level:g})"
    elif r[p] < level:
        verdict = "not significant after Holm's correction"
    else:
        verdict = "not significant"
    return f"p = {c[p]}, Holm-adjusted p = {c['holm_p']}: {verdict}"


def _paired_line(r: Mapping, pct: str, level: float) -> str:
    c = {k: NA(r[k], ".3g") for k in ("median_diff", "median_diff_ci_lo", "median_diff_ci_hi")}
    c |= {k: NA(r[k], ".2g") for k in ("rank_biserial", "rank_biserial_ci_lo", "rank_biserial_ci_hi")}
    return (
        f"- {r['parameter']}, {r['group']} − {r['reference']} within people (n = {int(r['n_pairs'])}): median "
        f"difference {c['median_diff']} ({pct} CI {c['median_diff_ci_lo']} to {c['median_diff_ci_hi']}), "
        f"rank-biserial r = {c['rank_biserial']} ({c['rank_biserial_ci_lo']} to {c['rank_biserial_ci_hi']}); "
        f"Wilcoxon {_holm(r, 'wilcoxon_p', level)}"
    )


def _reference_line(r: Mapping, pct: str, level: float) -> str:
    keys = ("hedges_g", "hedges_g_ci_lo", "hedges_g_ci_hi", "prob_superiority", "power")
    c = {k: NA(r[k], ".2g") for k in keys}
    return (
        f"- {r['parameter']}, {r['group']} (n = {int(r['n'])}) vs {r['reference']} (n = {int(r['n_reference'])}): "
        f"Hedges' g = {c['hedges_g']} ({pct} CI {c['hedges_g_ci_lo']} to {c['hedges_g_ci_hi']}), P(superiority) = "
        f"{c['prob_superiority']}, power {c['power']} for an effect of this size; U test {_holm(r, 'mwu_p', level)}"
    )


def _comparison_lines(cmp: pd.DataFrame, confidence: float) -> list[str]:
    pct, level = f"{100 * confidence:g} %", 1 - confidence
    return [
        fill("poststroke", "comparisons", m=len(cmp), level=f"{level:g}"),
        "",
        *(
            _paired_line(r, pct, level) if r["comparison"] == "paired" else _reference_line(r, pct, level)
            for r in cmp.to_dict("records")
        ),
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
    to its source, ``level`` is the comparisons' confidence (their
    significance level ``1 - level``), ``skipped`` the records left out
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
