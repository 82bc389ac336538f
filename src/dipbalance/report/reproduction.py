"""The reproduction report (``results/report/reproduction.md``): claim rows in, Markdown out; no files.

:func:`render_markdown` composes the report from its sections: the headline, the three-outcome rule, the
claims, one table row per claim, quantity and body model (:func:`results_table`), what changed from the
previous verdicts, and the notes; then the sections beyond the paper that it is given. The rows come from
:func:`dipbalance.claims.evaluate`; the paper's numbers in the text from ``claims/paper.json``
(:func:`paper_values`); the prose from ``templates/reproduction.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats as _st

from ..claims.claims import CLAIMS, HIGH_FREQUENCY_HZ, MISPRINT_ALPHA, Claim, Context
from ..claims.paper import points
from ..claims.verdict import DIFFERS, INCONCLUSIVE, NA, REPRODUCED, ReplicateRow, Row, Settings
from ..core.inference import band_reading
from ..formatting import EXPONENT, PLAIN, TYPESET, format_window
from .markdown import Section, cell, compose, table_line
from .templates import fill

__all__ = [
    "TITLE",
    "paper_values",
    "render_markdown",
    "plain_name",
    "verdict_rules",
    "headline",
    "results_table",
    "changes_section",
    "printed_pm_section",
    "distribution_section",
    "replicate_section",
    "explain",
]

TITLE = "Reproduction report: Shiozawa et al. (2021)"
_SYMBOL = {"alpha": "α", "beta": "β", "sigma_r": "σr"}


def paper_values(paper: Mapping) -> dict[str, str]:
    """The paper's numbers that the report's prose quotes (``paper.json``), formatted as the text prints them."""
    d, c = paper["design"], paper["claims"]
    best = d["best_fit"]
    crossing = dict(points(c["6"]["crossing_hz"], "alpha"))
    (alpha_printed,) = (a for a in crossing if a in MISPRINT_ALPHA)
    diffs = points(c["10"]["diff_high"], "sigma_r")
    ankle = next((s, v) for s, v in diffs if s > best["sigma_r"])  # more ankle noise than the best fit
    hip = next((s, v) for s, v in diffs if s < best["sigma_r"])
    at_best = next(v for s, v in diffs if math.isclose(s, best["sigma_r"]))
    change = dict(points(c["9"]["asymptote_change"], "sigma_r"))
    width = d["band_width_hz"]["value"]
    decimals = int(c["2"]["human_asymptote"]["decimals"])  # the paper's last digit of an IP/CoM value
    return {
        "paper_trials": PLAIN(d["trials_per_set"]["value"]),
        "half_unit": TYPESET(0.5 * 10.0**-decimals, f".{decimals + 1}f"),
        "band_width": TYPESET(width),
        "crossing_best_fit": TYPESET(crossing[best["alpha"]]),
        "crossing_read": TYPESET(band_reading(crossing[best["alpha"]], width)[0]),
        "low_window": format_window(d["low_window_hz"]["value"]),
        "high_window": format_window(d["high_window_hz"]["value"]),
        "confidence": TYPESET(100 * d["confidence"]["value"]),
        "diff_high_printed": TYPESET(c["4"]["diff_high"]["printed"]),
        "human_asymptote": TYPESET(c["2"]["human_asymptote"]["value"]),
        "sim_asymptote": TYPESET(c["3"]["sim_asymptote"]["value"]),
        "sigma_r_more_ankle": TYPESET(ankle[0]),
        "diff_more_ankle": TYPESET(ankle[1]),
        "change_more_ankle": TYPESET(100 * change[ankle[0]]),
        "sigma_r_more_hip": TYPESET(hip[0]),
        "diff_more_hip": TYPESET(hip[1]),
        "diff_best_fit": TYPESET(at_best),
        "alpha_printed": EXPONENT(alpha_printed),
        "alpha_read": EXPONENT(MISPRINT_ALPHA[alpha_printed]),
        "alpha_best_fit": EXPONENT(best["alpha"]),
        "crossing_printed": TYPESET(crossing[alpha_printed]),
        "com_height": TYPESET(c["1"]["com_height_m"]["value"]),
        "reference_beta_high": TYPESET(c["8"]["worsen_high"]["reference_beta"]),
        "reference_beta_low": TYPESET(c["8"]["worsen_low"]["reference_beta"]),
    }


def plain_name(quantity: str, claim: int, ctx: Context) -> str:
    """The quantity in words (``diff_low`` -> "mean difference 1.2–2.6 Hz, simulation − human")."""
    lab, pv = ctx.labels(), paper_values(ctx.paper)
    sign = "simulation − human" if ctx.sign == "sim_minus_human" else "human − simulation"
    base, _, arg = quantity.partition(" ")
    at = ""
    if arg:
        k, _, v = arg.partition("=")
        at = f", {_SYMBOL.get(k, k)} {v}"
    names = {
        "com_z_min": "lowest simulated CoM height",
        "com_z_max": "highest simulated CoM height",
        "asymptote": ("human" if claim == 2 else "best-fit simulation's") + f" mean IP/CoM over {lab['high']}",
        "diff_low": f"mean difference {lab['low']}, {sign}",
        "diff_high": f"mean difference {lab['high']}, {sign}",
        "significant_bands": "bands whose mean IP/CoM differs from 1 (t-test)",
        "crossing_hz": "crossing frequency (IP height = CoM height), interpolated",
        "best_beta_low": f"β with the smallest |difference| over {lab['low']}",
        "abs_diff_low": f"|mean difference| over {lab['low']}",
        "worsen_high": f"rise of the |difference| over {lab['high']} against β {pv['reference_beta_high']}",
        "worsen_low": f"rise of the |difference| over {lab['low']} against β {pv['reference_beta_low']}",
        "asymptote_change": "relative change of the asymptote against the best fit",
        "min_ip_minus_c_m": f"single pendulum: smallest IP − c at ≥ {HIGH_FREQUENCY_HZ:g} Hz",
        "max_bound_ratio": f"largest of the σr = 0 and ∞ bounds over {lab['high']}",
        "curves_inside_bounds": "σr curves between the bounds",
        "decreasing_sets": "sets whose IP height decreases with frequency",
    }
    return names.get(base, base) + at


def verdict_rules(settings: Settings, paper: Mapping) -> str:
    """The three-outcome rule, as implemented in :mod:`dipbalance.claims.outcome`, in one paragraph and a list."""
    return fill(
        "reproduction",
        "rules",
        level=PLAIN(settings.level),
        bootstrap=f"{settings.bootstrap:,}",
        bootstrap_seed=settings.bootstrap_seed,
        margin_ip_ratio=PLAIN(settings.margin_ip_ratio),
        margin_crossing_hz=PLAIN(settings.margin_crossing_hz),
        stability=PLAIN(100 * settings.stability),
        **paper_values(paper),
    )


def _paper_cell(r: Row) -> str:
    if r.quantity_kind == "category" and r.statement:
        return r.statement
    if math.isnan(r.paper):
        return "–"
    spec = f".{r.decimals}f"
    s = TYPESET(r.paper, spec)
    if math.isfinite(r.paper_reading) and abs(r.paper_reading - r.paper) > 1e-12:
        reading, se = (TYPESET(v, spec) for v in (r.paper_reading, r.paper_se))
        s += f" (read as {reading} ± {se})"
    return s


def _ours_cell(r: Row) -> str:
    if r.outcome == NA and math.isnan(r.ours):
        return "–"
    spec = f".{r.decimals}f"
    if r.quantity_kind == "category":
        return r.finding or TYPESET(r.ours, spec)
    s = TYPESET(r.ours, spec)
    if r.n_boot == 0 and (r.mc_se == 0 or math.isnan(r.mc_se)):
        return s + " (no Monte Carlo)" if r.mc_se == 0 else s + " (not resampled)"
    se = TYPESET(r.mc_se, f".{r.decimals + 1}f")
    lo, hi = (TYPESET(v, spec) for v in (r.ci_low, r.ci_high))
    return s + f" ± {se} [{lo}, {hi}]"


def _test_cell(r: Row) -> str:
    if r.quantity_kind == "category" or math.isnan(r.p_tost):
        return "–"
    holm = f", Holm p {r.holm_p:.2g}" if math.isfinite(r.holm_p) else ""
    return f"TOST p {r.p_tost:.2g}{holm}"


def _outcome_cell(r: Row) -> str:
    s = f"**{r.outcome}**" if r.outcome in (DIFFERS, INCONCLUSIVE) else r.outcome
    if r.restates:
        s += f" (restates {r.restates})"
    return s + (" — seed-dependent" if r.seed_dependent else "")


def _agreement_cell(r: Row) -> str:
    if r.n_boot == 0 and r.agreement_kind == "bootstrap":
        return "– (no Monte Carlo)" if r.mc_se == 0 else "– (not resampled)"
    return "–" if math.isnan(r.stability) else f"{100 * r.stability:.0f} % ({r.agreement_kind})"


def results_table(rows: Sequence[Row], ctx: Context) -> list[str]:
    """One line per claim, quantity and body model; ± is the bootstrap SE only."""
    out = [
        fill("reproduction", "results_legend"),
        "",
        "| # | body model | quantity | paper | ours ± SE [95 % interval] | closed form | margin | test | outcome | "
        "agreement |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = [
            str(r.claim),
            r.body_model,
            f"{plain_name(r.quantity, r.claim, ctx)} (`{r.quantity}`" + (f", {r.unit})" if r.unit else ")"),
            _paper_cell(r),
            _ours_cell(r),
            TYPESET(r.closed_form, f".{r.decimals}f"),
            "category" if r.quantity_kind == "category" else f"±{r.margin:.3g}" + (f" {r.unit}" if r.unit else ""),
            _test_cell(r),
            _outcome_cell(r),
            _agreement_cell(r),
        ]
        out.append(table_line(cells))
    return out


def headline(rows: Sequence[Row], models: Sequence[str]) -> list[str]:
    """How many distinct quantities are reproduced, differ, are inconclusive (restatements counted once)."""
    distinct = [r for r in rows if not r.restates]
    counts = lambda rs: {o: sum(r.outcome == o for r in rs) for o in (REPRODUCED, DIFFERS, INCONCLUSIVE, NA)}  # noqa: E731
    c = counts(distinct)
    judged = c[REPRODUCED] + c[DIFFERS] + c[INCONCLUSIVE]
    lines = [
        f"**{judged} distinct claimed quantities judged: {c[REPRODUCED]} reproduced, {c[DIFFERS]} differ, "
        f"{c[INCONCLUSIVE]} inconclusive** ({len(rows) - len(distinct)} further rows restate one of them; "
        f"{c[NA]} without a paper value or not run).",
        "",
    ]
    for m in models:
        cm = counts([r for r in distinct if r.body_model == m])
        lines.append(f"- `{m}`: {cm[REPRODUCED]} reproduced, {cm[DIFFERS]} differ, {cm[INCONCLUSIVE]} inconclusive")
    return lines


def _why_changed(r: Row, level: float, pv: Mapping) -> str:
    if r.restates:
        return f"judged once, at {r.restates}"
    if r.claim == 1:
        return f"tolerance measured from the upright CoM height, not the rounded {pv['com_height']} m"
    if r.quantity_kind == "category":
        return "judged as the paper's statement against our finding, not by z"
    why = []
    if r.quantity.startswith("crossing_hz"):
        why.append(f"interpolated crossing against the band's middle (SD {pv['band_width']}/√12), not band centres")
    if r.outcome == INCONCLUSIVE and r.verdict == DIFFERS:
        if math.isfinite(r.holm_p) and r.holm_p >= level and r.p < level:
            why.append(f"not significant after Holm (p {r.p:.2g} → {r.holm_p:.2g})")
        if abs(r.ours - r.paper_reading) <= r.margin:
            why.append(f"the difference lies inside the margin ±{r.margin:g}")
    if r.outcome == INCONCLUSIVE and r.verdict == REPRODUCED:
        why.append(f"not shown equivalent within ±{r.margin:g} (TOST p {r.p_tost:.2g}); p ≥ {level:g} alone is not")
    if r.outcome == REPRODUCED and r.verdict == DIFFERS:
        why.append(f"equivalent within ±{r.margin:g} (TOST p {r.p_tost:.2g}) although p < {level:g}")
    if r.outcome == DIFFERS and r.verdict != DIFFERS:
        why.append("outside the margin and significant after Holm")
    return "; ".join(why) or "the paper's value read continuously"


def changes_section(rows: Sequence[Row], settings: Settings, paper: Mapping) -> list[str]:
    """Rows whose outcome is not the previous rule's verdict, and why."""
    changed = [r for r in rows if r.outcome != r.verdict]
    if not changed:
        return ["Every outcome equals the previous verdict."]
    pv = paper_values(paper)
    out = [
        f"{len(changed)} of {len(rows)} rows changed.",
        "",
        "| # | body model | quantity | previous verdict | outcome | why |",
        "|---|---|---|---|---|---|",
    ]
    out += [table_line(_key(r) + [r.verdict, r.outcome, _why_changed(r, settings.level, pv)]) for r in changed]
    return out


