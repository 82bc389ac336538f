"""Section "Younger and older adults" of the reproduction report (``results/report/groups.md``): the group
fits, the per-subject fits and their tests, and the estimators' bias at the best-fit sets. Tables
(``group_fits.csv``, ``subject_fits.csv``, ``subject_tests.csv``, ``estimator_bias.csv``) in, Markdown out;
no files. The prose is ``templates/groups.md``."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from ..fit.bias import window_summary
from ..fit.scoring import mode_summary, scorings
from ..formatting import NOT_AVAILABLE as NA
from ..plots.groups import series_label
from .markdown import Section
from .sections import GROUPS
from .templates import fill

__all__ = ["BIAS_WINDOW_LABEL", "groups_markdown"]

#: The words for :data:`dipbalance.pipeline.groups.BIAS_WINDOW` (band centres 0.5-0.9 Hz, bins 0.488-0.977 Hz).
BIAS_WINDOW_LABEL = "0.5–1 Hz"
#: The scorings of the fits, in the order of their columns (:func:`dipbalance.fit.scoring.scorings`).
_SCORINGS = tuple(s.name for s in scorings(0.0))
_SCORING_LABELS = {
    "all_bins": "RMSE, all bins",
    "from_f_min": "RMSE from fit.rmse_f_min",
    "inverse_se2": "1/SE² weights (SE across the subject's trials)",
    "log_residuals": "log residuals",
}
#: A subject's bootstrap "puts beta on both sides of 1" if each side has more than this share of resamples.
_BOOT_TAIL = 0.025


def _cells(r: Mapping, keys, spec: str = ".3g") -> dict[str, str]:
    """``{key: r[key] as text}`` (``n/a`` where missing)."""
    return {k: NA(r[k], spec) for k in keys}


def _iqr(v) -> str:
    q = np.nanpercentile(np.asarray(v, dtype=float), [25, 50, 75])
    return f"{NA(q[1], '.3g')} [{NA(q[0], '.3g')}, {NA(q[2], '.3g')}]"


def _group_table(fits: pd.DataFrame, near: float) -> list[str]:
    out = [
        "| group | estimator | body model | CoM height (m) | β | σr | RMSE, closed form | RMSE, simulated "
        f"(trials) | frequencies | β; σr with RMSE within {100 * near:g} % of the minimum | on a grid "
        "limit |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    keys = ("beta", "sigma_r", "sim_rmse", "beta_near_min", "beta_near_max", "sigma_r_near_min", "sigma_r_near_max")
    for r in fits.to_dict("records"):
        c = _cells(r, keys)
        sim = f"{c['sim_rmse']} ({r['sim_n_trials']})" if r["sim_status"] == "ok" else f"n/a ({r['sim_status']})"
        near_range = f"{c['beta_near_min']}–{c['beta_near_max']}; {c['sigma_r_near_min']}–{c['sigma_r_near_max']}"
        out.append(
            f"| {r['group']} | {r['estimator']} | {r['body_model']} | {r['com_height_m']:.4f} | "
            f"{c['beta']} | {c['sigma_r']} | {r['rmse']:.4f} | {sim} | {r['n_bins']} | {near_range} | "
            f"{r['at_bound'] if isinstance(r['at_bound'], str) and r['at_bound'] else '–'} |"
        )
    return out


def _group_scoring_lines(fits: pd.DataFrame) -> list[str]:
    """Each group's optimum under the four scorings (grid optima; * = on a grid limit, censored)."""
    if "beta_all_bins" not in fits:
        return []
    main = str(fits["scoring"].iloc[0]) if "scoring" in fits and len(fits) else "from_f_min"
    out = [
        "The same fits under other scorings (grid optima, β; σr; * on a grid limit: censored). "
        + fill("groups", f"scoring_reason_{main}")
        + " "
        + fill("groups", f"scoring_alternative_{main}"),
        "",
        "| group | all bins | from fit.rmse_f_min | 1/SE² | log residuals |",
        "|---|---|---|---|---|",
    ]
    for r in fits.to_dict("records"):
        cells = [
            "n/a (no SE)"
            if not np.isfinite(r[f"beta_{v}"])
            else f"{NA(r[f'beta_{v}'], '.3g')}; {NA(r[f'sigma_r_{v}'], '.3g')}" + ("*" if r[f"censored_{v}"] else "")
            for v in _SCORINGS
        ]
        out.append(f"| {r['group']} | " + " | ".join(cells) + " |")
    return out + [""]


