"""Rules of ``workflow/rules/groups.smk``: the fit of (beta, sigma_r) per human group and per subject,
its simulated confirmation, the bias of the IP estimators at the paper's best-fit sets, and the
report section "Younger and older adults".

- :func:`run_group_fit` (rule ``group_fit``): one group's grid and optimum;
- :func:`run_group_fits` (rule ``group_fits``): every group's optimum against the simulation of its
  set -> ``results/tables/group_fits.csv`` and the Fig. 4-style figure;
- :func:`run_subject_fits` (rule ``subject_fits``): every subject's fit, the two-sample tests and the
  distribution figure;
- :func:`run_estimator_bias` (rule ``estimator_bias``): filter (Hamming, Hann) and co-spectral
  estimates of simulated trials against their closed forms;
- :func:`write_groups_report` (rule ``groups_report``): the section's text,
  :func:`dipbalance.report.groups.groups_markdown`, of the tables.

The science is in :mod:`dipbalance.fit.groups`; the figures in :mod:`dipbalance.plots.groups`; the text in
:mod:`dipbalance.report.groups`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import numpy as np
import pandas as pd

from ..fit.bias import BIAS_COLUMNS, set_bias
from ..fit.engine import FitProblem
from ..fit.groups import (
    AMBIGUOUS_REL,
    GROUP_FIT_COLUMNS,
    SUBJECT_FIT_COLUMNS,
    TEST_COLUMNS,
    GroupFitSettings,
    HumanGroup,
    compare_groups,
    confirmation,
    curve_model,
    group_fit,
    group_fit_curves,
    group_fit_row,
    subject_curves,
    subject_fits,
    subject_trials,
)
from ..fit.model import ModelSettings
from ..io import (
    atomic_path,
    read_human_curve,
    read_human_subjects,
    read_json,
    read_table,
    read_trial_columns,
    read_trial_metadata,
    write_json,
    write_table,
)
from ..plots.groups import plot_estimator_bias, plot_group_fits, plot_subject_fits
from ..plots.style import save_figure
from ..report.groups import groups_markdown
from .job import Job

__all__ = [
    "BIAS_COLUMNS",
    "BIAS_WINDOW",
    "run_group_fit",
    "run_group_fits",
    "run_subject_fits",
    "run_estimator_bias",
    "write_groups_report",
]

#: Frequencies (Hz) of "0.5-1 Hz" in the bias summary: the band centres 0.5, 0.7, 0.9 and the spectral
#: bins 0.488 ... 0.977 Hz.
BIAS_WINDOW = (0.45, 1.0)


# ============================================================================ group fit
def _fit_settings(p: Mapping) -> tuple[ModelSettings, GroupFitSettings]:
    """The curve model's settings (``simulation``, ``analysis``, ``controller``) and the group fit's (``fit``)
    of a job's params."""
    return ModelSettings.from_config(p.simulation, p.analysis, p.controller), GroupFitSettings.from_config(p.fit)


def run_group_fit(job: Job) -> dict:
    """Rule ``group_fit``: closed-form fit of the human group ``wildcards.group`` (its spec ``params.group``, its
    body ``params.body_spec``) to its curve ``input.human`` (:func:`~dipbalance.fit.groups.group_fit`).

    The RMSE is over the frequencies of config ``fit.scoring`` (:func:`~dipbalance.fit.scoring.objective`:
    from ``fit.rmse_f_min`` or all of them, as the body-model fit of rule fit_grid); the model is the group's
    estimator's closed form for its body model, divided by the group's ``com_height`` (default the body's upright
    CoM height); the 1/SE^2 scoring takes the file's ``ip_ratio_sd`` where it has one.
    Writes ``output.grid`` (one row per (beta, sigma_r): ``rmse``, ``pset``) and ``output.optimum``, a JSON with
    ``grid_optimum``, ``refined`` (off the grid if ``fit.refine``), ``optimum`` (the refined one rounded to 3
    significant digits, with its ``pset`` id: the set the workflow simulates), ``at_bound`` and ``curves``
    (frequencies, human, model at ``optimum``).
    """
    t0 = time.perf_counter()
    group = HumanGroup.from_config(job.wildcards.group, job.params.group, job.params.body_spec)
    (model, settings), human_path = _fit_settings(job.params), job.input.human
    cm = curve_model(group, settings.alpha, model)
    human = read_human_curve(human_path, cm.f)
    table = read_table(human_path)
    sd = table["ip_ratio_sd"].to_numpy(float) if "ip_ratio_sd" in table.columns else None
    grid, out = group_fit(group, FitProblem(cm, settings.grid, human[None], settings.scoring), settings, sd)
    out["seconds"] = time.perf_counter() - t0
    write_table(grid, job.output.grid, metadata={"group": group.name, "body_model": out["body_model"]})
    write_json(job.output.optimum, out)
    return out


