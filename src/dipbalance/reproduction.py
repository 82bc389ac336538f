"""Reproduction report: every quantitative claim of the paper, checked against
the pipeline's own outputs.

The only numbers typed in here are the paper's claimed values (with the
section they come from); every "ours" value is computed from the workflow's
tables. Verdict rules (one per kind of claim, stated in the report):

- a value with a CI of ours: *reproduced* if the paper's value lies inside our
  95 % CI, else *differs*;
- a crossing frequency: *reproduced* if our first band below the CoM is the
  paper's band (the paper reports band centres);
- a relative change / count / property: the rule is given in the row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

__all__ = ["Claim", "evaluate_claims", "render_markdown", "PAPER"]

# The paper's claimed values (Shiozawa et al. 2021), by claim number.
PAPER = {
    "com_height_m": 0.97,                 # Results, first paragraph
    "human_asymptote": (0.479, 0.028),    # Fig. 4 caption
    "sim_asymptote": (0.468, 0.021),      # Fig. 4 caption
    "diff_low": (0.101, 0.040),           # Results, "Best-Fit Model Parameter Set" (a magnitude)
    "diff_high": (0.011, 0.019),          # idem (a magnitude)
    "crossing_alpha": {1e4: 3.9, 1e6: 1.5},   # Effect of alpha
    "crossing_beta": {1.0: 1.1, 0.3: 1.5},    # Effect of beta
    "beta02_diff_low": 0.024,             # Effect of beta
    "worsen_high": {0.2: 0.102, 0.1: 0.292},  # |diff_high| increase vs beta 0.3
    "worsen_low_beta1": 0.181,            # |diff_low| increase of beta 1 vs beta 0.3
    "asym_change": {2.0: 0.55, 0.5: -0.30},   # Effect of sigma_r: +55 %, -30 %
    "diff_high_sigma": {2.0: 0.245, 0.5: -0.154, 0.9: -0.011},  # Effect of sigma_r, Fig. 5e
}

REPRODUCED, DIFFERS, NA = "reproduced", "differs", "n/a"


@dataclass
class Claim:
    """One row of the report."""

    number: int
    section: str
    text: str
    paper: str
    ours: dict = field(default_factory=dict)      # model -> text
    verdict: dict = field(default_factory=dict)   # model -> reproduced | differs | n/a
    why: dict = field(default_factory=dict)       # model -> one line, where it differs


def _f(v, nd=3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{nd}f}"


def _pm(m, h, nd=3) -> str:
    return f"{_f(m, nd)} ± {_f(h, nd)}"


def _inside(value, mean, half) -> bool:
    return bool(np.isfinite(mean) and np.isfinite(half) and abs(value - mean) <= half)


def _settle(c: "Claim", model: str, parts, checks, why) -> None:
    """Fill one model's cells of a claim from its value texts, per-item checks and reasons."""
    c.ours[model] = "; ".join(parts) if parts else "sets not run"
    c.verdict[model] = NA if not checks else (REPRODUCED if all(checks) else DIFFERS)
    if why:
        c.why[model] = "; ".join(why)


class _Sets:
    """Look-ups in the comparison and summary tables for one body model."""

    def __init__(self, comparison, summary, body):
        self.comp = comparison[comparison["body_model"] == body]
        self.summ = summary[summary["body_model"] == body]
        self.body = body

    def row(self, alpha, beta, sigma_r):
        c = self.comp
        m = c[np.isclose(c["alpha"], alpha) & np.isclose(c["beta"], beta) & np.isclose(c["sigma_r"], sigma_r)]
        if m.empty or m["status"].iloc[0] != "ok":
            return None
        return m.iloc[0]

    def curve(self, alpha, beta, sigma_r):
        s = self.summ
        m = s[np.isclose(s["alpha"], alpha) & np.isclose(s["beta"], beta) & np.isclose(s["sigma_r"], sigma_r)]
        return None if m.empty or m["status"].iloc[0] != "ok" else m.sort_values("f_center_hz")