def _overlap(a: Mapping, b: Mapping, p: str) -> bool:
    return max(a[f"{p}_near_min"], b[f"{p}_near_min"]) <= min(a[f"{p}_near_max"], b[f"{p}_near_max"])


def _pair_text(a: Mapping, b: Mapping, near: float) -> str:
    ca, cb = _cells(a, ("beta", "sigma_r")), _cells(b, ("beta", "sigma_r"))
    return (
        f"{b['group']} against {a['group']}: β {cb['beta']} vs {ca['beta']} "
        f"(× {b['beta'] / a['beta']:.2f}), σr {cb['sigma_r']} vs {ca['sigma_r']} "
        f"(× {b['sigma_r'] / a['sigma_r']:.2f}), closed-form RMSE {b['rmse']:.3f} vs {a['rmse']:.3f}; "
        f"CoM height {b['com_height_m']:.3f} vs {a['com_height_m']:.3f} m ({b['body_model']} vs "
        f"{a['body_model']} body model). Ranges with RMSE within {100 * near:g} % of each minimum: "
        + "; ".join(f"{p} {'overlap' if _overlap(a, b, p) else 'do not overlap'}" for p in ("beta", "sigma_r"))
        + "."
    )


def _subject_table(subjects: pd.DataFrame, near: float) -> list[str]:
    out = [
        "| group | subjects | β median [IQR] | σr median [IQR] | RMSE median [IQR] | β > 1 | other side of "
        f"β = 1 within {100 * near:g} % of the RMSE | at a β limit | at a σr limit |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for g, s in subjects.groupby("group", sort=False):
        ab = s["at_bound"].fillna("").astype(str)
        amb = (s["rmse_other_side"] <= (1 + near) * s["rmse"]).sum()
        out.append(
            f"| {g} | {len(s)} | {_iqr(s['beta'])} | {_iqr(s['sigma_r'])} | {_iqr(s['rmse'])} | "
            f"{int((s['beta'] > 1).sum())} | {int(amb)} | {int(ab.str.contains('beta').sum())} | "
            f"{int(ab.str.contains('sigma_r').sum())} |"
        )
    return out + ["", fill("groups", "subjects_note", near=f"{100 * near:g}")]


def _scoring_table(subjects: pd.DataFrame, near: float) -> list[str]:
    """Per group and scoring: the share with beta > 1 (the upper mode), the censored count (on a grid limit:
    not averaged as observed) and the median beta of the uncensored; then how firmly the trials decide the side."""
    if "beta_all_bins" not in subjects:
        return []
    out = [
        "Sensitivity to the scoring (grid optima): β > 1 is the upper of the two modes.",
        "",
        "| group | scoring | β > 1 (share) | β ≤ 1 | censored (on a grid limit) | β median, uncensored only |",
        "|---|---|---|---|---|---|",
    ]
    for g, d in subjects.groupby("group", sort=False):
        for v in _SCORINGS:
            m = mode_summary(d[f"beta_{v}"], d[f"censored_{v}"].astype(bool))
            out.append(
                f"| {g} | {_SCORING_LABELS[v]} | {m['n_above']}/{m['n']} ({100 * m['share_above']:.0f} %) | "
                f"{m['n_at_or_below']} | {m['n_censored']} | {NA(m['median_uncensored'], '.3g')} |"
            )
    out.append("")
    for g, d in subjects.groupby("group", sort=False):
        undecided = int(d["share_boot_above"].between(_BOOT_TAIL, 1 - _BOOT_TAIL, inclusive="neither").sum())
        straddle = int(((d["beta_profile_low"] <= 1) & (d["beta_profile_high"] > 1)).sum())
        out.append(
            f"- {g}: for {undecided} of {len(d)} subjects the bootstrap over their own trials puts β on both sides "
            f"of 1 (each side in > {100 * _BOOT_TAIL:g} % of resamples); for {straddle} the objective stays within "
            f"{100 * near:g} % of its minimum on both sides of β = 1."
        )
    return out


def _effect_lines(tests: pd.DataFrame) -> list[str]:
    if "ratio" not in tests:
        return []
    out = [
        "",
        "| parameter | groups | Hodges–Lehmann ratio a/b [95 % CI] | AUC | power (MWU, observed AUC) | share > 1, "
        "a vs b | difference [Newcombe 95 % CI] | Fisher p | power (Fisher) | ratio within ≤ 1 [95 % CI] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    keys = ("ratio", "ratio_low", "ratio_high", "auc", "share_diff", "share_diff_low", "share_diff_high", "fisher_p")
    keys += ("low_mode_ratio", "low_mode_ratio_low", "low_mode_ratio_high")
    for r in tests.to_dict("records"):
        c = _cells(r, keys)
        out.append(
            f"| {r['parameter']} | {r['group_a']} (a) vs {r['group_b']} (b) | {c['ratio']} "
            f"[{c['ratio_low']}, {c['ratio_high']}] | {c['auc']} | {100 * r['mwu_power']:.0f} % | "
            f"{100 * r['share_a']:.0f} % vs {100 * r['share_b']:.0f} % | {c['share_diff']} "
            f"[{c['share_diff_low']}, {c['share_diff_high']}] | {c['fisher_p']} | "
            f"{100 * r['fisher_power']:.0f} % | {c['low_mode_ratio']} [{c['low_mode_ratio_low']}, "
            f"{c['low_mode_ratio_high']}] |"
        )
    out.append("")
    out += [f"- {r['parameter']}: {r['wording']}." for r in tests.to_dict("records")]
    return out


def _test_lines(tests: pd.DataFrame) -> list[str]:
    out = [
        "| parameter | groups | Shapiro–Wilk p (log; a, b) | Levene p (log) | Welch t on log (df), p | "
        "geometric-mean ratio a/b [95% CI] | Mann–Whitney U, p | test |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in tests.to_dict("records"):
        c = _cells(r, ("shapiro_p_a", "shapiro_p_b", "levene_p", "welch_p", "mwu_p"))
        out.append(
            f"| {r['parameter']} | {r['group_a']} (a) vs {r['group_b']} (b) | {c['shapiro_p_a']}, "
            f"{c['shapiro_p_b']} | {c['levene_p']} | {r['welch_t']:.2f} ({r['welch_df']:.1f}), "
            f"{c['welch_p']} | {r['gmean_ratio']:.2f} [{r['gmean_ratio_ci95_low']:.2f}, "
            f"{r['gmean_ratio_ci95_high']:.2f}] | {r['mwu_u']:.0f}, {c['mwu_p']} | {r['test']} |"
        )
    out.append("")
    for r in tests.to_dict("records"):
        c = _cells(r, ("p_value", "median_a", "median_b"))
        out.append(
            f"- {r['parameter']}: {r['reason']}. Result: {r['test']} statistic {NA(r['statistic'], '.4g')}, "
            f"p = {c['p_value']} (medians {c['median_a']} vs {c['median_b']})."
        )
    return out + _effect_lines(tests)


def _window_freqs(low: pd.DataFrame) -> str:
    """The frequencies of each estimator in the window, e.g. ``bpf_pca: 0.5-0.9 Hz (3)``."""
    parts = {}
    for r in low.to_dict("records"):
        kind = str(r["estimator"])
        parts.setdefault(kind, f"{kind}: {r['f_min_hz']:.3g}–{r['f_max_hz']:.3g} Hz ({r['n_freqs']})")
    return "; ".join(parts.values())


def _kernel_lines(kernel: pd.DataFrame, window, label: str) -> list[str]:
    """The co-spectral bias against the closed form weighted by the Welch window's kernel."""
    if not len(kernel):
        return []
    low = window_summary(kernel, *window)
    return [""] + [
        f"- {r['pset']}, {series_label(r['estimator'], r['variant'])} against the closed form weighted "
        f"by the Hann window's spectral kernel at the Welch settings (its leakage): mean relative bias at {label} "
        f"{100 * r['mean_rel_bias']:+.1f} % (mean abs. {100 * r['mean_abs_rel_bias']:.1f} %, max |bias|/SE "
        f"{r['max_abs_z']:.1f})."
        for r in low.to_dict("records")
    ]


def _closer_lines(low: pd.DataFrame, label: str) -> list[str]:
    """Per set: which of the filter method (``bpf_pca``, Hamming) and the cross-spectral definition (per trial)
    is closer to its closed form."""
    out = []
    for pset, d in low.groupby("pset", sort=False):
        m = d.set_index(["estimator", "variant"])["mean_abs_rel_bias"]
        spectral = [k for k in m.index if k[1] == "per_trial"]
        if ("bpf_pca", "hamming") in m.index and spectral:
            fh, sp = m[("bpf_pca", "hamming")], m[spectral[0]]
            names = (series_label("bpf_pca", "hamming"), series_label(*spectral[0]))
            closer, far = (names[1], names[0]) if sp < fh else names
            best, lo, hi = m.idxmin(), min(fh, sp), max(fh, sp)
            out.append(
                f"- {pset}: at {label} the {closer} estimator is closer to its closed "
                f"form: mean absolute relative bias {100 * lo:.1f} % against {100 * hi:.1f} % for the {far} "
                f"one ({100 * (hi - lo):.1f} percentage points, × {hi / lo:.1f}); closest of all: "
                f"{series_label(*best)} ({100 * m[best]:.1f} %)."
            )
    return out


def _bias_table(bias: pd.DataFrame, window, label: str) -> list[str]:
    low = window_summary(bias, *window)
    high = window_summary(bias, window[1], np.inf).set_index(["pset", "estimator", "variant"])["max_abs_z"]
    intro = fill(
        "groups", "bias_intro", n_trials=int(bias["n_trials"].max()), window=label, frequencies=_window_freqs(low)
    )
    out = [
        intro,
        "",
        "| set | estimator | mean relative bias | mean abs. relative bias | max abs. bias / SE | "
        f"max abs. bias / SE above {window[1]:g} Hz |",
        "|---|---|---|---|---|---|",
    ]
    for r in low.to_dict("records"):
        out.append(
            f"| {r['pset']} | {series_label(r['estimator'], r['variant'])} | "
            f"{100 * r['mean_rel_bias']:+.1f} % | {100 * r['mean_abs_rel_bias']:.1f} % | {r['max_abs_z']:.1f} | "
            f"{high.get((r['pset'], r['estimator'], r['variant']), np.nan):.1f} |"
        )
    return out + [""] + _closer_lines(low, label)


def _bias_lines(bias: pd.DataFrame, window, label: str) -> list[str]:
    kernel = bias[bias["closed_form"] == "welch_kernel"]
    bias = bias[bias["closed_form"] != "welch_kernel"]
    return _bias_table(bias, window, label) + _kernel_lines(kernel, window, label)


def _scored_text(fits: pd.DataFrame) -> str:
    if "scoring" not in fits or not len(fits) or fits["scoring"].iloc[0] == "all_bins":
        return "all frequencies of the curve"
    return "the frequencies from `fit.rmse_f_min` (config `fit.scoring`; other scorings below)"


def _intro(group_fits: pd.DataFrame, grid: Mapping | None) -> str:
    span = ""
    if grid:
        b, s = grid["beta"], grid["sigma_r"]
        span = (
            f" (β {NA(min(b), '.3g')}–{NA(max(b), '.3g')}, {len(b)} values; "
            f"σr {NA(min(s), '.3g')}–{NA(max(s), '.3g')}, {len(s)} values)"
        )
    return fill(
        "groups",
        "intro",
        alpha=NA(group_fits["alpha"].iloc[0], ".3g") if len(group_fits) else "n/a",
        scored=_scored_text(group_fits),
        span=span,
        refined=" refined off the grid" if (grid or {}).get("refine", True) else "",
    )


def groups_markdown(
    group_fits: pd.DataFrame,
    subjects: pd.DataFrame | None = None,
    tests: pd.DataFrame | None = None,
    bias: pd.DataFrame | None = None,
    grid: Mapping | None = None,
    *,
    near: float,
    bias_window: tuple[float, float],
) -> str:
    """The section "Younger and older adults" (group fits, per-subject fits and tests) and the estimator-bias
    paragraph, as Markdown: first line ``# Younger and older adults``, subsections ``###``.

    ``grid``: ``{beta: [...], sigma_r: [...], refine: bool}`` of the fits; ``near``: the relative RMSE margin of
    the near-optimal ranges (``group_fits.csv``'s ``*_near_*``); ``bias_window``: the frequencies (Hz) of the
    bias summary, :data:`BIAS_WINDOW_LABEL` in words.
    """
    lines = [_intro(group_fits, grid), ""]
    lines += _group_table(group_fits, near) + [""] + _group_scoring_lines(group_fits)
    rows = group_fits.to_dict("records")
    lines += [
        f"- {_pair_text(a, b, near)}"
        for i, a in enumerate(rows)
        for b in rows[i + 1 :]
        if a["estimator"] == b["estimator"]
    ] + [""]
    if subjects is not None and len(subjects):
        lines += ["### Per subject", "", fill("groups", "subjects_intro"), ""]
        lines += _subject_table(subjects, near) + [""] + _scoring_table(subjects, near) + [""]
        if tests is not None and len(tests):
            lines += _test_lines(tests) + [""]
    if bias is not None and len(bias):
        lines += ["### Estimator bias at the best-fit sets", ""] + _bias_lines(bias, bias_window, BIAS_WINDOW_LABEL)
        lines += [""]
    title, level = GROUPS
    return Section(title, "\n".join(lines), level).markdown()