def printed_pm_section(rows: Sequence[Row], paper: Mapping) -> list[str]:
    """The paper's printed ± (a CI across frequency bands) beside the same statistic of ours, after what is
    known of the human curve's own uncertainty (Fig. 4's caption says the same)."""
    sel = [r for r in rows if math.isfinite(r.paper_pm) or math.isfinite(r.ours_pm)]
    if not sel:
        return ["None."]
    out = [
        fill("reproduction", "printed_pm_legend"),
        "",
        fill("reproduction", "human_spread", **paper_values(paper)),
        "",
        "| # | body model | quantity | paper ± | ours ± |",
        "|---|---|---|---|---|",
    ]
    for r in sel:
        paper, paper_pm, ours, ours_pm = (
            TYPESET(v, f".{r.decimals}f") for v in (r.paper, r.paper_pm, r.ours, r.ours_pm)
        )
        out.append(table_line(_key(r) + [f"{paper} ± {paper_pm}", f"{ours} ± {ours_pm}"]))
    return out


def _key(r) -> list[str]:
    return [str(r.claim), r.body_model, r.quantity]


def _grouped(rows: Sequence[Row], attr: str) -> list[str]:
    """``- claim n, quantities (models): text`` for each distinct non-empty ``attr`` of a claim."""
    seen: dict = {}
    for r in rows:
        t = getattr(r, attr)
        if t:
            qs, ms = seen.setdefault((r.claim, t), ({}, {}))
            qs[r.quantity], ms[r.body_model] = None, None
    return [f"- claim {c}, {', '.join(qs)} ({', '.join(ms)}): {t}" for (c, t), (qs, ms) in seen.items()]


