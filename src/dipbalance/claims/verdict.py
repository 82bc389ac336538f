"""Verdicts: the paper's value against ours, given the Monte Carlo uncertainty of both studies.

Every row gets an ``outcome`` from the three-outcome rule of :mod:`dipbalance.claims.outcome`
(reproduced = equivalent within a margin; differs = Holm-significant and outside it;
inconclusive otherwise; categories as statements). The ``verdict`` column keeps the previous
rule, below, for the report's comparison of the two.

Previous rule ``z`` (every claimed value of a simulation)::

    se_ours  = SD of the bootstrap replicates of the quantity (trials resampled per set)
    se_paper = the paper's printed Monte Carlo SE if any (it prints none), else
               se_ours * sqrt(n_ours / n_paper)   (the same SE at the paper's 40 trials per set)
    z        = (ours - paper) / sqrt(se_ours^2 + se_paper^2)
    p        = 2 * (1 - Phi(|z|))
    reproduced if p >= level (0.05: |z| <= 1.96), else differs

The paper's printed "±" (a CI across frequency bands) is reported as the
paper's own quantity, never used as a tolerance. Other rules: ``category``
(reproduced if our choice is the paper's; p = share of replicates choosing
it), ``above`` / ``below`` (a property: ours beyond the threshold;
z = (ours - threshold) / se_ours), ``within`` (|ours - paper| <= our stated
tolerance), ``rounding`` (the same data on both sides: ours rounds to the
paper's printed digits), ``report`` (no paper value: n/a).

Bootstrap agreement (column ``stability``, ``agreement_kind`` bootstrap): the share of bootstrap
replicates whose own value gets the same *outcome* with the same SE, margin and Holm factor; it
measures how far the value sits from the rule's thresholds in SE units, not seed-to-seed
reproducibility. With replicate runs (``report.replicate_seeds``) it is replaced by the share of
runs (base seeds) with the same outcome (``agreement_kind`` seeds) and ``seed_sd``, the SD across
runs. Below ``stability`` the outcome is *seed-dependent*, and ``decides`` names the band, set
or value it hinges on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import stats as _st

from .claims import CLAIMS, MISPRINT_ALPHA, Claim, Context, Measure
from .evidence import Study, TrialSet, bootstrap_evidence, closed_form_evidence, replicate_evidence
from .outcome import INCONCLUSIVE, Assessment, assess, category_holds, family_holm, outcome_of, restatements

__all__ = [
    "REPRODUCED",
    "DIFFERS",
    "INCONCLUSIVE",
    "NA",
    "Settings",
    "Verdict",
    "Row",
    "ReplicateRow",
    "judge",
    "evaluate",
    "compare_replicates",
    "with_seed_agreement",
    "CSV_COLUMNS",
    "REPLICATE_COLUMNS",
]

REPRODUCED, DIFFERS, NA = "reproduced", "differs", "n/a"
NAN = math.nan
_EQ = 1e-9  # values this close are equal (band centres are rounded to 1e-9)


@dataclass(frozen=True)
class Settings:
    """Bootstrap and outcome settings (config ``report``; defaults in the config schema only)."""

    bootstrap: int
    bootstrap_seed: int
    stability: float
    level: float
    replicate_seeds: tuple
    margin_ip_ratio: float
    margin_crossing_hz: float

    @classmethod
    def from_mapping(cls, cfg: Mapping) -> Settings:
        """From the normalised config's ``report`` section (every key filled by the schema)."""
        return cls(
            int(cfg["bootstrap"]),
            int(cfg["bootstrap_seed"]),
            float(cfg["stability"]),
            float(cfg["level"]),
            tuple(cfg["replicate_seeds"]),
            float(cfg["margins"]["ip_ratio"]),
            float(cfg["margins"]["crossing_hz"]),
        )


@dataclass(frozen=True)
class Verdict:
    ours: float
    mc_se: float
    ci_low: float
    ci_high: float
    paper_se: float
    z: float
    p: float
    verdict: str
    stability: float
    seed_dependent: bool
    decides: str


