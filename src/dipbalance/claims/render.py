"""Markdown of the reproduction report (rows in, text out; no files)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .claims import CLAIMS, Claim, Context
from .verdict import DIFFERS, INCONCLUSIVE, NA, REPRODUCED, ReplicateRow, Row, Settings, explain

__all__ = [
    "CONTRADICTIONS",
    "render_markdown",
    "plain_name",
    "verdict_rules",
    "headline",
    "results_table",
    "changes_section",
    "printed_pm_section",
    "distribution_section",
    "replicate_section",
    "fit_section",
    "sensitivity_section",
]

CONTRADICTIONS = [
    (
        "Difference sign",
        "The Methods print the formula Human − Simulation. The Best-Fit paragraph follows it (its "
        "3–8 Hz 0.011 is the Fig. 4 caption's 0.479 − 0.468), but Effect of σr and Fig. 5e use Simulation − Human: "
        "0.245 for σr 2 (an asymptote 55 % *above* the best fit, so simulation > human), −0.154 for σr 0.5 and −0.011 "
        "for the best fit itself. The report stores every difference as simulation − human (claims 4 and 10).",
    ),
    (
        "α = 1e4 and 3.9 Hz (likely misprint)",
        "Effect of α says α from 1e4 to 1e6 moves the crossing from 3.9 to 1.5 Hz, and also that "
        "α > 1e4 has little effect on the differences. 1e4 is most likely a misprint for 1e-4 (the third α of "
        "Table 2): claim 6 judges the 3.9 Hz at both α, and its α 1e-4 row gives the closed-form crossing at both "
        "as the evidence.",
    ),
    (
        "Eq. (2) and App. 3 signs",
        "Eq. (2) puts τ inside −M⁻¹(C q̇ + G + τ) and App. 3 writes A21 = +M⁻¹ ∂G/∂q; both "
        "contradict eq. (1) (the second would make upright stable). The pipeline uses eq. (1); a finite-difference "
        "Jacobian test confirms A_lin.",
    ),
]


def _f(v, nd=3) -> str:
    if v is None or (isinstance(v, (float, np.floating)) and not math.isfinite(v)):
        return "–"
    return f"{v:.{nd}f}".replace("-", "−")


def _cell(x: str) -> str:
    return x.replace("|", "\\|").replace("\n", " ")


def plain_name(quantity: str, claim: int, ctx: Context) -> str:
    """The quantity in words (``diff_low`` -> "mean difference 1.2–2.6 Hz, simulation − human")."""
    lab = ctx.labels()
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
        "worsen_high": f"rise of the |difference| over {lab['high']} against β 0.3",
        "worsen_low": f"rise of the |difference| over {lab['low']} against β 0.3",
        "asymptote_change": "relative change of the asymptote against the best fit",
        "min_ip_minus_c_m": "single pendulum: smallest IP − c at ≥ 5 Hz",
        "max_bound_ratio": f"largest of the σr = 0 and ∞ bounds over {lab['high']}",
        "curves_inside_bounds": "σr curves between the bounds",
        "decreasing_sets": "sets whose IP height decreases with frequency",
    }
    return names.get(base, base) + at


_SYMBOL = {"alpha": "α", "beta": "β", "sigma_r": "σr"}


def verdict_rules(settings: Settings) -> str:
    """The three-outcome rule, as implemented in :mod:`dipbalance.claims.outcome`, in one paragraph and a list."""
    a = settings.level
    return "\n".join(
        [
            f"Each distinct quantity gets one of three outcomes. **Reproduced**: ours is equivalent to the paper's "
            f"value within a stated margin (two one-sided tests, TOST, both p < {a:g}). **Differs**: the difference "
            f"is significant after a Holm correction over the family of distinct continuous quantities (adjusted "
            f"p < {a:g}) *and* lies outside the margin. **Inconclusive**: neither — the data cannot tell the two "
            "apart from a difference of practical size. A quantity that another row restates (the same sets, the "
            "same values up to a constant) is judged once and the other rows point to it (*restates*). Counts, "
            "choices and yes/no statements are judged as what the paper states against what we find, with the "
            "exceptions named and no z: reproduced if the statement holds for the data as run; if not, differs "
            "when the closed form (infinitely many trials) fails it too, inconclusive when only finite-trial noise "
            "makes it fail.",
            "",
            f"- **Uncertainty.** SE_ours: SD of {settings.bootstrap:,} bootstrap replicates (trials resampled with "
            f"replacement per set, seed {settings.bootstrap_seed}). SE_paper: the paper prints none; its Monte Carlo "
            "error is modelled as ours at its 40 trials per set (valid if both studies are replicates of one "
            "experiment: the authors' code differs in window, CoM height and outlier rule, see docs/method.md), "
            "combined with its printed resolution (one unit of its last digit, uniform: unit/√12).",
            f"- **Margins** (shown per row). IP/CoM quantities ±{settings.margin_ip_ratio:g}: field-relevant; half a "
            "unit of the paper's last digit (±0.0005) is below the Monte Carlo error of a 40-trial study, so no "
            "study of the paper's size could show equivalence within it. Relative changes: the same margin relative "
            f"to the best-fit asymptote. Crossing frequencies ±{settings.margin_crossing_hz:g} Hz (one band). "
            "Values from the same data as the paper (the human curve): ±half a unit of its last digit, no test.",
            "- **Crossings.** The paper prints the centre of the first 0.2-Hz band below the CoM; the crossing then "
            "lies in the band below that centre, so the paper's value is read as the middle of that band "
            "(1.5 → 1.4 Hz) with SD 0.2/√12. Ours (each replicate and the closed form) is interpolated between "
            "the two bands around the crossing.",
            f"- **Agreement** (column *agreement*). Bootstrap agreement: the share of bootstrap replicates whose own "
            f"value gets the same outcome with the same SE, margin and Holm factor. It says how far the value is "
            f"from the rule's thresholds in SE units, not how reproducible it is from seed to seed; with replicate "
            f"runs (`report.replicate_seeds`) it is the share of base seeds with the same outcome instead "
            f"(*agreement kind* seeds). Below {100 * settings.stability:g} % the outcome is *seed-dependent*.",
            "- **Closed form.** The same quantity from the band-weighted closed-form curves (Appendix 4: the "
            "frequency-domain IP of the linearised loop, weighted by each band's filter): what the estimator "
            "measures with infinitely many trials. It separates the model from Monte Carlo noise.",
            "- **Signs.** Every difference is simulation − human; where the paper prints a magnitude, the sign its "
            "text implies is used and stated under *Signs, as judged*.",
            "- **Previous verdict.** The rule before this one (z against the paper's printed value, p ≥ 0.05 "
            "reproduced, crossings as band centres, counts by z) is kept in claims.csv (*verdict*) and compared "
            "below.",
        ]
    )


def _paper_cell(r: Row) -> str:
    if r.quantity_kind == "category" and r.statement:
        return r.statement
    if math.isnan(r.paper):
        return "–"
    s = _f(r.paper, r.decimals)
    if math.isfinite(r.paper_reading) and abs(r.paper_reading - r.paper) > 1e-12:
        s += f" (read as {_f(r.paper_reading, r.decimals)} ± {_f(r.paper_se, r.decimals)})"
    return s


def _ours_cell(r: Row) -> str:
    if r.outcome == NA and math.isnan(r.ours):
        return "–"
    if r.quantity_kind == "category":
        return r.finding or _f(r.ours, r.decimals)
    nd = r.decimals + 1
    s = _f(r.ours, r.decimals)
    if r.n_boot == 0 and (r.mc_se == 0 or math.isnan(r.mc_se)):
        return s + " (no Monte Carlo)" if r.mc_se == 0 else s + " (not resampled)"
    return s + f" ± {_f(r.mc_se, nd)} [{_f(r.ci_low, r.decimals)}, {_f(r.ci_high, r.decimals)}]"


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


def results_table(rows: Sequence[Row], ctx: Context) -> list[str]:
    """One line per claim, quantity and body model; ± is the bootstrap SE only."""
    out = [
        "± in this table: our Monte Carlo SE (bootstrap over trials); [ ] its 2.5–97.5 % interval; a paper value "
        "read otherwise than printed shows its reading ± its SE (Monte Carlo and resolution).",
        "",
        "| # | body model | quantity | paper | ours ± SE [95 % interval] | closed form | margin | test | outcome | "
        "agreement |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        agree = "–" if math.isnan(r.stability) else f"{100 * r.stability:.0f} % ({r.agreement_kind})"
        if r.n_boot == 0 and r.agreement_kind == "bootstrap":
            agree = "– (no Monte Carlo)" if r.mc_se == 0 else "– (not resampled)"
        cells = [
            str(r.claim),
            r.body_model,
            f"{plain_name(r.quantity, r.claim, ctx)} (`{r.quantity}`" + (f", {r.unit})" if r.unit else ")"),
            _paper_cell(r),
            _ours_cell(r),
            _f(r.closed_form, r.decimals),
            "category" if r.quantity_kind == "category" else f"±{r.margin:.3g}" + (f" {r.unit}" if r.unit else ""),
            _test_cell(r),
            _outcome_cell(r),
            agree,
        ]
        out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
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


def _why_changed(r: Row, level: float) -> str:
    if r.restates:
        return f"judged once, at {r.restates}"
    if r.claim == 1:
        return "tolerance measured from the upright CoM height, not the rounded 0.97 m"
    if r.quantity_kind == "category":
        return "judged as the paper's statement against our finding, not by z"
    why = []
    if r.quantity.startswith("crossing_hz"):
        why.append("interpolated crossing against the band's middle (SD 0.2/√12), not band centres")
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


def changes_section(rows: Sequence[Row], settings: Settings) -> list[str]:
    """Rows whose outcome is not the previous rule's verdict, and why."""
    changed = [r for r in rows if r.outcome != r.verdict]
    if not changed:
        return ["Every outcome equals the previous verdict."]
    out = [
        f"{len(changed)} of {len(rows)} rows changed.",
        "",
        "| # | body model | quantity | previous verdict | outcome | why |",
        "|---|---|---|---|---|---|",
    ]
    out += [_line(_key(r) + [r.verdict, r.outcome, _why_changed(r, settings.level)]) for r in changed]
    return out


