"""Rule ``reproduction``: read the study's artifacts, check the paper's claims, write the report.

Writes ``results/report/reproduction.md`` and ``results/tables/claims.csv``
(one row per claim, quantity and body model); with replicate runs, also their
comparison with the bootstrap (a report section and, if asked, a table). The
claims are evaluated by :mod:`dipbalance.claims`, the text is written by
:mod:`dipbalance.report`; this module reads and writes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..claims import (
    CSV_COLUMNS,
    REPLICATE_COLUMNS,
    Context,
    Settings,
    SinglePendulum,
    Study,
    TrialSet,
    compare_replicates,
    evaluate,
    with_seed_agreement,
)
from ..claims.evidence import band_weighted_by_set, bounds_by_body, trial_curves
from ..core.bands import band_centers
from ..core.errors import ArtifactError
from ..core.stats import compare_curve
from ..io import atomic_path, read_human_curve, read_json, read_metadata, read_table, write_table
from ..report.fit import fit_section, sensitivity_section
from ..report.reproduction import render_markdown
from ..report.sections import section_from_markdown
from .job import Job, Named

__all__ = ["LISTED_INPUTS", "reproduction_report", "read_trial_set", "load_study"]

BODY_ORDER = ("table1", "authors_code")  # the body models of the paper's claims (Table 1, the authors' code)


def _centers(analysis: Mapping) -> np.ndarray:
    return band_centers(analysis["f_min"], analysis["f_max"], analysis["f_step"])


def read_trial_set(path, centers, closed_form=None, com_z_range=None, com_height=float("nan")) -> TrialSet | None:
    """One set's ``bands.parquet`` as trials x bands (None for a failed set, which has no rows)."""
    df = read_table(path)
    if df.empty:
        return None
    try:
        wide = df.pivot(index="trial", columns="f_center_hz", values="ip_ratio").sort_index()
    except (KeyError, ValueError) as e:
        raise ArtifactError(f"artifact {path}: not one ip_ratio per trial and band ({e})") from None
    cols = np.round(wide.columns.to_numpy(dtype=float), 9)
    if cols.size != len(centers) or np.any(np.abs(cols - centers) > 1e-6):
        raise ArtifactError(f"artifact {path}: bands {cols.tolist()} are not the analysis bands; rerun rule ip")
    first = df.iloc[0]
    return TrialSet(
        str(first["pset"]),
        str(first["body_model"]),
        float(first["alpha"]),
        float(first["beta"]),
        float(first["sigma_r"]),
        wide.to_numpy(dtype=float),
        closed_form,
        com_z_range,
        com_height,
    )


def _single(path) -> SinglePendulum | None:
    return SinglePendulum.from_table(read_table(path), read_metadata(path))


def load_study(summary, curves, appendix1, human, bands: Sequence, analysis: Mapping) -> tuple[Study, pd.DataFrame]:
    """The :class:`~dipbalance.claims.Study` of the workflow's artifacts, and the summary table.

    Raises :class:`ArtifactError` if a set's per-trial bands do not give the mean curve of the summary
    (stale artifacts).
    """
    centers = _centers(analysis)
    summ = read_table(summary)
    cv = read_table(curves)
    cf = band_weighted_by_set(cv)
    ok = summ[summ["status"] == "ok"]
    com = {pid: (float(g["com_z_min"].min()), float(g["com_z_max"].max())) for pid, g in ok.groupby("pset")}
    means = {pid: g.sort_values("f_center_hz")["ip_ratio_mean"].to_numpy(dtype=float) for pid, g in ok.groupby("pset")}
    sets = []
    for p in bands:
        s = read_trial_set(p, centers)
        if s is None or s.pset not in com:
            continue
        c, h = cf.get(s.pset, (None, float("nan")))
        s = TrialSet(s.pset, s.body_model, s.alpha, s.beta, s.sigma_r, s.ratio, c, com[s.pset], h)
        m = trial_curves(s.ratio[None], analysis["outlier_sd"])[0][0]
        if not np.allclose(m, means[s.pset], rtol=0, atol=1e-9, equal_nan=True):
            raise ArtifactError(
                f"artifact {p}: its trials do not give the mean curve of {summary} for {s.pset}; "
                "the two are from different runs - rerun the workflow"
            )
        sets.append(s)
    study = Study(
        centers,
        read_human_curve(human, centers),
        tuple(sets),
        bounds_by_body(cv),
        _single(appendix1),
        analysis["outlier_sd"],
    )
    return study, summ


def _confirm_rows(optima, confirm, confirm_keys, comparison_table, human, centers, comparison_cfg):
    fits = {}
    for p in optima:
        d = read_json(p)
        fits[d["body_model"]] = d
    summaries = {}
    for p in confirm:
        s = read_table(p)
        if len(s):
            summaries[s["pset"].iloc[0]] = s
    rows: dict = {}
    for m, fit in fits.items():
        for crit in confirm_keys:
            s = summaries.get(fit.get(crit, {}).get("pset"))
            if s is not None and (s["status"] == "ok").all():
                curve = s.sort_values("f_center_hz")["ip_ratio_mean"].to_numpy()
                rows.setdefault(m, {})[crit] = compare_curve(curve, human, centers, comparison_cfg)
        pb = fit.get("paper_best_fit")
        if pb:
            t = comparison_table
            hit = t[
                (t["body_model"] == m)
                & np.isclose(t["alpha"], pb["alpha"])
                & np.isclose(t["beta"], pb["beta"])
                & np.isclose(t["sigma_r"], pb["sigma_r"])
            ]
            if len(hit) and hit["status"].iloc[0] == "ok":
                rows.setdefault(m, {})["paper_best_fit"] = hit.iloc[0].to_dict()
    return fits, rows