# ============================================================================ confirmation
def run_group_fits(job: Job) -> pd.DataFrame:
    """Rule ``group_fits``: one row per group (:data:`GROUP_FIT_COLUMNS`, ``output.table``) and the Fig. 4-style
    figure (``output.figures``, in the style of ``params.figures``).

    ``input.optimum``, ``input.confirm`` (the simulated optimum's ``summary.parquet`` for a filter group,
    ``spectral.parquet`` for a co-spectral one) and ``input.human`` are in the order of ``params.names``;
    ``params.analysis.com_height``: the height the simulated ratios are of.
    """
    rows, curves = [], []
    i, height = job.input, job.params.analysis["com_height"]
    for name, op, cp, hp in zip(job.params.names, i.optimum, i.confirm, i.human, strict=True):
        opt = read_json(op)
        sim = confirmation(read_table(cp), opt, height)
        rows.append(group_fit_row(name, opt, sim))
        curves.append(group_fit_curves(name, opt, sim, read_table(hp)))
    fits = pd.DataFrame(rows, columns=GROUP_FIT_COLUMNS)
    write_table(fits, job.output.table)
    save_figure(plot_group_fits(pd.concat(curves, ignore_index=True), fits, job.params.figures), job.output.figures)
    return fits


# ============================================================================ subject fits
def run_subject_fits(job: Job) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Rule ``subject_fits``: the group fit applied to each subject's mean curve (one ratio grid per group,
    :func:`~dipbalance.fit.groups.subject_fits`), the two-sample tests between groups
    (:func:`~dipbalance.fit.groups.compare_groups`) and the figure -> ``output.fits``, ``output.tests``,
    ``output.figures``.

    The groups ``params.names`` (each's spec in ``params.groups``, its body model's values in
    ``params.body_specs``); ``input.subjects`` and ``input.optimum`` (the groups' own fits, drawn as diamonds)
    follow them.
    """
    p, out = job.params, job.output
    groups = [HumanGroup.from_config(n, p.groups[n], p.body_specs[p.groups[n]["body_model"]]) for n in p.names]
    (model, settings), parts, own = _fit_settings(p), [], []
    for group, sp, op in zip(groups, job.input.subjects, job.input.optimum, strict=True):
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
    save_figure(plot_subject_fits(fits, tests, pd.DataFrame(own), p.figures), out["figures"])
    return fits, tests


# ============================================================================ estimator bias
def run_estimator_bias(job: Job) -> pd.DataFrame:
    """Rule ``estimator_bias``: :func:`set_bias` (``params.analysis``, ``threads`` workers) of every set in
    ``input.gains`` on its trials (``input.trials``: the trials 0, 1, ... of each set in turn, as many for every
    set, simulated under the ``base_seed`` of ``params.simulation``; another set's, trial's or seed's file is
    refused, :func:`~dipbalance.io.read_trial_metadata`; failed trials are left out and counted in ``status``)
    -> :data:`BIAS_COLUMNS` (``output.table``) and the figure (``output.figures``)."""
    trial_paths, gains_paths, base_seed = job.input.trials, job.input.gains, job.params.simulation["base_seed"]
    n, rest = divmod(len(trial_paths), max(len(gains_paths), 1))
    if rest:
        raise ValueError(f"{len(trial_paths)} trial files for {len(gains_paths)} sets: as many for every set expected")
    frames = []
    for i, gp in enumerate(gains_paths):
        g = read_json(gp)
        mine = list(trial_paths[i * n : (i + 1) * n])
        metas = dict(zip(mine, read_trial_metadata(mine, g["pset"], base_seed)))
        ok = [p for p in mine if metas[p].get("status") == "ok"]
        if not ok:
            continue
        data = [read_trial_columns(p, ("cop", "theta_f")) for p in ok]
        df = set_bias(
            g,
            np.stack([d["cop"] for d in data]),
            np.stack([d["theta_f"] for d in data]),
            float(metas[ok[0]]["fs"]),
            job.params.analysis,
            job.threads,
        )
        if len(ok) < len(mine):
            df["status"] = f"{len(mine) - len(ok)} of {len(mine)} trials failed (left out)"
        frames.append(df)
    bias = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=BIAS_COLUMNS)
    write_table(bias, job.output.table)
    fig = plot_estimator_bias(bias[bias["closed_form"] != "welch_kernel"], job.params.figures, BIAS_WINDOW)
    save_figure(fig, job.output.figures)
    return bias


# ============================================================================ report section
def write_groups_report(job: Job) -> str:
    """Rule ``groups_report``: :func:`dipbalance.report.groups.groups_markdown` of the tables (``input.fits``,
    ``input.bias``, and ``input.subjects``, ``input.tests`` when there are subject fits) -> ``output.md``
    (``results/report/groups.md``; ``input.optimum``: one group's ``optimum.json``, for the grid)."""
    i = job.input

    def table(name):
        return None if i.get(name) is None else read_table(i[name])

    text = groups_markdown(
        read_table(i.fits),
        table("subjects"),
        table("tests"),
        table("bias"),
        read_json(i.optimum[0]).get("grid"),
        near=AMBIGUOUS_REL,
        bias_window=BIAS_WINDOW,
    )
    with atomic_path(job.output.md) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return text