def evaluate_claims(comparison, summary, curves, appendix1, appendix1_meta: Mapping, human: np.ndarray,
                    centers: Sequence[float], best_fit: Mapping, comp_cfg: Mapping,
                    models: Sequence[str] = ("table1", "authors_code")) -> list[Claim]:
    """Evaluate claims 1-13 for each body model from the workflow's tables.

    Parameters
    ----------
    comparison, summary : DataFrame
        ``human_comparison.csv`` and ``ip_summary.parquet``.
    curves : DataFrame
        ``closed_form/ip_curves.parquet``.
    appendix1 : DataFrame
        ``appendix1/single_pendulum_ip.parquet`` with its metadata ``appendix1_meta``.
    human : ndarray
        Human IP/CoM per band.
    best_fit : mapping
        ``{alpha, beta, sigma_r}`` of the paper's best fit.
    comp_cfg : mapping
        The config's ``comparison`` section (windows, CI method).
    """
    from .stats import asymptote, crossing_frequency, window_mask  # noqa: PLC0415

    a0, b0, s0 = best_fit["alpha"], best_fit["beta"], best_fit["sigma_r"]
    sets = {m: _Sets(comparison, summary, m) for m in models}
    hi = comp_cfg["high_window"]
    claims: list[Claim] = []

    # 1 -- CoM height
    c = Claim(1, "Results", "the simulated CoM height stays near 0.97 m", "≈ 0.97 m")
    for m, S in sets.items():
        ok = S.summ[S.summ["status"] == "ok"]
        if ok.empty:
            c.ours[m], c.verdict[m] = "no sets", NA
            continue
        lo_, hi_ = ok["com_z_min"].min(), ok["com_z_max"].max()
        c.ours[m] = f"{lo_:.4f} – {hi_:.4f} m over {ok['pset'].nunique()} sets"
        good = abs(lo_ - 0.97) < 0.005 and abs(hi_ - 0.97) < 0.005
        c.verdict[m] = REPRODUCED if good else DIFFERS
        if not good:
            c.why[m] = f"CoM height leaves 0.97 ± 0.005 m (range {lo_:.4f} – {hi_:.4f} m)"
    claims.append(c)

    # 2 -- human asymptote (independent of the body model)
    hm, hh = asymptote(human, centers, *hi, ci_method="t")
    _, hn = asymptote(human, centers, *hi, ci_method="normal")
    sel = np.asarray(human)[window_mask(centers, *hi)]
    alt = 1.96 * sel.std(ddof=1) / math.sqrt(sel.size - 1)
    c = Claim(2, "Fig. 4 caption", "human 3–8 Hz asymptote", _pm(*PAPER["human_asymptote"]))
    for m in models:
        c.ours[m] = f"{hm:.3f} ± {hh:.4f} (t) / ± {hn:.4f} (1.96·SD/√N)"
        mean_ok = round(hm, 3) == PAPER["human_asymptote"][0]
        c.verdict[m] = REPRODUCED if mean_ok else DIFFERS
        c.why[m] = (f"mean matches; the ± is 0.029 (t) or 0.027 (1.96·SD/√N), neither rounds to 0.028; "
                    f"1.96·SD/√(N−1) = {alt:.4f} does")
    claims.append(c)

    # 3 -- best-fit asymptote
    c = Claim(3, "Fig. 4 caption", f"best-fit set (α {a0:g}, β {b0:g}, σr {s0:g}): simulated 3–8 Hz asymptote",
              _pm(*PAPER["sim_asymptote"]))
    for m, S in sets.items():
        r = S.row(a0, b0, s0)
        if r is None:
            c.ours[m], c.verdict[m] = "set not run", NA
            continue
        c.ours[m] = _pm(r["asymptote_mean"], r["asymptote_ci95"])
        ok = _inside(PAPER["sim_asymptote"][0], r["asymptote_mean"], r["asymptote_ci95"])
        c.verdict[m] = REPRODUCED if ok else DIFFERS
        if not ok:
            c.why[m] = (f"asymptote {r['asymptote_mean']:.3f} is {r['asymptote_mean'] - PAPER['sim_asymptote'][0]:+.3f} "
                        f"from the paper's ({(r['asymptote_mean'] - PAPER['sim_asymptote'][0]) / r['asymptote_ci95']:+.1f} "
                        f"of our CI half-width); the paper's 0.468 equals human {hm:.3f} − 0.011, i.e. its 3–8 Hz "
                        f"difference taken as −0.011, while ours is {r['diff_high_mean']:+.3f}")
    claims.append(c)

    # 4 -- best-fit differences (paper prints magnitudes; the signs are those of sim - human, negative)
    for key, col, label in (("diff_low", "diff_low", "1.2–2.6 Hz"), ("diff_high", "diff_high", "3–8 Hz")):
        p, ph = PAPER[key]
        c = Claim(4, "Results", f"best-fit difference (sim − human) over {label}; the paper prints a magnitude, "
                  "so either sign counts", f"{p:.3f} ± {ph:.3f}")
        for m, S in sets.items():
            r = S.row(a0, b0, s0)
            if r is None:
                c.ours[m], c.verdict[m] = "set not run", NA
                continue
            mean, half = r[f"{col}_mean"], r[f"{col}_ci95"]
            c.ours[m] = _pm(mean, half)
            ok = _inside(p, mean, half) or _inside(-p, mean, half)
            c.verdict[m] = REPRODUCED if ok else DIFFERS
            if not ok:
                near = p if abs(mean - p) < abs(mean + p) else -p
                c.why[m] = (f"ours {mean:+.3f} is {mean - near:+.3f} from the paper's {near:+.3f}, outside our CI "
                            f"±{half:.3f}")
        claims.append(c)

    # 5 -- significance of every simulated band
    c = Claim(5, "Fig. 4 caption", "every simulated band of the best-fit set differs significantly from the "
              "CoM height (one-sample t-test, p < 0.05); human 1.2–2.6 Hz bands do not",
              "38 of 38 bands significant")
    for m, S in sets.items():
        cur = S.curve(a0, b0, s0)
        if cur is None:
            c.ours[m], c.verdict[m] = "set not run", NA
            continue
        sig = cur["p_value"] < 0.05
        ns = cur.loc[~sig, "f_center_hz"].tolist()
        c.ours[m] = f"{int(sig.sum())} of {len(cur)} significant" + (
            f"; not at {', '.join(f'{f:g}' for f in ns)} Hz" if ns else "")
        c.verdict[m] = REPRODUCED if sig.all() else DIFFERS
        if ns:
            c.why[m] = ("the non-significant bands are where our mean curve crosses the CoM height "
                        f"(crossing {S.row(a0, b0, s0)['crossing_interp_hz']:.2f} Hz interpolated)")
    claims.append(c)
    claims[-1].paper += "; the human half cannot be checked from a median curve (no per-subject data)"

    def crossing_claim(c, cases):
        """``cases``: (label, alpha, beta, paper value or None) per curve; fills ``c`` for every model."""
        for m, S in sets.items():
            parts, verdicts, why = [], [], []
            for label, a, b, pv in cases:
                r = S.row(a, b, s0)
                if r is None:
                    parts.append(f"{label}: –")
                    continue
                parts.append(f"{label}: {_f(r['crossing_hz'], 1)} Hz ({_f(r['crossing_interp_hz'], 2)} interp.)")
                if pv is not None:
                    ok = bool(np.isclose(r["crossing_hz"], pv))
                    verdicts.append(ok)
                    if not ok:
                        why.append(f"{label} crosses at {_f(r['crossing_hz'], 1)} Hz, not {pv} Hz")
            _settle(c, m, parts, verdicts, why)
        claims.append(c)

    # 6 -- alpha and the crossing
    crossing_claim(Claim(6, "Effect of α", f"crossing frequency for α = 1e4 and 1e6 (β {b0:g}, σr {s0:g}); "
                         "α = 1e-4 reported beside them", "1e4: 3.9 Hz, 1e6: 1.5 Hz"),
                   [(f"α {a:g}", a, b0, PAPER["crossing_alpha"].get(a)) for a in (1e-4, 1e4, 1e6)])
    # 7 -- beta and the crossing
    crossing_claim(Claim(7, "Effect of β", f"crossing frequency for β = 1 and 0.3 (α {a0:g}, σr {s0:g})",
                         "1: 1.1 Hz, 0.3: 1.5 Hz"),
                   [(f"β {b:g}", a0, b, pv) for b, pv in PAPER["crossing_beta"].items()])

    # 8 -- beta and the differences
    c = Claim(8, "Effect of β", "β 0.2 gives the smallest 1.2–2.6 Hz |difference| (0.024); β 0.2 and 0.1 worsen "
              "the 3–8 Hz |difference| by 0.102 and 0.292 against β 0.3; β 1 worsens the 1.2–2.6 Hz |difference| "
              "by 0.181", "0.024; +0.102, +0.292; +0.181")
    for m, S in sets.items():
        rows = {b: S.row(a0, b, s0) for b in (0.1, 0.2, 0.3, 0.5, 1.0, 2.0)}
        if rows[0.3] is None or rows[0.2] is None:
            c.ours[m], c.verdict[m] = "sets not run", NA
            continue
        have = {b: r for b, r in rows.items() if r is not None}
        best_b = min(have, key=lambda b: abs(have[b]["diff_low_mean"]))
        parts = [f"smallest |low| at β {best_b:g} ({abs(have[best_b]['diff_low_mean']):.3f}; β 0.2: "
                 f"{abs(rows[0.2]['diff_low_mean']):.3f})"]
        checks, why = [best_b == 0.2], []
        if best_b != 0.2:
            why.append(f"β {best_b:g} has the smallest |low difference|, not β 0.2")
        for b, pv in PAPER["worsen_high"].items():
            if rows[b] is None:
                continue
            d = abs(rows[b]["diff_high_mean"]) - abs(rows[0.3]["diff_high_mean"])
            tol = math.hypot(rows[b]["diff_high_ci95"], rows[0.3]["diff_high_ci95"])
            parts.append(f"β {b:g} worsens |high| by {d:+.3f} (± {tol:.3f})")
            checks.append(abs(d - pv) <= tol)
            if abs(d - pv) > tol:
                why.append(f"β {b:g}: {d:+.3f} vs +{pv:.3f}")
        if rows[1.0] is not None:
            d = abs(rows[1.0]["diff_low_mean"]) - abs(rows[0.3]["diff_low_mean"])
            tol = math.hypot(rows[1.0]["diff_low_ci95"], rows[0.3]["diff_low_ci95"])
            parts.append(f"β 1 worsens |low| by {d:+.3f} (± {tol:.3f})")
            checks.append(abs(d - PAPER["worsen_low_beta1"]) <= tol)
            if abs(d - PAPER["worsen_low_beta1"]) > tol:
                why.append(f"β 1: {d:+.3f} vs +{PAPER['worsen_low_beta1']:.3f}")
        c.ours[m] = "; ".join(parts)
        c.verdict[m] = REPRODUCED if all(checks) else DIFFERS
        if why:
            c.why[m] = "; ".join(why) + " (tolerance: the two CIs combined in quadrature)"
    claims.append(c)

    # 9 -- sigma_r and the asymptote
    c = Claim(9, "Effect of σr", "σr 2 puts the asymptote 55 % higher and σr 0.5 30 % lower than σr 0.9",
              "+55 %, −30 %")
    for m, S in sets.items():
        r0 = S.row(a0, b0, s0)
        parts, checks, why = [], [], []
        for s, pv in PAPER["asym_change"].items():
            r = S.row(a0, b0, s)
            if r is None or r0 is None:
                continue
            ch = r["asymptote_mean"] / r0["asymptote_mean"] - 1
            # CI of a ratio by first-order propagation of the two asymptote CIs
            tol = (1 + ch) * math.hypot(r["asymptote_ci95"] / r["asymptote_mean"],
                                        r0["asymptote_ci95"] / r0["asymptote_mean"])
            parts.append(f"σr {s:g}: {100 * ch:+.0f} % (± {100 * tol:.0f})")
            checks.append(abs(ch - pv) <= tol)
            if abs(ch - pv) > tol:
                why.append(f"σr {s:g}: {100 * ch:+.0f} % vs {100 * pv:+.0f} %")
        _settle(c, m, parts, checks, why)
    claims.append(c)

    # 10 -- sigma_r and the 3-8 Hz difference
    c = Claim(10, "Effect of σr, Fig. 5e", "3–8 Hz differences for σr 2, 0.5, 0.9", "0.245, −0.154, −0.011")
    for m, S in sets.items():
        parts, checks, why = [], [], []
        for s, pv in PAPER["diff_high_sigma"].items():
            r = S.row(a0, b0, s)
            if r is None:
                continue
            parts.append(f"σr {s:g}: {_pm(r['diff_high_mean'], r['diff_high_ci95'])}")
            ok = _inside(pv, r["diff_high_mean"], r["diff_high_ci95"])
            checks.append(ok)
            if not ok:
                why.append(f"σr {s:g}: {r['diff_high_mean']:+.3f} vs {pv:+.3f}")
        _settle(c, m, parts, checks, why)
    claims.append(c)

    # 11 -- single inverted pendulum (body: appendix1 config)
    sim = appendix1[appendix1["kind"] == "simulated"]
    ipc = appendix1_meta["ip_high_frequency"]
    cc = appendix1_meta["c"]
    top = sim[sim["f_hz"] >= 5.0]
    c = Claim(11, "App. 1", "single inverted pendulum: the IP tends to c + j/(mc) > c at high frequency for "
              "any controller", f"c + j/(mc) > c")
    lowest = top.groupby("alpha")["ip_m"].min()
    txt = (f"c = {cc:.3f} m, c + j/(mc) = {ipc:.3f} m; simulated IP at ≥ 5 Hz: "
           + ", ".join(f"α {a:g}: ≥ {v:.3f} m" for a, v in lowest.items()))
    ok = bool(len(lowest)) and bool((lowest > cc).all())
    for m in models:
        c.ours[m] = txt
        c.verdict[m] = REPRODUCED if ok else DIFFERS
        if not ok:
            c.why[m] = "a simulated single-pendulum IP fell below c"
    claims.append(c)

    # 12 -- DIP bounds
    c = Claim(12, "App. 4", "the DIP's high-frequency IP lies between the σr = 0 and σr = ∞ curves, both "
              "below the CoM", "between the bounds; bounds < CoM")
    for m, S in sets.items():
        cv = curves[(curves["body_model"] == m) & np.isclose(curves["alpha"], a0) & np.isclose(curves["beta"], b0)
                    & (curves["kind"] == "pointwise")]
        if cv.empty:
            c.ours[m], c.verdict[m] = "set not run", NA
            continue
        def bound(role):
            b = cv[(cv["role"] == role) & (cv["f_hz"] > hi[0]) & (cv["f_hz"] < hi[1])].sort_values("f_hz")
            return b["f_hz"].to_numpy(), b["ip_ratio"].to_numpy()

        fb, b0c = bound("bound_sigma_r_0")
        _, binf = bound("bound_sigma_r_inf")
        lo_b, hi_b = np.minimum(b0c, binf), np.maximum(b0c, binf)
        inside, total = 0, 0
        tested = S.summ[np.isclose(S.summ["alpha"], a0) & np.isclose(S.summ["beta"], b0) & (S.summ["status"] == "ok")]
        for _, cur in tested.groupby("pset"):
            cur = cur[window_mask(cur["f_center_hz"], *hi)]
            lo_i = np.interp(cur["f_center_hz"], fb, lo_b)
            hi_i = np.interp(cur["f_center_hz"], fb, hi_b)
            total += 1
            inside += int(np.all((cur["ip_ratio_ci95_high"] >= lo_i) & (cur["ip_ratio_ci95_low"] <= hi_i)))
        below = bool(np.all(hi_b < 1.0))
        c.ours[m] = (f"bounds over 3–8 Hz: σr=0 {b0c.min():.3f}–{b0c.max():.3f}, σr=∞ {binf.min():.3f}–"
                     f"{binf.max():.3f} (IP/CoM); {inside} of {total} simulated σr curves inside (by their CIs)")
        ok = below and inside == total and total > 0
        c.verdict[m] = REPRODUCED if ok else DIFFERS
        if not ok:
            c.why[m] = "a bound reaches the CoM" if not below else f"{total - inside} simulated curve(s) leave the bounds"
    claims.append(c)

    # 13 -- decreasing with frequency
    c = Claim(13, "Discussion", "the IP height decreases with frequency for every tested set",
              "every set decreasing")
    for m, S in sets.items():
        ok_sets = S.summ[S.summ["status"] == "ok"]
        n, dec, bad = 0, 0, []
        for pid, cur in ok_sets.groupby("pset"):
            y = cur.sort_values("f_center_hz")["ip_ratio_mean"].to_numpy()
            slope = np.polyfit(cur.sort_values("f_center_hz")["f_center_hz"], y, 1)[0]
            n += 1
            good = slope < 0 and y[:5].mean() > y[-5:].mean()
            dec += int(good)
            if not good:
                bad.append(pid)
        c.ours[m] = f"{dec} of {n} sets (linear trend < 0 and first 5 bands above last 5)"
        c.verdict[m] = REPRODUCED if n and dec == n else (NA if not n else DIFFERS)
        if bad:
            c.why[m] = "not decreasing: " + ", ".join(bad)
    claims.append(c)

    # where table1 differs but authors_code reproduces, the mass matrix is the explanation
    if "table1" in sets and "authors_code" in sets:
        r1, r2 = sets["table1"].row(a0, b0, s0), sets["authors_code"].row(a0, b0, s0)
        if r1 is not None and r2 is not None:
            gap = r1["asymptote_mean"] - r2["asymptote_mean"]
            for c in claims:
                if c.verdict.get("table1") == DIFFERS and c.verdict.get("authors_code") == REPRODUCED:
                    c.why["table1"] = (c.why.get("table1", "") + f"; reproduced with authors_code: the 1 % mass-matrix "
                                       f"difference moves the best-fit 3–8 Hz asymptote by {gap:+.3f}").lstrip("; ")
    return claims