def _margin_shares(r: Row, fin: np.ndarray) -> str:
    """Shares of the replicates below / within / above the margin around the paper's value."""
    b, ref = r.replicates, r.paper_reading
    if not (math.isfinite(ref) and math.isfinite(r.margin) and fin.size):
        return "–"
    shares = (fin < ref - r.margin).sum(), (np.abs(fin - ref) <= r.margin).sum(), (fin > ref + r.margin).sum()
    out = " / ".join(f"{100 * x / b.size:.1f} %" for x in shares)
    if fin.size < b.size:
        out += f" (none: {100 * (1 - fin.size / b.size):.1f} %)"
    return out


def distribution_section(rows: Sequence[Row]) -> list[str]:
    """Bootstrap distributions of the crossing frequencies and of the best-fit asymptote against the paper."""
    sel = [
        r
        for r in rows
        if r.replicates.size
        and not r.restates
        and (r.quantity.startswith("crossing_hz") or (r.claim == 3 and r.quantity == "asymptote"))
    ]
    if not sel:
        return ["No bootstrap replicates."]
    out = [
        "| # | body model | quantity | paper, as read | ours | 2.5 % | 16 % | 50 % | 84 % | 97.5 % | replicates "
        "below / within / above the margin around the paper's value |",
        "|" + "---|" * 11,
    ]
    for r in sel:
        fin = r.replicates[np.isfinite(r.replicates)]
        pct = np.percentile(fin, [2.5, 16, 50, 84, 97.5]) if fin.size else [math.nan] * 5
        spec = f".{r.decimals}f"
        cells = [
            *_key(r),
            TYPESET(r.paper_reading, spec),
            TYPESET(r.ours, spec),
            *(TYPESET(x, f".{r.decimals + 1}f") for x in pct),
            _margin_shares(r, fin),
        ]
        out.append(table_line(cells))
    return out


