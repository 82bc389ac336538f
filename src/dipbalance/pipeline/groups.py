"""Rules of ``workflow/rules/groups.smk``: the fit of (beta, sigma_r) per human group and per subject,
its simulated confirmation, the bias of the IP estimators at the paper's best-fit sets, and the
report section "Younger and older adults".

- :func:`run_group_fit` (checkpoint ``group_fit``): one group's grid and optimum;
- :func:`run_group_fits` (rule ``group_fits``): every group's optimum against the simulation of its
  set -> ``results/tables/group_fits.csv`` and the Fig. 4-style figure;
- :func:`run_subject_fits` (rule ``subject_fits``): every subject's fit, the two-sample tests and the
  distribution figure;
- :func:`run_estimator_bias` (rule ``estimator_bias``): filter (Hamming, Hann) and co-spectral
  estimates of simulated trials against their closed forms;
- :func:`groups_markdown` / :func:`write_groups_report` (rule ``groups_report``).

The science is in :mod:`dipbalance.fit.groups`; the figures in :mod:`dipbalance.plots.groups`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ..fit.bias import BIAS_COLUMNS, set_bias, window_summary
from ..fit.engine import FitProblem
from ..fit.groups import (
    AMBIGUOUS_REL,
    SUBJECT_COLUMNS,
    TEST_COLUMNS,
    GroupFitSettings,
    HumanGroup,
    compare_groups,
    confirmation,
    curve_model,
    group_fit,
    subject_curves,
    subject_fits,
    subject_trials,
)
from ..fit.model import ModelSettings
from ..fit.scoring import mode_summary
from ..io import (
    atomic_path,
    read_human_curve,
    read_human_subjects,
    read_json,
    read_metadata,
    read_table,
    read_trial_columns,
    write_json,
    write_table,
)
from ..plots.groups import ESTIMATOR_LABELS, plot_estimator_bias, plot_group_fits, plot_subject_fits
from ..plots.style import save_figure

__all__ = [
    "GROUP_FIT_COLUMNS",
    "SUBJECT_FIT_COLUMNS",
    "BIAS_COLUMNS",
    "BIAS_WINDOW",
    "run_group_fit",
    "run_group_fits",
    "run_subject_fits",
    "run_estimator_bias",
    "groups_markdown",
    "write_groups_report",
]

#: Columns of ``results/tables/group_fits.csv``; ``beta``, ``sigma_r``, ``rmse``: the simulated optimum
#: (the refined one rounded to 3 significant digits), ``sim_rmse``: its simulation's RMSE.
GROUP_FIT_COLUMNS = [
    "group",
    "body_model",
    "estimator",
    "com_height_m",
    "alpha",
    "scoring",
    "beta",
    "sigma_r",
    "rmse",
    "n_bins",
    "sim_rmse",
    "sim_n_trials",
    "sim_status",
    "pset",
    "beta_refined",
    "sigma_r_refined",
    "rmse_refined",
    "beta_grid",
    "sigma_r_grid",
    "rmse_grid",
    "at_bound",
    "beta_near_min",
    "beta_near_max",
    "sigma_r_near_min",
    "sigma_r_near_max",
    *(
        f"{k}_{v}"
        for v in ("all_bins", "from_f_min", "inverse_se2", "log_residuals")
        for k in ("beta", "sigma_r", "censored")
    ),
]
#: The scoring variants of the subject fits (:func:`dipbalance.fit.scoring.scorings`).
SCORING_NAMES = ("all_bins", "from_f_min", "inverse_se2", "log_residuals")
#: The other objective beside the chosen one, and its reason (the report's wording).
SCORING_ALTERNATIVES = {
    "from_f_min": (
        "Scoring every bin instead (`fit.scoring: all_bins`, first column) counts every value the source "
        "published, at the price that the few lowest bins decide the fit."
    ),
    "all_bins": (
        "Scoring from `fit.rmse_f_min` instead (`fit.scoring: from_f_min`, second column) leaves out the bins "
        "where the closed form models the estimator least well."
    ),
}
#: What each objective of config ``fit.scoring`` is, and why one would choose it (the report's wording).
SCORING_REASONS = {
    "from_f_min": (
        "The fits above, the body-model fit (`results/fit/<body>/`) and the subject fits all score the bins from "
        "`fit.rmse_f_min` (config `fit.scoring: from_f_min`), so a curve fitted by two rules gets one optimum: "
        "below it the filter method's closed form is not an unbiased model of its estimate (its lowest bands read "
        "low against the band-weighted closed form, an effect of the record's edges; the co-spectral estimator's "
        "Welch-kernel closed form is within about 1 % there), and the few bins there can carry most of the "
        "squared error."
    ),
    "all_bins": (
        "The fits above, the body-model fit (`results/fit/<body>/`) and the subject fits all score every bin of "
        "the curve (config `fit.scoring: all_bins`), so a curve fitted by two rules gets one optimum: every value "
        "the source published counts, at the price that the few lowest bins, where the closed form models the "
        "estimator least well, carry most of the squared error."
    ),
}
#: Columns of ``results/tables/subject_fits.csv``: the fit, then its sensitivity (the grid optimum under each
#: scoring, censored = on a grid limit; the exact bootstrap over the subject's trials; the profile range of beta
#: with the objective within AMBIGUOUS_REL of its minimum).
SUBJECT_FIT_COLUMNS = [
    "group",
    "subject",
    *SUBJECT_COLUMNS[:4],
    "n_trials",
    *SUBJECT_COLUMNS[4:],
    *(f"{k}_{v}" for v in SCORING_NAMES for k in ("beta", "sigma_r", "censored")),
    "beta_boot_low",
    "beta_boot_high",
    "share_boot_above",
    "beta_profile_low",
    "beta_profile_high",
]
#: Frequencies (Hz) of "0.5-1 Hz" in the bias summary: the band centres 0.5, 0.7, 0.9 and the spectral
#: bins 0.488 ... 0.977 Hz.
BIAS_WINDOW = (0.45, 1.0)
BIAS_WINDOW_LABEL = "0.5–1 Hz"


# ============================================================================ group fit
def run_group_fit(
    group: HumanGroup, model: ModelSettings, settings: GroupFitSettings, human_path, out_grid, out_optimum
) -> dict:
    """Rule ``group_fit``: closed-form fit of one human group's curve (:func:`~dipbalance.fit.groups.group_fit`).

    The RMSE is over the frequencies of config ``fit.scoring`` (:func:`~dipbalance.fit.scoring.objective`:
    from ``fit.rmse_f_min`` or all of them, as the body-model fit of rule fit_grid); the model is the group's
    estimator's closed form for its body model, divided by the group's ``com_height`` (default the body's upright
    CoM height); the 1/SE^2 scoring takes the file's ``ip_ratio_sd`` where it has one.
    Writes the grid (one row per (beta, sigma_r): ``rmse``, ``pset``) and a JSON with ``grid_optimum``,
    ``refined`` (off the grid if ``fit.refine``), ``optimum`` (the refined one rounded to 3 significant
    digits, with its ``pset`` id: the set the workflow simulates), ``at_bound`` and ``curves``
    (frequencies, human, model at ``optimum``).
    """
    t0 = time.perf_counter()
    cm = curve_model(group, settings.alpha, model)
    human = read_human_curve(human_path, cm.f)
    table = read_table(human_path)
    sd = table["ip_ratio_sd"].to_numpy(float) if "ip_ratio_sd" in table.columns else None
    grid, out = group_fit(group, FitProblem(cm, settings.grid, human[None], settings.scoring), settings, sd)
    out["seconds"] = time.perf_counter() - t0
    write_table(grid, out_grid, metadata={"group": group.name, "body_model": out["body_model"]})
    write_json(out_optimum, out)
    return out


# ============================================================================ confirmation
def _group_row(name: str, opt: Mapping, sim: Mapping) -> dict:
    o, r, g, near = opt["optimum"], opt["refined"], opt["grid_optimum"], opt["near_optimal"]
    return {
        "group": name,
        "body_model": opt["body_model"],
        "estimator": opt["estimator"],
        "com_height_m": opt["com_height_m"],
        "alpha": opt["alpha"],
        "scoring": opt["scoring"],
        "beta": o["beta"],
        "sigma_r": o["sigma_r"],
        "rmse": o["rmse"],
        "n_bins": opt["n_bins"],
        "sim_rmse": sim["rmse"],
        "sim_n_trials": sim["n_trials"],
        "sim_status": sim["status"],
        "pset": o["pset"],
        "beta_refined": r["beta"],
        "sigma_r_refined": r["sigma_r"],
        "rmse_refined": r["rmse"],
        "beta_grid": g["beta"],
        "sigma_r_grid": g["sigma_r"],
        "rmse_grid": g["rmse"],
        "at_bound": opt["at_bound"],
        "beta_near_min": near["beta"][0],
        "beta_near_max": near["beta"][1],
        "sigma_r_near_min": near["sigma_r"][0],
        "sigma_r_near_max": near["sigma_r"][1],
        **{
            f"{k}_{v}": (np.nan if d[k] is None else d[k])
            for v, d in opt.get("scorings", {}).items()
            for k in ("beta", "sigma_r", "censored")
        },
    }


def _group_curves(name: str, opt: Mapping, sim: Mapping, human_table: pd.DataFrame) -> pd.DataFrame:
    c = opt["curves"]
    f, h = np.asarray(c["f_hz"], dtype=float), np.asarray(c["human"], dtype=float)
    sd = human_table["ip_ratio_sd"].to_numpy(float) if "ip_ratio_sd" in human_table.columns else np.full(len(h), np.nan)
    nan = np.full(len(f), np.nan)
    parts = [
        pd.DataFrame({"kind": "human", "f_hz": f, "ip_ratio": h, "lo": h - sd, "hi": h + sd}),
        pd.DataFrame({"kind": "model", "f_hz": f, "ip_ratio": c["model"], "lo": nan, "hi": nan}),
        pd.DataFrame(
            {"kind": "simulation", "f_hz": sim["f"], "ip_ratio": sim["mean"], "lo": sim["lo"], "hi": sim["hi"]}
        ),
    ]
    return pd.concat(parts, ignore_index=True).assign(group=name)


def run_group_fits(
    names: Sequence[str],
    optimum_paths: Sequence,
    confirm_paths: Sequence,
    human_paths: Sequence,
    analysis: Mapping,
    figures: Mapping,
    out_csv,
    fig_outputs: Sequence,
) -> pd.DataFrame:
    """Rule ``group_fits``: one row per group (:data:`GROUP_FIT_COLUMNS`) and the Fig. 4-style figure.

    ``optimum_paths``, ``confirm_paths`` (the simulated optimum's ``summary.parquet`` for a filter group,
    ``spectral.parquet`` for a co-spectral one) and ``human_paths`` are in the order of ``names``.
    """
    rows, curves = [], []
    for name, op, cp, hp in zip(names, optimum_paths, confirm_paths, human_paths, strict=True):
        opt = read_json(op)
        sim = confirmation(read_table(cp), opt, analysis["com_height"])
        rows.append(_group_row(name, opt, sim))
        curves.append(_group_curves(name, opt, sim, read_table(hp)))
    fits = pd.DataFrame(rows, columns=GROUP_FIT_COLUMNS)
    write_table(fits, out_csv)
    save_figure(plot_group_fits(pd.concat(curves, ignore_index=True), fits, figures), fig_outputs)
    return fits


# ============================================================================ subject fits
def run_subject_fits(
    groups: Sequence[HumanGroup],
    model: ModelSettings,
    settings: GroupFitSettings,
    subject_paths: Sequence,
    optimum_paths: Sequence,
    figures: Mapping,
    out: Mapping,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Rule ``subject_fits``: the group fit applied to each subject's mean curve (one ratio grid per group,
    :func:`~dipbalance.fit.groups.subject_fits`), the two-sample tests between groups
    (:func:`~dipbalance.fit.groups.compare_groups`) and the figure -> ``out["fits"]``, ``out["tests"]``,
    ``out["figures"]``.

    ``subject_paths`` and ``optimum_paths`` (the groups' own fits, drawn as diamonds) follow ``groups``.
    """
    parts, own = [], []
    for group, sp, op in zip(groups, subject_paths, optimum_paths, strict=True):
        cm = curve_model(group, settings.alpha, model)
        trials = read_human_subjects(sp, cm.f)
        subj, curves, n = subject_curves(trials, cm.f)
        by = subject_trials(trials, cm.f)
        problem = FitProblem(cm, settings.grid, curves, settings.scoring)
        fits = subject_fits(problem, [by[int(k)] for k in subj], settings)
        parts.append(fits.assign(group=group.name, subject=subj, n_trials=n))
        own.append({"group": group.name, **{k: read_json(op)["optimum"][k] for k in ("beta", "sigma_r")}})
    fits = pd.concat(parts, ignore_index=True)[SUBJECT_FIT_COLUMNS]
    tests = compare_groups(fits) if len(groups) > 1 else pd.DataFrame(columns=TEST_COLUMNS)
    write_table(fits, out["fits"])
    write_table(tests, out["tests"])
    save_figure(plot_subject_fits(fits, tests, pd.DataFrame(own), figures), out["figures"])
    return fits, tests