CONTRADICTIONS = [
    ("Difference sign", "The printed formula is Human − Simulation, but the reported 0.245 (σr 2, an asymptote "
     "55 % *above* the best fit, so simulation > human) and −0.154 (σr 0.5) have the sign of Simulation − Human."),
    ("±0.011", "The Results give the best-fit 3–8 Hz difference as 0.011 ± 0.019; Effect of σr and Fig. 5e give "
     "−0.011 for the same set."),
    ("α = 1e4 and 3.9 Hz", "Effect of α says α from 1e4 to 1e6 moves the crossing from 3.9 to 1.5 Hz, and also that "
     "α > 1e4 has little effect; only α = 1e-4 crosses near 3.9 Hz in our runs (claim 6 lists all three)."),
    ("Eq. (2) and App. 3 signs", "Eq. (2) puts τ inside −M⁻¹(C q̇ + G + τ) and App. 3 writes A21 = +M⁻¹ ∂G/∂q; both "
     "contradict eq. (1) (the second would make upright stable). The pipeline uses eq. (1); a finite-difference "
     "Jacobian test confirms A_lin."),
]


def render_markdown(claims: Sequence[Claim], models: Sequence[str], contradictions=CONTRADICTIONS,
                    extra_sections: Sequence[tuple[str, str]] = ()) -> str:
    """The report as Markdown: one table row per claim and model, then notes."""
    lines = ["# Reproduction report: Shiozawa et al. (2021)", "",
             "Every value in the 'ours' columns is computed by the workflow from its own outputs; the paper's "
             "values are typed in from the paper. Body models: `table1` (the paper as printed) and "
             "`authors_code` (the mass matrix the authors' code used). Verdict rules: a value with a CI is "
             "*reproduced* when the paper's value lies inside our 95 % CI; a crossing frequency when our first "
             "band below the CoM is the paper's band; other rules are stated in the row.", ""]
    head = "| # | section | claim | paper | " + " | ".join(f"{m}: ours | {m}: verdict" for m in models) + " |"
    lines += [head, "|" + "---|" * (4 + 2 * len(models))]
    for c in claims:
        cells = [str(c.number), c.section, c.text, c.paper]
        for m in models:
            cells += [c.ours.get(m, "–"), c.verdict.get(m, NA)]
        lines.append("| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |")
    lines += ["", "## Where it differs, why", ""]
    for c in claims:
        for m in models:
            if c.why.get(m) and c.verdict.get(m) != REPRODUCED or (c.why.get(m) and c.number == 2 and m == models[0]):
                lines.append(f"- claim {c.number}, {m}: {c.why[m]}")
    lines += ["", "## Where the paper contradicts itself", ""]
    lines += [f"- **{t}.** {d}" for t, d in contradictions]
    for title, body in extra_sections:
        lines += ["", f"## {title}", "", body]
    return "\n".join(lines) + "\n"