#: What is known of the human curve's own uncertainty (the report and Fig. 4's caption say the same).
HUMAN_SPREAD_NOTE = (
    "The human curve (Boehm et al. 2019, as in the paper's Fig. 4a: the median over 10 subjects) comes without a "
    "per-band spread: its file has none, and neither the project's sources nor the paper's text give one (the text "
    "says only that at 1.2–2.6 Hz the human IP does not differ from the CoM height at 95 % confidence, and gives "
    "the asymptote's ± across bands). No human-side uncertainty per band therefore enters the comparisons, and "
    "Fig. 4 draws the curve without error bars; the dos Santos groups, which have subjects, are drawn with ± SD "
    "across subject means (figure `fig_groups`)."
)


def printed_pm_section(rows: Sequence[Row]) -> list[str]:
    """The paper's printed ± (a CI across frequency bands) beside the same statistic of ours."""
    sel = [r for r in rows if math.isfinite(r.paper_pm) or math.isfinite(r.ours_pm)]
    if not sel:
        return ["None."]
    out = [
        "± in this table: the 95 % CI half-width across the bands of a window (the paper's printed ±), not a "
        "Monte Carlo error; it is the paper's own quantity and is not used to judge.",
        "",
        HUMAN_SPREAD_NOTE,
        "",
        "| # | body model | quantity | paper ± | ours ± |",
        "|---|---|---|---|---|",
    ]
    nd = lambda r: r.decimals  # noqa: E731
    out += [
        _line(
            _key(r)
            + [f"{_f(r.paper, nd(r))} ± {_f(r.paper_pm, nd(r))}", f"{_f(r.ours, nd(r))} ± {_f(r.ours_pm, nd(r))}"]
        )
        for r in sel
    ]
    return out