# ============================================================================ estimator bias
def run_estimator_bias(
    trial_paths: Sequence,
    gains_paths: Sequence,
    analysis: Mapping,
    figures: Mapping,
    out_csv,
    fig_outputs: Sequence,
    workers: int = 1,
) -> pd.DataFrame:
    """Rule ``estimator_bias``: :func:`set_bias` of every set in ``gains_paths`` on its trials among
    ``trial_paths`` (matched by the trials' ``pset`` metadata; failed trials are left out and counted in
    ``status``) -> :data:`BIAS_COLUMNS` and the figure."""
    metas = {str(p): read_metadata(p) for p in trial_paths}
    frames = []
    for gp in gains_paths:
        g = read_json(gp)
        mine = [p for p, m in metas.items() if m.get("pset") == g["pset"]]
        ok = [p for p in mine if metas[p].get("status") == "ok"]
        if not ok:
            continue
        data = [read_trial_columns(p, ("cop", "theta_f")) for p in ok]
        df = set_bias(
            g,
            np.stack([d["cop"] for d in data]),
            np.stack([d["theta_f"] for d in data]),
            float(metas[ok[0]]["fs"]),
            analysis,
            workers,
        )
        if len(ok) < len(mine):
            df["status"] = f"{len(mine) - len(ok)} of {len(mine)} trials failed (left out)"
        frames.append(df)
    bias = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=BIAS_COLUMNS)
    write_table(bias, out_csv)
    save_figure(plot_estimator_bias(bias[bias["closed_form"] != "welch_kernel"], figures, BIAS_WINDOW), fig_outputs)
    return bias