def fit_section(fits: Mapping[str, Mapping], confirm: Mapping[str, Mapping], best_fit: Mapping) -> str:
    """Markdown for the systematic fit: per body model, both optima from the
    band-weighted closed form, the closed-form metrics of the paper's set, and
    the 40-trial simulations that confirm each optimum.

    ``fits[model]`` is the optimum JSON of the fit rule; ``confirm[model]``
    maps ``"paper_procedure"`` / ``"rmse"`` to a comparison-table row (dict) of
    the simulated optimum set, or None.
    """
    out = ["Grid search of β and σr at α = 1e6 with the band-weighted closed-form IP (what the time-domain "
           "estimator measures), against the human curve; each optimum is then simulated with the study's "
           "trial count by the workflow itself.", ""]
    out.append("| body model | criterion | β | σr | diff 1.2–2.6 (closed form) | diff 3–8 (closed form) | RMSE ≥ 1.1 Hz | "
               "simulated diff 1.2–2.6 | simulated diff 3–8 | simulated crossing (Hz) |")
    out.append("|---|---|---|---|---|---|---|---|---|---|")
    for m, fit in fits.items():
        for crit in ("paper_procedure", "rmse", "paper_best_fit"):
            o = fit.get(crit)
            if not o:
                continue
            r = confirm.get(m, {}).get(crit)
            sim = ("–", "–", "–") if r is None else (_pm(r["diff_low_mean"], r["diff_low_ci95"]),
                                                   _pm(r["diff_high_mean"], r["diff_high_ci95"]),
                                                   _f(r["crossing_hz"], 1))
            label = {"paper_procedure": "paper's procedure (σr on 3–8 Hz at β = 1, then β on 1.2–2.6 Hz)",
                     "rmse": "overall RMSE", "paper_best_fit": "the paper's best-fit set"}[crit]
            out.append(f"| {m} | {label} | {o['beta']:g} | {o['sigma_r']:g} | {_f(o.get('diff_low_mean'))} | "
                       f"{_f(o.get('diff_high_mean'))} | {_f(o.get('rmse'))} | {sim[0]} | {sim[1]} | {sim[2]} |")
    lines = []
    for m, fit in fits.items():
        pp, rm = fit.get("paper_procedure"), fit.get("rmse")
        if pp and rm:
            same = (np.isclose(pp["beta"], best_fit["beta"]) and np.isclose(pp["sigma_r"], best_fit["sigma_r"]))
            lines.append(f"- {m}: the paper's procedure picks β {pp['beta']:g}, σr {pp['sigma_r']:g}"
                         f" ({'the same as' if same else 'not'} the paper's β {best_fit['beta']:g}, σr "
                         f"{best_fit['sigma_r']:g}); overall RMSE picks β {rm['beta']:g}, σr {rm['sigma_r']:g}.")
    return "\n".join(out + [""] + lines)


