"""Rules ``fit_grid`` and ``sensitivity``: the closed-form fit of (beta, sigma_r) to the human curve."""

from __future__ import annotations

import time
from collections.abc import Mapping

from ..core.closed_form import band_weights
from ..core.ip import IPSettings
from ..core.model import body_from_config
from ..fit.grid import (
    OPTIMUM_KEYS,
    Evaluator,
    grid_table,
    grid_values,
    optimum_paper_procedure,
    optimum_rmse,
    refine_paper_procedure,
    refine_rmse,
)
from ..fit.scoring import objective_floor
from ..fit.sensitivity import sensitivity
from ..io import read_human_curve, write_json, write_table

__all__ = ["run_fit_grid", "run_sensitivity"]


def _setup(body_spec, body_name, analysis, human_path):
    body = body_from_config(body_name, body_spec)
    ips = IPSettings.from_config(analysis)
    return body, ips, read_human_curve(human_path, ips.centers())


def _paper_point(best_fit: Mapping) -> tuple[float, float]:
    return float(best_fit["beta"]), float(best_fit["sigma_r"])


def run_fit_grid(
    body_spec: Mapping,
    body_name: str,
    fit_cfg: Mapping,
    analysis: Mapping,
    comparison: Mapping,
    fs: float,
    human_path,
    out_grid,
    out_optimum,
    Q=None,
    *,
    paper_best_fit: Mapping,
) -> dict:
    """Workflow stage: grid fit of one body model -> parquet grid and JSON optima.

    ``fit_cfg`` (config ``fit``): ``alpha``, ``beta`` and ``sigma_r`` (lists or
    ``{min, max, n, include}``, see :func:`grid_values`), ``scoring`` and ``rmse_f_min`` (the RMSE scores the
    bands from ``rmse_f_min`` Hz, or all of them: :func:`dipbalance.fit.scoring.objective_floor`), ``beta_ref`` (the
    paper's step-1 beta) and ``refine``; ``paper_best_fit`` (config ``figures.best_fit``):
    ``beta``, ``sigma_r`` of the paper's set.

    The JSON holds ``paper_procedure``, ``paper_procedure_iterated`` and
    ``rmse`` (grid optima),
    ``paper_procedure_refined`` and ``rmse_refined`` (off the grid, if
    ``refine``), ``paper_best_fit`` (metrics at the paper's set) and
    ``curves`` (band centres, human curve and the IP/CoM curve of each of
    them), all as plain floats.
    """
    t0 = time.perf_counter()
    body, ips, human = _setup(body_spec, body_name, analysis, human_path)
    alpha = float(fit_cfg["alpha"])
    betas, sigmas = grid_values(fit_cfg["beta"]), grid_values(fit_cfg["sigma_r"])
    rmse_f_min = objective_floor(fit_cfg["scoring"], float(fit_cfg["rmse_f_min"]))
    beta_ref = float(fit_cfg["beta_ref"])
    w = band_weights(fs, ips)
    ev = Evaluator(body, alpha, fs, ips, human, comparison, Q, rmse_f_min, w)
    grid = grid_table(ev, betas, sigmas)
    out = {
        "body_model": body_name,
        "alpha": alpha,
        "rmse_f_min": rmse_f_min,
        "scoring": str(fit_cfg["scoring"]),
        "beta_ref": beta_ref,
        "grid": {"beta": [float(v) for v in betas], "sigma_r": [float(v) for v in sigmas]},
        "paper_procedure": optimum_paper_procedure(grid, beta_ref),
        "paper_procedure_iterated": optimum_paper_procedure(grid, beta_ref, iterate=True),
        "rmse": optimum_rmse(grid),
    }
    if fit_cfg["refine"]:
        bb, sb = (float(betas.min()), float(betas.max())), (float(sigmas.min()), float(sigmas.max()))
        out["paper_procedure_refined"] = refine_paper_procedure(
            body, alpha, fs, ips, human, comparison, bb, sb, beta_ref, Q, rmse_f_min, scan_betas=betas, _ev=ev
        )
        out["rmse_refined"] = refine_rmse(
            body, alpha, fs, ips, human, comparison, out["rmse"], betas, sb, Q, rmse_f_min, _ev=ev
        )
    pb, ps = _paper_point(paper_best_fit)
    out["paper_best_fit"] = {
        "body_model": body_name,
        "alpha": alpha,
        "beta": pb,
        "sigma_r": ps,
        **ev.metrics(pb, ps),
        "procedure": "paper_best_fit",
    }
    curves = {"f_center_hz": [float(v) for v in w.centers], "human": [float(v) for v in human]}
    for key in OPTIMUM_KEYS:
        if key in out:
            curves[key] = [float(v) for v in ev.ratio(out[key]["beta"], [out[key]["sigma_r"]])[0]]
    out["curves"] = curves
    out["seconds"] = time.perf_counter() - t0
    write_table(grid, out_grid, metadata={k: out[k] for k in ("body_model", "alpha", "rmse_f_min", "beta_ref")})
    write_json(out_optimum, out)
    return out


def run_sensitivity(
    body_spec: Mapping,
    body_name: str,
    fit_cfg: Mapping,
    analysis: Mapping,
    comparison: Mapping,
    fs: float,
    human_path,
    out,
    Q=None,
    *,
    paper_best_fit: Mapping,
):
    """Workflow stage: :func:`sensitivity` of one body model at the paper's best fit -> parquet.

    ``fit_cfg``: ``alpha``, ``sensitivity_rel``, ``refit_beta`` and ``refit_sigma_r`` (the coarse
    refit grid), ``refine``, ``beta_ref``, ``scoring``, ``rmse_f_min``; ``paper_best_fit`` as for
    :func:`run_fit_grid`.
    """
    body, ips, human = _setup(body_spec, body_name, analysis, human_path)
    alpha = float(fit_cfg["alpha"])
    pb, ps = _paper_point(paper_best_fit)
    rb = fit_cfg["refit_beta"]
    rs = fit_cfg["refit_sigma_r"]
    df = sensitivity(
        body,
        alpha,
        pb,
        ps,
        fs,
        ips,
        human,
        comparison,
        float(fit_cfg["sensitivity_rel"]),
        Q,
        grid_values(rb),
        grid_values(rs),
        bool(fit_cfg["refine"]),
        float(fit_cfg["beta_ref"]),
        objective_floor(fit_cfg["scoring"], float(fit_cfg["rmse_f_min"])),
    )
    meta = {
        "body_model": body_name,
        "body": body.as_dict(),
        "seconds": float(df.attrs.pop("seconds", "nan")),
        "cpu_seconds": float(df.attrs.pop("cpu_seconds", "nan")),
    }
    write_table(df, out, metadata=meta)
    return df