@dataclass(frozen=True)
class Row:
    """One row of ``claims.csv``: a claim's quantity for one body model."""

    claim: int
    section: str
    text: str
    body_model: str
    quantity: str
    paper: float
    ours: float
    mc_se: float
    ci_low: float
    ci_high: float
    closed_form: float
    z: float
    p: float
    verdict: str
    stability: float
    seed_dependent: bool
    decides: str
    paper_pm: float
    ours_pm: float
    paper_se: float
    rule: str
    threshold: float
    n_boot: int
    unit: str
    decimals: int
    where: str
    sign: str
    note: str
    quantity_kind: str = "continuous"
    paper_reading: float = NAN
    margin: float = NAN
    margin_basis: str = ""
    p_tost: float = NAN
    holm_p: float = NAN
    outcome: str = NA
    restates: str = ""
    agreement_kind: str = "bootstrap"
    seed_sd: float = NAN
    finding: str = ""
    statement: str = ""
    sets: tuple = ()
    replicates: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)  # bootstrap values

    def csv(self) -> dict:
        return {k: getattr(self, k) for k in CSV_COLUMNS}


CSV_COLUMNS = (
    "claim",
    "body_model",
    "quantity",
    "paper",
    "ours",
    "mc_se",
    "ci_low",
    "ci_high",
    "closed_form",
    "z",
    "p",
    "verdict",
    "stability",
    "seed_dependent",
    "decides",
    "paper_pm",
    "ours_pm",
    "paper_se",
    "rule",
    "threshold",
    "n_boot",
    "unit",
    "section",
    "where",
    "sign",
    "note",
    "quantity_kind",
    "paper_reading",
    "margin",
    "margin_basis",
    "p_tost",
    "holm_p",
    "outcome",
    "restates",
    "agreement_kind",
    "seed_sd",
    "finding",
    "statement",
)


def _equal(a, b):
    return np.abs(np.asarray(a, dtype=float) - b) <= _EQ