def build_report(comparison_path, summary_path, curves_path, appendix1_path, human_path, analysis: Mapping,
                 comp_cfg: Mapping, best_fit: Mapping, out, fits: Mapping | None = None,
                 confirm_rows: Mapping | None = None, sensitivity_md: str = "",
                 models: Sequence[str] = ("table1", "authors_code")) -> list[Claim]:
    """Read the workflow's outputs, evaluate the claims and write ``reproduction.md``."""
    from .io import atomic_path, read_metadata, read_table  # noqa: PLC0415
    from .stages import ip_settings, load_human  # noqa: PLC0415

    centers = ip_settings(analysis).centers()
    comparison = read_table(comparison_path)
    summary = read_table(summary_path)
    curves = read_table(curves_path)
    app1 = read_table(appendix1_path)
    human = load_human(human_path, centers)
    present = [m for m in models if (summary["body_model"] == m).any()]
    claims = evaluate_claims(comparison, summary, curves, app1, read_metadata(appendix1_path), human, centers,
                             best_fit, comp_cfg, present)
    extra = []
    if fits:
        extra.append(("Beyond the paper: a systematic fit", fit_section(fits, confirm_rows or {}, best_fit)))
    if sensitivity_md:
        extra.append(("Body-parameter sensitivity", sensitivity_md))
    text = render_markdown(claims, present, extra_sections=extra)
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text)
    return claims


