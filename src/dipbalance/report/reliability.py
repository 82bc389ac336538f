"""Section "Test-retest reliability of the intersection point" (``results/report/reliability.md``): the
reliability tables (``reliability.csv``, ``reliability_curve.csv``, ``reliability_measures.csv``) in, Markdown
out; no files. The prose is ``templates/reliability.md``."""

from __future__ import annotations

import pandas as pd

from ..fit.reliability import ReliabilitySettings, shortest_length
from ..formatting import NumberStyle
from .markdown import Section, table_line
from .sections import RELIABILITY
from .templates import fill

__all__ = ["reliability_markdown"]

#: The section's numbers: ``n/a`` for a missing value, ``∞`` for trials that no number of trials reaches.
NUMBER = NumberStyle(missing="n/a", infinite="∞")


def _r(v) -> str:
    """A coefficient to 2 decimals, a negative that rounds to zero written as 0.00."""
    return NUMBER(round(float(v), 2) + 0.0, ".2f")


def _ci(row, name: str) -> str:
    return f"{_r(row[name])} ({_r(row[name + '_lo'])}–{_r(row[name + '_hi'])})"


def _trials(row, targets, suffix: str = "") -> str:
    return " / ".join(NUMBER(row[f"trials_{round(100 * t):02d}{suffix}"], ".0f") for t in targets)


def _curve_table(curve: pd.DataFrame, targets) -> list[str]:
    tgt = " / ".join(f"{t:g}" for t in targets)
    head = ["estimator", "leg", "length (s)", "n × k", "ICC(A,1)", "ICC(C,1)", "median band ICC(A,1)"]
    lines = [table_line([*head, f"trials for {tgt}"]), "|" + " --- |" * (len(head) + 1)]
    for r in curve.to_dict("records"):
        lines.append(
            table_line(
                [
                    str(r["estimator"]),
                    str(r["leg"]),
                    NUMBER(r["length_s"], "g"),
                    f"{int(r['n_subjects'])} × {int(r['n_trials'])}",
                    _ci(r, "icc_a1"),
                    _ci(r, "icc_c1"),
                    _r(r["median_band_icc_a1"]),
                    _trials(r, targets, "_lo"),
                ]
            )
        )
    return lines


def _length(v) -> str:
    return "none of the lengths tested" if pd.isna(v) else f"{NUMBER(v, 'g')} s"


def _length_lines(curve: pd.DataFrame, targets) -> list[str]:
    lines = []
    for t in targets:
        point, lower = shortest_length(curve, t), shortest_length(curve, t, "icc_a1_lo")
        lines += ["", fill("reliability", "lengths", target=f"{t:g}"), ""]
        for p, lo in zip(point.to_dict("records"), lower.to_dict("records")):
            lines.append(
                f"- {p['estimator']}, {p['leg']} leg: by the estimate {_length(p['length_s'])}; "
                f"by its lower limit {_length(lo['length_s'])}"
            )
    return lines


def _band_table(bands: pd.DataFrame) -> list[str]:
    """Per band at the longest length, of the first definition (the fits'; each has its own frequencies)."""
    longest = bands["length_s"].max()
    first = bands["estimator"].iloc[0]
    d = bands[(bands["length_s"] == longest) & (bands["estimator"] == first)]
    keys = list(dict.fromkeys(zip(d["estimator"], d["leg"])))
    head = ["f (Hz)", *(f"{e}, {leg}: ICC(A,1); ICC(C,1); MDC95" for e, leg in keys)]
    others = len(set(bands["estimator"])) - 1
    where = f" (the other {others} definitions' in `results/tables/reliability.csv`)" if others else ""
    lines = [f"Per band at {NUMBER(longest, 'g')} s, {first}{where}:", "", table_line(head), "|" + " --- |" * len(head)]
    by = d.set_index(["estimator", "leg", "f_hz"])
    for f in sorted(d["f_hz"].unique()):
        cells = [NUMBER(f, "g")]
        for e, leg in keys:
            r = by.loc[(e, leg, f)]
            cells.append(f"{_ci(r, 'icc_a1')}; {_r(r['icc_c1'])}; {NUMBER(r['mdc95'], '.3f')}")
        lines.append(table_line(cells))
    return lines


def _measure_table(measures: pd.DataFrame, targets) -> list[str]:
    head = ["measure", "estimator", "leg", "length (s)", "n × k", "mean", "ICC(A,1)", "ICC(C,1)", "SEM", "MDC95"]
    head += [f"trials for {' / '.join(f'{t:g}' for t in targets)}", "at a bound"]
    lines = [table_line(head), "|" + " --- |" * len(head)]
    for r in measures.to_dict("records"):
        cells = [str(r["measure"]), str(r["estimator"]), str(r["leg"]), NUMBER(r["length_s"], "g")]
        cells += [f"{int(r['n_subjects'])} × {int(r['n_trials'])}", NUMBER(r["mean"], ".3g")]
        cells += [_ci(r, "icc_a1"), _ci(r, "icc_c1"), NUMBER(r["sem"], ".3g"), NUMBER(r["mdc95"], ".3g")]
        cells += [_trials(r, targets), str(int(r["n_at_bound"]))]
        lines.append(table_line(cells))
    return lines


def reliability_markdown(
    bands: pd.DataFrame, curve: pd.DataFrame, measures: pd.DataFrame, settings: ReliabilitySettings, source: str
) -> str:
    """The section as Markdown (first line its ``#`` title): the study tables, the settings they were made
    with (``recordings.reliability``) and the source of their group."""
    intro = fill(
        "reliability",
        "intro",
        group=", ".join(dict.fromkeys(curve["group"].astype(str))),
        source=source,
        n_subjects=int(curve["n_subjects"].min()),
        n_trials=int(curve["n_trials"].min()),
        lengths=", ".join(f"{v:g}" for v in settings.trial_lengths),
        estimators=", ".join(dict.fromkeys(curve["estimator"].astype(str))),
        level=f"{100 * settings.confidence:g} %",
        n_boot=settings.n_boot,
        seed=settings.seed,
    )
    lines = [intro, "", "### Whole curve", "", *_curve_table(curve, settings.targets)]
    lines += [*_length_lines(curve, settings.targets), "", "### Per band", "", *_band_table(bands), ""]
    lines += ["### Mean CoP velocity and fitted parameters", "", *_measure_table(measures, settings.targets), ""]
    title, heading = RELIABILITY
    return Section(title, "\n".join([*lines, fill("reliability", "caveats"), ""]), heading).markdown()