def _key(r) -> list[str]:
    return [str(r.claim), r.body_model, r.quantity]


def _line(cells) -> str:
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def _grouped(rows: Sequence[Row], attr: str) -> list[str]:
    """``- claim n, quantities (models): text`` for each distinct non-empty ``attr`` of a claim."""
    seen: dict = {}
    for r in rows:
        t = getattr(r, attr)
        if t:
            qs, ms = seen.setdefault((r.claim, t), ({}, {}))
            qs[r.quantity], ms[r.body_model] = None, None
    return [f"- claim {c}, {', '.join(qs)} ({', '.join(ms)}): {t}" for (c, t), (qs, ms) in seen.items()]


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
        b = r.replicates
        fin = b[np.isfinite(b)]
        pct = np.percentile(fin, [2.5, 16, 50, 84, 97.5]) if fin.size else [math.nan] * 5
        nd = r.decimals + 1
        beyond = "–"
        ref = r.paper_reading
        if math.isfinite(ref) and math.isfinite(r.margin) and fin.size:
            shares = (fin < ref - r.margin).sum(), (np.abs(fin - ref) <= r.margin).sum(), (fin > ref + r.margin).sum()
            beyond = " / ".join(f"{100 * x / b.size:.1f} %" for x in shares)
            if fin.size < b.size:
                beyond += f" (none: {100 * (1 - fin.size / b.size):.1f} %)"
        cells = [
            str(r.claim),
            r.body_model,
            r.quantity,
            _f(ref, r.decimals),
            _f(r.ours, r.decimals),
            *(_f(x, nd) for x in pct),
            beyond,
        ]
        out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return out