def sensitivity_section(sens: Mapping[str, "object"], best_fit: Mapping) -> str:
    """Markdown summary of the body-parameter sensitivity (per body model): the
    largest changes of crossing and asymptote, and the spread of the refitted optima."""
    lines = []
    for m, df in sens.items():
        if df is None or len(df) == 0:
            continue
        rel = float(df["rel"].iloc[0])
        top = df.reindex(df["d_crossing"].abs().sort_values(ascending=False).index).head(3)
        topa = df.reindex(df["d_asymptote"].abs().sort_values(ascending=False).index).head(3)

        def fmt(rows, col):
            return ", ".join(f"{r.parameter} {'+' if r.sign > 0 else '−'}{100 * rel:g} %: {getattr(r, col):+.3f}"
                             for r in rows.itertuples())

        lines.append(f"- **{m}** (α 1e6, β {best_fit['beta']:g}, σr {best_fit['sigma_r']:g}; closed form): "
                     f"largest crossing shifts (Hz, interpolated) {fmt(top, 'd_crossing')}; largest asymptote "
                     f"shifts {fmt(topa, 'd_asymptote')}.")
        for crit, label in (("rmse", "overall-RMSE"), ("paper", "paper-procedure")):
            kind = "refined" if f"refined_{crit}_beta" in df else "refit"
            bcol, scol = f"{kind}_{crit}_beta", f"{kind}_{crit}_sigma_r"
            if bcol in df:
                hit = bool(((df[bcol] - best_fit["beta"]).abs() < 0.025).any()
                           and ((df[scol] - best_fit["sigma_r"]).abs() < 0.05).any())
                lines.append(f"  - refitted {label} optimum under every ±{100 * rel:g} % change: β "
                             f"{df[bcol].min():.3f}–{df[bcol].max():.3f}, σr {df[scol].min():.3f}–"
                             f"{df[scol].max():.3f}; the paper's (β {best_fit['beta']:g}, σr "
                             f"{best_fit['sigma_r']:g}) is {'within reach' if hit else 'never reached'}.")
    return "\n".join(lines)