# ============================================================================ report section
def _g(v, digits: int = 3) -> str:
    v = float(v)
    return "n/a" if not np.isfinite(v) else f"{v:.{digits}g}"


def _iqr(v) -> str:
    q = np.nanpercentile(np.asarray(v, dtype=float), [25, 50, 75])
    return f"{_g(q[1])} [{_g(q[0])}, {_g(q[2])}]"


def _group_table(fits: pd.DataFrame) -> list[str]:
    out = [
        "| group | estimator | body model | CoM height (m) | β | σr | RMSE, closed form | RMSE, simulated "
        f"(trials) | frequencies | β; σr with RMSE within {100 * AMBIGUOUS_REL:g} % of the minimum | on a grid "
        "limit |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in fits.to_dict("records"):
        sim = f"{_g(r['sim_rmse'])} ({r['sim_n_trials']})" if r["sim_status"] == "ok" else f"n/a ({r['sim_status']})"
        near = (
            f"{_g(r['beta_near_min'])}–{_g(r['beta_near_max'])}; "
            f"{_g(r['sigma_r_near_min'])}–{_g(r['sigma_r_near_max'])}"
        )
        out.append(
            f"| {r['group']} | {r['estimator']} | {r['body_model']} | {r['com_height_m']:.4f} | "
            f"{_g(r['beta'])} | {_g(r['sigma_r'])} | {r['rmse']:.4f} | {sim} | {r['n_bins']} | {near} | "
            f"{r['at_bound'] if isinstance(r['at_bound'], str) and r['at_bound'] else '–'} |"
        )
    return out


def _group_scoring_lines(fits: pd.DataFrame) -> list[str]:
    """Each group's optimum under the four scorings (grid optima; * = on a grid limit, censored)."""
    if "beta_all_bins" not in fits:
        return []
    names = ("all_bins", "from_f_min", "inverse_se2", "log_residuals")
    main = str(fits["scoring"].iloc[0]) if "scoring" in fits and len(fits) else "from_f_min"
    out = [
        "The same fits under other scorings (grid optima, β; σr; * on a grid limit: censored). "
        + SCORING_REASONS[main]
        + " "
        + SCORING_ALTERNATIVES[main],
        "",
        "| group | all bins | from fit.rmse_f_min | 1/SE² | log residuals |",
        "|---|---|---|---|---|",
    ]
    for r in fits.to_dict("records"):
        cells = [
            "n/a (no SE)"
            if not np.isfinite(r[f"beta_{v}"])
            else f"{_g(r[f'beta_{v}'])}; {_g(r[f'sigma_r_{v}'])}" + ("*" if r[f"censored_{v}"] else "")
            for v in names
        ]
        out.append(f"| {r['group']} | " + " | ".join(cells) + " |")
    return out + [""]


def _pair_text(a: Mapping, b: Mapping) -> str:
    return (
        f"{b['group']} against {a['group']}: β {_g(b['beta'])} vs {_g(a['beta'])} "
        f"(× {b['beta'] / a['beta']:.2f}), σr {_g(b['sigma_r'])} vs {_g(a['sigma_r'])} "
        f"(× {b['sigma_r'] / a['sigma_r']:.2f}), closed-form RMSE {b['rmse']:.3f} vs {a['rmse']:.3f}; "
        f"CoM height {b['com_height_m']:.3f} vs {a['com_height_m']:.3f} m ({b['body_model']} vs "
        f"{a['body_model']} body model). Ranges with RMSE within {100 * AMBIGUOUS_REL:g} % of each minimum: "
        + "; ".join(f"{p} {'overlap' if _overlap(a, b, p) else 'do not overlap'}" for p in ("beta", "sigma_r"))
        + "."
    )


def _overlap(a: Mapping, b: Mapping, p: str) -> bool:
    return max(a[f"{p}_near_min"], b[f"{p}_near_min"]) <= min(a[f"{p}_near_max"], b[f"{p}_near_max"])


def _subject_table(subjects: pd.DataFrame) -> list[str]:
    out = [
        "| group | subjects | β median [IQR] | σr median [IQR] | RMSE median [IQR] | β > 1 | other side of "
        "β = 1 within 5 % of the RMSE | at a β limit | at a σr limit |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for g, s in subjects.groupby("group", sort=False):
        ab = s["at_bound"].fillna("").astype(str)
        amb = (s["rmse_other_side"] <= (1 + AMBIGUOUS_REL) * s["rmse"]).sum()
        out.append(
            f"| {g} | {len(s)} | {_iqr(s['beta'])} | {_iqr(s['sigma_r'])} | {_iqr(s['rmse'])} | "
            f"{int((s['beta'] > 1).sum())} | {int(amb)} | {int(ab.str.contains('beta').sum())} | "
            f"{int(ab.str.contains('sigma_r').sum())} |"
        )
    out += [
        "",
        "β > 1 means ankle torque costs more than hip torque (eq. 7); the RMSE of a subject can have a "
        "minimum on each side of β = 1, and where the two are within 5 % the data do not decide the side. "
        "A σr on the lower grid limit means hip noise alone fits as well (the curve no longer changes as "
        "σr → 0).",
    ]
    return out


def _scoring_table(subjects: pd.DataFrame) -> list[str]:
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
    labels = {
        "all_bins": "RMSE, all bins",
        "from_f_min": "RMSE from fit.rmse_f_min",
        "inverse_se2": "1/SE² weights (SE across the subject's trials)",
        "log_residuals": "log residuals",
    }
    for g, d in subjects.groupby("group", sort=False):
        for v in SCORING_NAMES:
            m = mode_summary(d[f"beta_{v}"], d[f"censored_{v}"].astype(bool))
            out.append(
                f"| {g} | {labels[v]} | {m['n_above']}/{m['n']} ({100 * m['share_above']:.0f} %) | "
                f"{m['n_at_or_below']} | {m['n_censored']} | {_g(m['median_uncensored'])} |"
            )
    out.append("")
    for g, d in subjects.groupby("group", sort=False):
        undecided = int(d["share_boot_above"].between(0.025, 0.975, inclusive="neither").sum())
        straddle = int(((d["beta_profile_low"] <= 1) & (d["beta_profile_high"] > 1)).sum())
        out.append(
            f"- {g}: for {undecided} of {len(d)} subjects the bootstrap over their own trials puts β on both sides "
            f"of 1 (each side in > 2.5 % of resamples); for {straddle} the objective stays within "
            f"{100 * AMBIGUOUS_REL:g} % of its minimum on both sides of β = 1."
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
    for r in tests.to_dict("records"):
        out.append(
            f"| {r['parameter']} | {r['group_a']} (a) vs {r['group_b']} (b) | {_g(r['ratio'])} "
            f"[{_g(r['ratio_low'])}, {_g(r['ratio_high'])}] | {_g(r['auc'])} | {100 * r['mwu_power']:.0f} % | "
            f"{100 * r['share_a']:.0f} % vs {100 * r['share_b']:.0f} % | {_g(r['share_diff'])} "
            f"[{_g(r['share_diff_low'])}, {_g(r['share_diff_high'])}] | {_g(r['fisher_p'])} | "
            f"{100 * r['fisher_power']:.0f} % | {_g(r['low_mode_ratio'])} [{_g(r['low_mode_ratio_low'])}, "
            f"{_g(r['low_mode_ratio_high'])}] |"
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
        out.append(
            f"| {r['parameter']} | {r['group_a']} (a) vs {r['group_b']} (b) | {_g(r['shapiro_p_a'])}, "
            f"{_g(r['shapiro_p_b'])} | {_g(r['levene_p'])} | {r['welch_t']:.2f} ({r['welch_df']:.1f}), "
            f"{_g(r['welch_p'])} | {r['gmean_ratio']:.2f} [{r['gmean_ratio_ci95_low']:.2f}, "
            f"{r['gmean_ratio_ci95_high']:.2f}] | {r['mwu_u']:.0f}, {_g(r['mwu_p'])} | {r['test']} |"
        )
    out.append("")
    for r in tests.to_dict("records"):
        out.append(
            f"- {r['parameter']}: {r['reason']}. Result: {r['test']} statistic {_g(r['statistic'], 4)}, "
            f"p = {_g(r['p_value'])} (medians {_g(r['median_a'])} vs {_g(r['median_b'])})."
        )
    return out + _effect_lines(tests)


def _window_freqs(low: pd.DataFrame) -> str:
    """The frequencies of each estimator kind in the window, e.g. ``filter: 0.5-0.9 Hz (3)``."""
    parts = {}
    for r in low.to_dict("records"):
        kind = str(r["estimator"]).split("_")[0]
        parts.setdefault(kind, f"{kind}: {r['f_min_hz']:.3g}–{r['f_max_hz']:.3g} Hz ({r['n_freqs']})")
    return "; ".join(parts.values())


def _bias_lines(bias: pd.DataFrame, window=BIAS_WINDOW, label: str = BIAS_WINDOW_LABEL) -> list[str]:
    kernel = bias[bias["closed_form"] == "welch_kernel"]
    bias = bias[bias["closed_form"] != "welch_kernel"]
    return _bias_table(bias, window, label) + _kernel_lines(kernel, window, label)


def _kernel_lines(kernel: pd.DataFrame, window, label: str) -> list[str]:
    """The co-spectral bias against the closed form weighted by the Welch window's kernel."""
    if not len(kernel):
        return []
    low = window_summary(kernel, *window)
    return [""] + [
        f"- {r['pset']}, {ESTIMATOR_LABELS.get(r['estimator'], r['estimator'])} against the closed form weighted "
        f"by the Hann window's spectral kernel at the Welch settings (its leakage): mean relative bias at {label} "
        f"{100 * r['mean_rel_bias']:+.1f} % (mean abs. {100 * r['mean_abs_rel_bias']:.1f} %, max |bias|/SE "
        f"{r['max_abs_z']:.1f})."
        for r in low.to_dict("records")
    ]


def _bias_table(bias: pd.DataFrame, window, label: str) -> list[str]:
    low = window_summary(bias, *window)
    high = window_summary(bias, window[1], np.inf).set_index(["pset", "estimator"])["max_abs_z"]
    out = [
        f"Mean of {int(bias['n_trials'].max())} simulated trials against the estimator's closed form "
        "(filter: band-weighted, App. 4; co-spectral: pointwise at the bins), at the paper's best-fit set of "
        f"each body model. Columns 3-5 over {label} ({_window_freqs(low)}); table "
        "`results/tables/estimator_bias.csv`, figure `fig_estimator_bias`.",
        "",
        "| set | estimator | mean relative bias | mean abs. relative bias | max abs. bias / SE | "
        "max abs. bias / SE above 1 Hz |",
        "|---|---|---|---|---|---|",
    ]
    for r in low.to_dict("records"):
        out.append(
            f"| {r['pset']} | {ESTIMATOR_LABELS.get(r['estimator'], r['estimator'])} | "
            f"{100 * r['mean_rel_bias']:+.1f} % | {100 * r['mean_abs_rel_bias']:.1f} % | {r['max_abs_z']:.1f} | "
            f"{high.get((r['pset'], r['estimator']), np.nan):.1f} |"
        )
    out.append("")
    for pset, d in low.groupby("pset", sort=False):
        m = d.set_index("estimator")["mean_abs_rel_bias"]
        if {"filter_hamming", "spectral"} <= set(m.index):
            fh, sp = m["filter_hamming"], m["spectral"]
            closer, far = ("co-spectral", "filter (Hamming)") if sp < fh else ("filter (Hamming)", "co-spectral")
            best, lo, hi = m.idxmin(), min(fh, sp), max(fh, sp)
            out.append(
                f"- {pset}: at {label} the {closer} estimator is closer to its closed "
                f"form: mean absolute relative bias {100 * lo:.1f} % against {100 * hi:.1f} % for the {far} "
                f"one ({100 * (hi - lo):.1f} percentage points, × {hi / lo:.1f}); closest of all: "
                f"{ESTIMATOR_LABELS.get(best, best)} ({100 * m[best]:.1f} %)."
            )
    return out


def _scored_text(fits: pd.DataFrame) -> str:
    if "scoring" not in fits or not len(fits) or fits["scoring"].iloc[0] == "all_bins":
        return "all frequencies of the curve"
    return "the frequencies from `fit.rmse_f_min` (config `fit.scoring`; other scorings below)"


def groups_markdown(
    group_fits: pd.DataFrame,
    subjects: pd.DataFrame | None = None,
    tests: pd.DataFrame | None = None,
    bias: pd.DataFrame | None = None,
    grid: Mapping | None = None,
) -> str:
    """The report section "Younger and older adults" (group fits, per-subject fits and tests) and the
    estimator-bias paragraph, as markdown: first line ``# Younger and older adults`` (the title of a
    section of the reproduction report), subsections ``###``. ``grid``: ``{beta: [...], sigma_r: [...]}``."""
    alpha = _g(group_fits["alpha"].iloc[0]) if len(group_fits) else "n/a"
    span = (
        ""
        if not grid
        else (
            f" (β {_g(min(grid['beta']))}–{_g(max(grid['beta']))}, {len(grid['beta'])} values; "
            f"σr {_g(min(grid['sigma_r']))}–{_g(max(grid['sigma_r']))}, {len(grid['sigma_r'])} "
            "values)"
        )
    )
    refined = " refined off the grid" if (grid or {}).get("refine", True) else ""
    lines = [
        "# Younger and older adults",
        "",
        "Each human group fitted on its own, beyond the paper: the closed form of the estimator that made the "
        "group's curve (filter: band-weighted at the band centres; co-spectral: at the bins, weighted by the Hann "
        "window's spectral kernel at the Welch settings, i.e. with the window's leakage) for the "
        f"group's own body model at α = {alpha}, IP divided by the CoM height the source divided by, RMSE over "
        f"{_scored_text(group_fits)}, on a (β, σr) grid{span}{refined}. The optimum, rounded "
        "to 3 significant digits, was simulated and analysed with the same estimator (figure `fig_groups`, "
        "table `results/tables/group_fits.csv`).",
        "",
    ]
    lines += _group_table(group_fits) + [""] + _group_scoring_lines(group_fits)
    rows = group_fits.to_dict("records")
    lines += [
        f"- {_pair_text(a, b)}" for i, a in enumerate(rows) for b in rows[i + 1 :] if a["estimator"] == b["estimator"]
    ] + [""]
    if subjects is not None and len(subjects):
        lines += [
            "### Per subject",
            "",
            "The same fit for each subject's mean curve (mean over the subject's trials; a frequency without "
            "any value is left out), one ratio grid per group (figure `fig_subjects`, tables "
            "`results/tables/subject_fits.csv`, `results/tables/subject_tests.csv`). A value on a grid limit "
            "means the optimum lies at or beyond it.",
            "",
        ]
        lines += _subject_table(subjects) + [""] + _scoring_table(subjects) + [""]
        if tests is not None and len(tests):
            lines += _test_lines(tests) + [""]
    if bias is not None and len(bias):
        lines += ["### Estimator bias at the best-fit sets", ""] + _bias_lines(bias) + [""]
    return "\n".join(lines)


def write_groups_report(group_fits_path, optimum_path, out, subjects_path=None, tests_path=None, bias_path=None) -> str:
    """Rule ``groups_report``: :func:`groups_markdown` of the tables -> ``results/report/groups.md``
    (``optimum_path``: any group's ``optimum.json``, for the grid)."""
    opt = read_json(optimum_path)
    text = groups_markdown(
        read_table(group_fits_path),
        None if subjects_path is None else read_table(subjects_path),
        None if tests_path is None else read_table(tests_path),
        None if bias_path is None else read_table(bias_path),
        opt.get("grid"),
    )
    with atomic_path(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return text