def _holds(m: Measure, v: np.ndarray, den: float, level: float) -> np.ndarray:
    """Per value: does the rule of ``m`` give *reproduced*? (``den``: the z denominator.)"""
    v = np.asarray(v, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        if m.rule == "z":
            d = v - m.paper
            z = np.where(np.abs(d) <= _EQ, 0.0, d / den if den > 0 else np.sign(d) * np.inf)
            return np.isfinite(v) & (2 * _st.norm.sf(np.abs(z)) >= level)
        if m.rule == "category":
            return _equal(v, m.paper)
        if m.rule == "above":
            return v > m.threshold
        if m.rule == "below":
            return v < m.threshold
        if m.rule == "within":
            return np.abs(v - m.paper) <= m.threshold + _EQ
        if m.rule == "rounding":
            return np.abs(v - m.paper) <= 0.5 * 10.0**-m.decimals + _EQ
    raise ValueError(f"unknown rule {m.rule!r}")


def _decides(m: Measure, boot: np.ndarray, z: float) -> str:
    """What a seed-dependent verdict hinges on."""
    if m.item_values is not None and len(m.item_values) > 1:
        share = np.asarray(m.item_values[1:], dtype=float).mean(axis=0)
        vary = [i for i in np.argsort(np.abs(share - 0.5)) if 0 < share[i] < 1][:3]
        if vary:
            return "; ".join(f"{m.items[i]} {m.item_what} in {100 * share[i]:.0f} % of replicates" for i in vary)
    fin = boot[np.isfinite(boot)]
    vals, counts = np.unique(np.round(fin, 9), return_counts=True)
    if m.discrete and len(vals):
        top = np.argsort(-counts)[:3]
        nan_share = 1 - fin.size / max(boot.size, 1)
        txt = [f"{vals[i]:.{m.decimals}f} {m.unit}".strip() + f" in {100 * counts[i] / boot.size:.0f} %" for i in top]
        return f"{m.quantity}: " + ", ".join(txt) + (f", none in {100 * nan_share:.0f} %" if nan_share else "")
    return (
        f"{m.quantity} itself (|z| = {abs(z):.2f} against {_st.norm.isf(0.025):.2f})"
        if math.isfinite(z)
        else f"{m.quantity} itself"
    )


def judge(m: Measure, settings: Settings, n_trials: int | None = None, paper_trials: int = 40) -> Verdict:
    """The verdict of one Measure whose ``values`` are [as run, bootstrap replicates...]."""
    v = np.asarray(m.values, dtype=float)
    ours = float(v[0])
    if m.missing:
        return Verdict(NAN, NAN, NAN, NAN, NAN, NAN, NAN, NA, NAN, False, "")
    boot = v[1:] if m.mc == "resampled" else np.empty(0)
    fin = boot[np.isfinite(boot)]
    q = (100 * settings.level / 2, 100 * (1 - settings.level / 2))
    if m.mc == "none":
        se, lo, hi = 0.0, ours, ours
    elif fin.size > 1:
        se, (lo, hi) = float(fin.std(ddof=1)), np.percentile(fin, q)
        se = 0.0 if se <= 1e-12 * max(1.0, abs(ours)) else se  # identical replicates: rounding noise only
    else:
        se, lo, hi = NAN, NAN, NAN
    scale = math.sqrt(n_trials / paper_trials) if n_trials else 1.0
    paper_se = m.paper_se if math.isfinite(m.paper_se) else se * scale
    den = math.hypot(se, paper_se) if m.rule == "z" else se
    z = p = NAN
    if m.rule == "z" and math.isfinite(ours) and math.isfinite(den):
        d = ours - m.paper
        z = 0.0 if abs(d) <= _EQ else (d / den if den > 0 else math.copysign(math.inf, d))
        p = float(2 * _st.norm.sf(abs(z)))
    elif m.rule in ("above", "below") and math.isfinite(ours) and math.isfinite(se) and se > 0:
        z = (ours - m.threshold) / se
    if m.rule == "report" or (math.isnan(m.paper) and m.rule in ("z", "category", "within", "rounding")):
        verdict = NA
    elif m.rule == "z" and not math.isfinite(den):  # no bootstrap replicates: no SE to judge by
        verdict = NA
    else:
        verdict = REPRODUCED if bool(_holds(m, np.array([ours]), den, settings.level)[0]) else DIFFERS
    if m.rule == "category" and boot.size:
        p = float(_equal(boot, m.paper).mean())
    stability = NAN
    if verdict != NA and m.mc == "none":
        stability = 1.0
    elif verdict != NA and boot.size:
        stability = float(np.mean(_holds(m, boot, den, settings.level) == (verdict == REPRODUCED)))
    dep = bool(math.isfinite(stability) and stability < settings.stability)
    return Verdict(
        ours, se, float(lo), float(hi), paper_se, z, p, verdict, stability, dep, _decides(m, boot, z) if dep else ""
    )


@dataclass(frozen=True)
class _Judged:
    """One measure with its previous-rule verdict and its assessment, before the family's Holm correction."""

    claim: Claim
    body: str
    m: Measure
    vd: Verdict  # ours, SE and interval of the quantity (its verdict: unused)
    legacy: str  # the previous rule's verdict
    a: object  # outcome.Assessment
    cf: float


def _judge_one(claim, body, m, cfm, boot, settings, paper_trials) -> _Judged:
    c = cfm.get(m.quantity)
    cf_value = float(c.values[0]) if c is not None and not c.missing and c.sets == m.sets else NAN
    n = boot.trials(m.sets)
    vd = judge(m, settings, n, paper_trials)
    old = replace(m, values=m.values if m.legacy is None else m.legacy, rule=m.legacy_rule or m.rule)
    legacy = judge(old, settings, n, paper_trials).verdict
    paper_mc = vd.paper_se if m.mc == "resampled" else NAN
    a = assess(m, vd.ours, vd.mc_se, paper_mc, cf_value, settings.margin_ip_ratio, settings.margin_crossing_hz)
    return _Judged(claim, body, m, vd, legacy, a, cf_value)


def _agreement(j: _Judged, outcome: str, factor: float, settings: Settings) -> tuple[float, bool, str]:
    """Bootstrap agreement of the outcome: share of replicates with the same outcome, and what it hinges on."""
    if outcome == NA:
        return NAN, False, ""
    if j.m.mc == "none":
        return 1.0, False, ""
    boot = np.asarray(j.m.values, dtype=float)[1:] if j.m.mc == "resampled" else np.empty(0)
    if not boot.size:
        return NAN, False, ""
    share = float(np.mean(outcome_of(j.a, j.m, boot, factor, settings.level) == outcome))
    dep = share < settings.stability
    if not dep:
        return share, dep, ""
    if j.a.kind == "continuous":
        return (
            share,
            dep,
            (
                f"{j.m.quantity} itself: {j.a.difference:+.3g} from the paper against the margin ±{j.a.margin:.3g} "
                f"(SE {j.a.se:.2g}, TOST p {j.a.p_tost:.2g}, Holm factor {factor:.3g})"
            ),
        )
    return share, dep, _decides(j.m, boot, j.a.z)


def _outcome(j: _Judged, holm_p: float, level: float) -> str:
    if j.m.missing or j.m.rule == "report" or math.isnan(j.vd.ours):
        return NA
    if j.a.kind == "category":
        if j.a.holds is None:
            return NA
        return REPRODUCED if j.a.holds else (INCONCLUSIVE if j.a.cf_holds else DIFFERS)
    if not math.isfinite(j.a.reading):
        return NA
    factor = holm_p / j.a.p if math.isfinite(holm_p) and j.a.p > 0 else 1.0
    if j.m.scale != "printed" and not math.isfinite(j.a.se):
        return NA
    return str(outcome_of(j.a, j.m, [j.vd.ours], factor, level)[0])


def _row(j: _Judged, ctx: Context, n_boot: int, holm_p: float, outcome: str, restates: str, s: Settings) -> Row:
    m, vd, a = j.m, j.vd, j.a
    boot = np.asarray(m.values, dtype=float)[1:] if m.mc == "resampled" else np.empty(0)
    factor = holm_p / a.p if math.isfinite(holm_p) and a.p > 0 else 1.0
    share, dep, decides = _agreement(j, outcome, factor, s)
    return Row(
        j.claim.number,
        j.claim.section,
        j.claim.text.format(**ctx.labels()),
        j.body,
        m.quantity,
        m.paper,
        vd.ours,
        vd.mc_se,
        vd.ci_low,
        vd.ci_high,
        j.cf,
        a.z,
        a.p,
        j.legacy,
        share,
        dep,
        decides,
        m.paper_pm,
        m.ours_pm,
        a.paper_se,
        m.rule,
        m.threshold,
        n_boot if m.mc == "resampled" else 0,
        m.unit,
        m.decimals,
        m.where,
        m.sign,
        "; ".join(x for x in (m.missing, m.note) if x),
        quantity_kind=a.kind,
        paper_reading=a.reading,
        margin=a.margin,
        margin_basis=a.basis,
        p_tost=a.p_tost,
        holm_p=holm_p,
        outcome=outcome,
        restates=restates,
        finding=a.finding,
        statement=m.statement,
        sets=m.sets,
        replicates=boot,
    )


def evaluate(
    study: Study,
    ctx: Context,
    settings: Settings,
    models: Sequence[str] = ("table1",),
    claims: Sequence[Claim] = CLAIMS,
) -> list[Row]:
    """Every claim for every body model: ours with its bootstrap SE, the closed form, the outcome.

    Each distinct quantity is judged once; the Holm family is every distinct continuous quantity with a test.
    """
    boot = bootstrap_evidence(study, settings.bootstrap, settings.bootstrap_seed)
    cf = closed_form_evidence(study)
    judged = []
    for claim in claims:
        for body in models:
            cfm = {m.quantity: m for m in claim.evaluate(cf, body, ctx)}
            judged += [
                _judge_one(claim, body, m, cfm, boot, settings, ctx.paper_trials)
                for m in claim.evaluate(boot, body, ctx)
            ]
    keys = [
        (j.body, tuple(sorted(j.m.sets))) if j.m.mc == "resampled" and not j.m.missing else (i,)
        for i, j in enumerate(judged)
    ]
    same = restatements(keys, [np.asarray(j.m.values, dtype=float) for j in judged])
    members = [i not in same and j.a.kind == "continuous" and math.isfinite(j.a.p) for i, j in enumerate(judged)]
    adj = family_holm([j.a.p for j in judged], members)
    outcomes = [_outcome(j, adj[i], settings.level) for i, j in enumerate(judged)]
    rows = []
    for i, j in enumerate(judged):
        o, src = outcomes[i], ""
        if i in same:
            k = same[i]
            o, src = outcomes[k], f"claim {judged[k].claim.number} {judged[k].m.quantity}"
        r = _row(j, ctx, settings.bootstrap, float(adj[i]), o, src, settings)
        if i in same:  # the agreement of the quantity judged, not of this restatement
            orig = rows[same[i]]
            r = replace(r, stability=orig.stability, seed_dependent=orig.seed_dependent, decides=orig.decides)
        rows.append(r)
    return _misprint_notes(_mass_matrix_notes(rows, models))


def _add_note(r: Row, extra: str) -> Row:
    return replace(r, note="; ".join(x for x in (r.note, extra) if x))


def _misprint_notes(rows: list[Row]) -> list[Row]:
    """Claim 6: the closed-form crossings at the printed alpha and at its likely intended value, side by side."""
    by = {(r.claim, r.quantity, r.body_model): r for r in rows}
    out = []
    for r in rows:
        for printed, read in MISPRINT_ALPHA.items():
            if r.claim == 6 and r.quantity == f"crossing_hz alpha={read:g}":
                other = by.get((6, f"crossing_hz alpha={printed:g}", r.body_model))
                if other is not None and math.isfinite(other.closed_form) and math.isfinite(r.closed_form):
                    r = _add_note(
                        r,
                        f"evidence: closed form at α {read:g} {r.closed_form:.2f} Hz, at α {printed:g} "
                        f"{other.closed_form:.2f} Hz; the text also says α > {printed:g} changes little",
                    )
        out.append(r)
    return out


def _mass_matrix_notes(rows: list[Row], models: Sequence[str]) -> list[Row]:
    """Where table1 is not reproduced and authors_code is, say how far apart the two body models are."""
    if not {"table1", "authors_code"} <= set(models):
        return rows
    by = {(r.claim, r.quantity, r.body_model): r for r in rows}
    out = []
    for r in rows:
        other = by.get((r.claim, r.quantity, "authors_code"))
        if r.body_model == "table1" and r.outcome != REPRODUCED and other is not None and other.outcome == REPRODUCED:
            r = _add_note(
                r,
                f"reproduced with authors_code (ours {other.ours:.{r.decimals}f}): the 1 % mass-matrix "
                f"difference moves it by {r.ours - other.ours:+.{r.decimals}f}",
            )
        out.append(r)
    return out


@dataclass(frozen=True)
class ReplicateRow:
    """True replicate runs against the bootstrap: spread of a quantity across runs vs its bootstrap SE."""

    claim: int
    body_model: str
    quantity: str
    n_runs: int
    values: tuple
    replicate_mean: float
    replicate_sd: float
    bootstrap_se: float
    sd_over_se: float
    expected_low: float  # 95 % range of sd/se if the bootstrap SE were right (chi-square, n_runs - 1 df)
    expected_high: float
    consistent: str  # "yes" | "no" | "discrete" (a band, count or choice: the chi-square range does not apply)
    same_verdict: float  # share of runs whose value gets the main outcome (same SE, margin and Holm factor)

    def csv(self) -> dict:
        d = dict(self.__dict__)
        d["values"] = " ".join(f"{v:.6g}" for v in self.values)
        return d


REPLICATE_COLUMNS = tuple(ReplicateRow.__dataclass_fields__)


def compare_replicates(
    study: Study,
    runs: Mapping[object, Sequence[TrialSet]],
    rows: Sequence[Row],
    ctx: Context,
    settings: Settings,
    models: Sequence[str] = ("table1",),
    claims: Sequence[Claim] = CLAIMS,
) -> list[ReplicateRow]:
    """``runs``: label -> that run's sets (the run behind ``study`` included by the caller).

    Quantities whose sets are not in every run, or are not resampled, are left out.
    """
    ev = replicate_evidence(study, runs)
    k = ev.size
    by = {(r.claim, r.body_model, r.quantity): r for r in rows}
    out = []
    lo_q, hi_q = (math.sqrt(_st.chi2.ppf(q, k - 1) / (k - 1)) if k > 1 else NAN for q in (0.025, 0.975))
    for claim in claims:
        for body in models:
            for m in claim.evaluate(ev, body, ctx):
                r = by.get((claim.number, body, m.quantity))
                if r is None or m.missing or m.mc != "resampled" or r.n_boot == 0 or not m.sets:
                    continue
                v = np.asarray(m.values, dtype=float)
                sd = float(np.std(v, ddof=1)) if k > 1 else NAN
                ratio = sd / r.mc_se if r.mc_se > 0 else NAN
                if m.discrete:
                    ok = "discrete"
                elif math.isfinite(ratio):
                    ok = "yes" if lo_q <= ratio <= hi_q else "no"
                else:
                    ok = "yes" if sd == 0 and r.mc_se == 0 else "no"
                same = float(np.mean(_row_outcomes(r, m, v, settings.level) == r.outcome)) if r.outcome != NA else NAN
                out.append(
                    ReplicateRow(
                        claim.number,
                        body,
                        m.quantity,
                        k,
                        tuple(float(x) for x in v),
                        float(np.mean(v)),
                        sd,
                        r.mc_se,
                        ratio,
                        lo_q,
                        hi_q,
                        ok,
                        same,
                    )
                )
    return out


def _row_outcomes(r: Row, m: Measure, values, level: float) -> np.ndarray:
    """The outcome of each value under row ``r``'s reading, SE, margin and Holm factor."""
    cf_holds = bool(category_holds(m, [r.closed_form])[0]) if math.isfinite(r.closed_form) else None
    se = math.hypot(r.mc_se, r.paper_se) if r.quantity_kind == "continuous" else NAN
    a = Assessment(
        r.quantity_kind, r.paper_reading, r.paper_se, r.margin, "", NAN, se, r.z, r.p, NAN, None, cf_holds, ""
    )
    factor = r.holm_p / r.p if math.isfinite(r.holm_p) and r.p > 0 else 1.0
    return outcome_of(a, replace(m, scale="ip_ratio" if m.scale == "printed" else m.scale), values, factor, level)


def with_seed_agreement(rows: Sequence[Row], reps: Sequence[ReplicateRow], stability: float) -> list[Row]:
    """Rows whose quantity was run under other base seeds: agreement from the runs (``agreement_kind`` seeds,
    the share of runs with the same outcome; ``seed_sd`` the SD across runs) instead of the bootstrap."""
    by = {(x.claim, x.body_model, x.quantity): x for x in reps}
    out = []
    for r in rows:
        x = by.get((r.claim, r.body_model, r.quantity))
        if x is not None and x.n_runs > 1 and math.isfinite(x.same_verdict):
            dep = x.same_verdict < stability
            r = replace(
                r,
                stability=x.same_verdict,
                seed_dependent=dep,
                agreement_kind="seeds",
                seed_sd=x.replicate_sd,
                decides=f"{x.n_runs} runs: " + " ".join(f"{v:.4g}" for v in x.values) if dep else "",
            )
        out.append(r)
    return out