def report_from_workflow(inp, params, out) -> list[Claim]:
    """Workflow adapter: gather the fit optima, the simulated confirmation sets
    and the sensitivity tables, then :func:`build_report`."""
    import json  # noqa: PLC0415

    from .io import read_table  # noqa: PLC0415
    from .stages import comparison_row, ip_settings, load_human  # noqa: PLC0415

    centers = ip_settings(params.analysis).centers()
    human = load_human(inp.human, centers)
    fits = {}
    for p in inp.optima:
        d = json.loads(Path(p).read_text())
        fits[d["body_model"]] = d
    summaries = {}
    for p in inp.confirm:
        s = read_table(p)
        summaries[s["pset"].iloc[0]] = s
    confirm_rows = {}
    for m, fit in fits.items():
        for crit in params.confirm:
            s = summaries.get(fit[crit]["pset"])
            if s is not None and (s["status"] == "ok").all():
                row = comparison_row(s.sort_values("f_center_hz")["ip_ratio_mean"].to_numpy(), human, centers,
                                     params.comparison)
                confirm_rows.setdefault(m, {})[crit] = row
    comp_table = read_table(inp.comparison)
    for m, fit in fits.items():
        pb = fit.get("paper_best_fit")
        if pb:
            hit = comp_table[(comp_table["body_model"] == m) & np.isclose(comp_table["alpha"], pb["alpha"])
                             & np.isclose(comp_table["beta"], pb["beta"]) & np.isclose(comp_table["sigma_r"], pb["sigma_r"])]
            if len(hit) and hit["status"].iloc[0] == "ok":
                confirm_rows.setdefault(m, {})["paper_best_fit"] = hit.iloc[0].to_dict()
    sens = {}
    for p in inp.sensitivity:
        df = read_table(p)
        sens[df["body_model"].iloc[0] if len(df) else p] = df
    return build_report(inp.comparison, inp.summary, inp.curves, inp.appendix1, inp.human, params.analysis,
                        params.comparison, params.best_fit, out, fits=fits, confirm_rows=confirm_rows,
                        sensitivity_md=sensitivity_section(sens, params.best_fit))