#: The inputs of rule ``reproduction`` that are lists of paths, each empty when left out.
LISTED_INPUTS = ("bands", "optima", "sensitivity", "confirm", "replicates", "sections")


def _replicate_runs(inputs: Mapping, study: Study, seeds: Sequence[int]) -> dict | None:
    """``{run: trial sets}`` of the main run and each replicate base seed, or None without replicates."""
    if not inputs.replicates:
        return None
    n = len(inputs.bands)
    if len(inputs.replicates) != n * len(seeds):
        raise ValueError(f"{len(inputs.replicates)} replicate bands files for {len(seeds)} seeds x {n} sets")
    runs = {"main": study.sets}
    for k, seed in enumerate(seeds):
        paths = inputs.replicates[k * n : (k + 1) * n]
        runs[f"base_seed {seed}"] = [s for s in (read_trial_set(p, study.centers) for p in paths) if s]
    return runs


def _beyond_sections(inputs: Mapping, study: Study, ctx: Context, confirm_keys, comparison_cfg) -> list:
    """The report's sections beyond the paper: the fit, the sensitivity, and those other stages wrote."""
    out = []
    fits, confirm_rows = _confirm_rows(
        inputs.optima,
        inputs.confirm,
        confirm_keys,
        read_table(inputs.comparison),
        study.human,
        study.centers,
        comparison_cfg,
    )
    if fits:
        out.append(fit_section(fits, confirm_rows, ctx))
    sens = {}
    for p in inputs.sensitivity:
        df = read_table(p)
        sens[df["body_model"].iloc[0] if len(df) else str(p)] = df
    if sens:
        out.append(sensitivity_section(sens, ctx.best_fit))
    return out + [section_from_markdown(Path(p).stem, Path(p).read_text(encoding="utf-8")) for p in inputs.sections]


def reproduction_report(job: Job) -> list:
    """Rule ``reproduction``: evaluate every claim (:func:`dipbalance.claims.evaluate`) and write the report
    (:func:`dipbalance.report.reproduction.render_markdown`) to ``output.md`` and ``claims.csv`` to
    ``output.claims``.

    Inputs (paths): ``comparison`` (``human_comparison.csv``), ``summary`` (``ip_summary.parquet``), ``curves``
    (``closed_form/ip_curves.parquet``), ``appendix1``, ``human`` (the human curve CSV), and the lists
    (:data:`LISTED_INPUTS`, each may be left out) ``bands`` (every set's ``ip/{set}/bands.parquet``), ``optima``
    / ``sensitivity`` (the fit's ``optimum.json`` and ``sensitivity.parquet`` per body model), ``confirm``
    (summaries of the simulated fit optima), ``replicates`` (the ``bands.parquet`` of true replicate runs: for
    each of ``report.replicate_seeds`` in order, every set's in the order of ``bands``) and ``sections`` (the
    sections other stages wrote, ``results/report/<name>.md``, :mod:`dipbalance.report.sections`).
    Params: the config's ``analysis``, ``comparison``, ``figures`` (its ``best_fit``), ``fit`` (its ``confirm``),
    ``report`` (the normalised section: every key of :class:`~dipbalance.claims.Settings`, defaults filled by the
    config schema) and, if given, ``models``: body models to report (default: ``table1`` and ``authors_code``,
    those that were run). True replicate runs add a report section and the replicates table
    (``output.replicates``, if given: written with no rows when there are none). Returns the claim rows.
    """
    inputs, outputs, p = Named({**{k: [] for k in LISTED_INPUTS}, **job.input}), job.output, job.params
    settings = Settings.from_mapping(p.report)
    study, _ = load_study(inputs.summary, inputs.curves, inputs.appendix1, inputs.human, inputs.bands, p.analysis)
    present = list(dict.fromkeys(s.body_model for s in study.sets))
    models = p.get("models")
    if models is None:  # the paper's body models; any other only when neither was run
        models = [m for m in BODY_ORDER if m in present] or present
    ctx = Context.from_config(p.comparison, p.figures["best_fit"])
    rows = evaluate(study, ctx, settings, models)
    reps = None
    runs = _replicate_runs(inputs, study, settings.replicate_seeds)
    if runs is not None:
        reps = compare_replicates(study, runs, rows, ctx, settings, models)
        rows = with_seed_agreement(rows, reps, settings.stability)
    if outputs.get("replicates") is not None:  # written (empty) also without replicates: the rule's output exists
        write_table(pd.DataFrame([r.csv() for r in reps or ()], columns=list(REPLICATE_COLUMNS)), outputs.replicates)
    beyond = _beyond_sections(inputs, study, ctx, p.fit["confirm"], p.comparison)
    text = render_markdown(rows, ctx, settings, models, extra_sections=beyond, replicates=reps)
    write_table(pd.DataFrame([r.csv() for r in rows], columns=list(CSV_COLUMNS)), outputs.claims)
    with atomic_path(outputs.md) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return rows