def replicate_section(reps: Sequence[ReplicateRow]) -> list[str]:
    """True replicate runs (other base seeds): spread of each quantity against its bootstrap SE."""
    if not reps:
        return ["No replicate runs."]
    k = reps[0].n_runs
    out = [
        f"{k} runs of the sets the claims use (the main run and {k - 1} more base seeds). If the bootstrap SE is "
        "right, the SD across runs divided by it falls in the given 95 % range (chi-square, "
        f"{k - 1} degrees of freedom).",
        "",
        "| # | body model | quantity | value per run | SD across runs | bootstrap SE | SD / SE | "
        "expected 95 % range | "
        "consistent | runs giving the main verdict |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in reps:
        cells = [
            str(r.claim),
            r.body_model,
            r.quantity,
            " ".join(f"{v:.4g}" for v in r.values),
            f"{r.replicate_sd:.3g}",
            f"{r.bootstrap_se:.3g}",
            _f(r.sd_over_se, 2),
            f"{_f(r.expected_low, 2)}–{_f(r.expected_high, 2)}",
            r.consistent,
            "–" if math.isnan(r.same_verdict) else f"{100 * r.same_verdict:.0f} %",
        ]
        out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    cont = [r for r in reps if r.consistent != "discrete"]
    n_ok = sum(r.consistent == "yes" for r in cont)
    out += [
        "",
        f"{n_ok} of {len(cont)} continuous quantities have a spread across runs consistent with their "
        f"bootstrap SE; {len(reps) - len(cont)} discrete ones (bands, counts, choices) are listed for reading.",
    ]
    return out


def render_markdown(
    rows: Sequence[Row],
    ctx: Context,
    settings: Settings,
    models: Sequence[str],
    claims: Sequence[Claim] = CLAIMS,
    contradictions=CONTRADICTIONS,
    extra_sections: Sequence[tuple[str, str]] = (),
    replicates: Sequence[ReplicateRow] | None = None,
) -> str:
    """The report: headline, the rule, claims, one table row per claim, quantity and body model, then notes."""
    lab = ctx.labels()
    lines = [
        "# Reproduction report: Shiozawa et al. (2021)",
        "",
        "Every value in the 'ours' and 'closed form' columns is computed by the workflow from its own outputs; "
        "the paper's values come from `dipbalance/claims/paper.json`, each with the section it is printed in. "
        f"Body models: {', '.join(f'`{m}`' for m in models)} (`table1`: the body of the paper's Table 1 as "
        "printed; `authors_code`: the same body with the upright mass matrix of the authors' public code, 1 % "
        "apart). *Closed form*: the frequency-domain IP of the linearised loop (Appendix 4), weighted by each "
        "band's filter — what the estimator measures with infinitely many trials. The same table is "
        "`results/tables/claims.csv`.",
        "",
        "## Headline",
        "",
        *headline(rows, models),
        "",
        "## How the outcomes are decided",
        "",
        verdict_rules(settings),
        "",
        "## Claims",
        "",
        "| # | section | claim |",
        "|---|---|---|",
    ]
    lines += [f"| {c.number} | {c.section} | {_cell(c.text.format(**lab))} |" for c in claims]
    lines += ["", "## Results", ""] + results_table(rows, ctx)
    lines += ["", "## What changed from the previous verdicts", ""] + changes_section(rows, settings)
    dep = [r for r in rows if r.seed_dependent and not r.restates]
    lines += ["", "## Seed-dependent outcomes", ""]
    lines += [
        f"- claim {r.claim}, {r.quantity} ({r.body_model}): {r.outcome} in {100 * r.stability:.0f} % of the "
        f"{'runs' if r.agreement_kind == 'seeds' else 'bootstrap replicates'}; decided by {r.decides}"
        for r in dep
    ] or ["None."]
    lines += ["", "## Where it differs or is inconclusive", ""]
    lines += [
        f"- claim {r.claim}, {r.quantity} ({r.body_model}), {r.outcome}: {explain(r)}"
        + (f"; {r.note}" if r.note else "")
        for r in rows
        if r.outcome in (DIFFERS, INCONCLUSIVE) and not r.restates
    ] or ["Every distinct quantity is reproduced."]
    shown = [r for r in rows if r.outcome not in (DIFFERS, INCONCLUSIVE) or r.restates]
    lines += ["", "## Notes", ""] + (_grouped(shown, "note") or ["None."])
    lines += ["", "## Margins, as chosen", ""] + (_grouped(rows, "margin_basis") or ["None."])
    lines += ["", "## The paper's printed ± (across bands)", ""] + printed_pm_section(rows)
    lines += ["", "## Signs, as judged", ""] + (_grouped(rows, "sign") or ["No signed quantity."])
    lines += ["", "## Bootstrap distributions: crossing frequency and best-fit asymptote", ""]
    lines += distribution_section(rows)
    lines += ["", "## Where the paper contradicts itself", ""]
    lines += [f"- **{t}.** {d}" for t, d in contradictions]
    for title, body in extra_sections:
        lines += ["", f"## {title}", "", body]
    if replicates is not None:
        lines += ["", "## True replicates: the bootstrap checked", ""] + replicate_section(replicates)
    return "\n".join(lines) + "\n"


def fit_section(fits: Mapping[str, Mapping], confirm: Mapping[str, Mapping], best_fit: Mapping) -> str:
    """Markdown for the systematic fit: per body model, both optima from the band-weighted closed form, the
    closed-form metrics of the paper's set, and the simulations that confirm each optimum.

    ``fits[model]`` is the optimum JSON of the fit rule; ``confirm[model]`` maps ``"paper_procedure"`` /
    ``"rmse"`` / ``"paper_best_fit"`` to a comparison row (dict) of the simulated set, or None.
    """

    def pm(r, k):
        return f"{_f(r[f'{k}_mean'])} ± {_f(r[f'{k}_ci95'])}"

    out = [
        "Grid search of β and σr at α = 1e6 with the band-weighted closed-form IP (what the time-domain "
        "estimator measures), against the human curve; each optimum is then simulated with the study's "
        "trial count by the workflow itself.",
        "",
        "| body model | criterion | β | σr | diff 1.2–2.6 (closed form) | diff 3–8 (closed form) | RMSE ≥ 1.1 Hz | "
        "simulated diff 1.2–2.6 | simulated diff 3–8 | simulated crossing (Hz) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    labels = {
        "paper_procedure": "paper's procedure (σr on 3–8 Hz at β = 1, then β on 1.2–2.6 Hz)",
        "rmse": "overall RMSE",
        "paper_best_fit": "the paper's best-fit set",
    }
    for m, fit in fits.items():
        for crit, label in labels.items():
            o = fit.get(crit)
            if not o:
                continue
            r = confirm.get(m, {}).get(crit)
            sim = ("–", "–", "–") if r is None else (pm(r, "diff_low"), pm(r, "diff_high"), _f(r["crossing_hz"], 1))
            out.append(
                f"| {m} | {label} | {o['beta']:g} | {o['sigma_r']:g} | {_f(o.get('diff_low_mean'))} | "
                f"{_f(o.get('diff_high_mean'))} | {_f(o.get('rmse'))} | {sim[0]} | {sim[1]} | {sim[2]} |"
            )
    lines = []
    for m, fit in fits.items():
        pp, rm = fit.get("paper_procedure"), fit.get("rmse")
        if pp and rm:
            same = np.isclose(pp["beta"], best_fit["beta"]) and np.isclose(pp["sigma_r"], best_fit["sigma_r"])
            lines.append(
                f"- {m}: the paper's procedure picks β {pp['beta']:g}, σr {pp['sigma_r']:g}"
                f" ({'the same as' if same else 'not'} the paper's β {best_fit['beta']:g}, σr "
                f"{best_fit['sigma_r']:g}); overall RMSE picks β {rm['beta']:g}, σr {rm['sigma_r']:g}."
            )
    return "\n".join(out + [""] + lines)


def sensitivity_section(sens: Mapping[str, object], best_fit: Mapping) -> str:
    """Markdown summary of the body-parameter sensitivity (per body model): the largest changes of crossing
    and asymptote, and the spread of the refitted optima. ``sens[model]`` is a DataFrame."""
    lines = []
    for m, df in sens.items():
        if df is None or len(df) == 0:
            continue
        rel = float(df["rel"].iloc[0])
        top = df.reindex(df["d_crossing"].abs().sort_values(ascending=False).index).head(3)
        topa = df.reindex(df["d_asymptote"].abs().sort_values(ascending=False).index).head(3)

        def fmt(rows, col, rel=rel):
            return ", ".join(
                f"{r.parameter} {'+' if r.sign > 0 else '−'}{100 * rel:g} %: {getattr(r, col):+.3f}"
                for r in rows.itertuples()
            )

        lines.append(
            f"- **{m}** (α {best_fit['alpha']:g}, β {best_fit['beta']:g}, σr {best_fit['sigma_r']:g}; "
            f"closed form): largest crossing shifts (Hz, interpolated) {fmt(top, 'd_crossing')}; largest "
            f"asymptote shifts {fmt(topa, 'd_asymptote')}."
        )
        for crit, label in (("rmse", "overall-RMSE"), ("paper", "paper-procedure")):
            kind = "refined" if f"refined_{crit}_beta" in df else "refit"
            bcol, scol = f"{kind}_{crit}_beta", f"{kind}_{crit}_sigma_r"
            if bcol in df:
                hit = bool(
                    ((df[bcol] - best_fit["beta"]).abs() < 0.025).any()
                    and ((df[scol] - best_fit["sigma_r"]).abs() < 0.05).any()
                )
                lines.append(
                    f"  - refitted {label} optimum under every ±{100 * rel:g} % change: β "
                    f"{df[bcol].min():.3f}–{df[bcol].max():.3f}, σr {df[scol].min():.3f}–"
                    f"{df[scol].max():.3f}; the paper's (β {best_fit['beta']:g}, σr "
                    f"{best_fit['sigma_r']:g}) is {'within reach' if hit else 'never reached'}."
                )
    return "\n".join(lines)