def replicate_section(reps: Sequence[ReplicateRow]) -> list[str]:
    """True replicate runs (other base seeds): spread of each quantity against its bootstrap SE."""
    if not reps:
        return ["No replicate runs."]
    k = reps[0].n_runs
    out = [
        fill("reproduction", "replicates_intro", runs=k, more=k - 1),
        "",
        "| # | body model | quantity | value per run | SD across runs | bootstrap SE | SD / SE | "
        "expected 95 % range | "
        "consistent | runs giving the main verdict |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in reps:
        cells = [
            *_key(r),
            " ".join(f"{v:.4g}" for v in r.values),
            f"{r.replicate_sd:.3g}",
            f"{r.bootstrap_se:.3g}",
            TYPESET(r.sd_over_se, ".2f"),
            "–".join(TYPESET(v, ".2f") for v in (r.expected_low, r.expected_high)),
            r.consistent,
            "–" if math.isnan(r.same_verdict) else f"{100 * r.same_verdict:.0f} %",
        ]
        out.append(table_line(cells))
    cont = [r for r in reps if r.consistent != "discrete"]
    n_ok = sum(r.consistent == "yes" for r in cont)
    summary = fill(
        "reproduction", "replicates_summary", consistent=n_ok, continuous=len(cont), discrete=len(reps) - len(cont)
    )
    return out + ["", summary]


def explain(r: Row) -> str:
    """Why a quantity is not reproduced: is the closed form (infinite trials) with ours or with the paper?"""
    nd = r.decimals
    ref = r.paper_reading if math.isfinite(r.paper_reading) else r.paper
    if r.quantity_kind == "category":
        cf = f"; the closed form gives {r.closed_form:g}" if math.isfinite(r.closed_form) else ""
        return f"the paper: {r.statement}; ours: {r.finding}{cf}"
    head = f"ours {r.ours:.{nd}f}, paper {ref:.{nd}f}" if math.isfinite(ref) else f"ours {r.ours:.{nd}f}"
    den = math.hypot(r.mc_se, r.paper_se)
    if not (math.isfinite(r.closed_form) and math.isfinite(den) and math.isfinite(ref)) or den == 0:
        return head
    z_cf = (r.closed_form - ref) / den
    z_ours = (r.ours - r.closed_form) / (r.mc_se or math.inf)
    if abs(r.closed_form - ref) > r.margin and abs(z_cf) > _st.norm.isf(0.025):
        why = (
            f"the closed form {r.closed_form:.{nd}f} is outside the margin and {z_cf:+.1f} SE from the paper too: "
            "the model differs, not noise"
        )
    else:
        why = (
            f"the closed form {r.closed_form:.{nd}f} is {z_cf:+.1f} SE from the paper; ours is "
            f"{z_ours:+.1f} SE from it: finite-trial noise or estimator bias"
        )
    return f"{head}; {why}"


def _seed_dependent(rows: Sequence[Row]) -> list[str]:
    dep = [r for r in rows if r.seed_dependent and not r.restates]
    return [
        f"- claim {r.claim}, {r.quantity} ({r.body_model}): {r.outcome} in {100 * r.stability:.0f} % of the "
        f"{'runs' if r.agreement_kind == 'seeds' else 'bootstrap replicates'}; decided by {r.decides}"
        for r in dep
    ] or ["None."]


def _not_reproduced(rows: Sequence[Row]) -> list[str]:
    return [
        f"- claim {r.claim}, {r.quantity} ({r.body_model}), {r.outcome}: {explain(r)}"
        + (f"; {r.note}" if r.note else "")
        for r in rows
        if r.outcome in (DIFFERS, INCONCLUSIVE) and not r.restates
    ] or ["Every distinct quantity is reproduced."]


def _claims_table(claims: Sequence[Claim], ctx: Context) -> list[str]:
    lab = ctx.labels()
    return ["| # | section | claim |", "|---|---|---|"] + [
        f"| {c.number} | {c.section} | {cell(c.text.format(**lab))} |" for c in claims
    ]


def render_markdown(
    rows: Sequence[Row],
    ctx: Context,
    settings: Settings,
    models: Sequence[str],
    claims: Sequence[Claim] = CLAIMS,
    extra_sections: Sequence[Section] = (),
    replicates: Sequence[ReplicateRow] | None = None,
) -> str:
    """The report: headline, the rule, claims, one table row per claim, quantity and body model, then notes,
    the ``extra_sections`` (beyond the paper) and, with ``replicates``, their comparison with the bootstrap."""
    lines = lambda xs: "\n".join(xs)  # noqa: E731
    shown = [r for r in rows if r.outcome not in (DIFFERS, INCONCLUSIVE) or r.restates]
    sections = [
        Section("Headline", lines(headline(rows, models))),
        Section("How the outcomes are decided", verdict_rules(settings, ctx.paper)),
        Section("Claims", lines(_claims_table(claims, ctx))),
        Section("Results", lines(results_table(rows, ctx))),
        Section("What changed from the previous verdicts", lines(changes_section(rows, settings, ctx.paper))),
        Section("Seed-dependent outcomes", lines(_seed_dependent(rows))),
        Section("Where it differs or is inconclusive", lines(_not_reproduced(rows))),
        Section("Notes", lines(_grouped(shown, "note") or ["None."])),
        Section("Margins, as chosen", lines(_grouped(rows, "margin_basis") or ["None."])),
        Section("The paper's printed ± (across bands)", lines(printed_pm_section(rows, ctx.paper))),
        Section("Signs, as judged", lines(_grouped(rows, "sign") or ["No signed quantity."])),
        Section(
            "Bootstrap distributions: crossing frequency and best-fit asymptote", lines(distribution_section(rows))
        ),
        Section(
            "Where the paper contradicts itself", fill("reproduction", "contradictions", **paper_values(ctx.paper))
        ),
        *extra_sections,
    ]
    if replicates is not None:
        sections.append(Section("True replicates: the bootstrap checked", lines(replicate_section(replicates))))
    intro = fill("reproduction", "intro", models=", ".join(f"`{m}`" for m in models))
    return compose(TITLE, intro, sections)
