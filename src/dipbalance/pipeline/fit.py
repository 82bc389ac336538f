"""Rules ``fit_grid`` and ``sensitivity``: the closed-form fit of (beta, sigma_r) to the human curve."""

from __future__ import annotations

import time
from collections.abc import Mapping

from ..core.model import BodyParams
from ..fit.grid import GridFitSettings, body_problem, fit_body_model
from ..fit.model import ModelSettings
from ..fit.sensitivity import SensitivitySettings, sensitivity
from ..io import read_human_curve, write_json, write_table

__all__ = ["run_fit_grid", "run_sensitivity"]


def run_fit_grid(
    body: BodyParams,
    model: ModelSettings,
    settings: GridFitSettings,
    comparison: Mapping,
    paper_best_fit: Mapping,
    human_path,
    out_grid,
    out_optimum,
) -> dict:
    """Workflow stage: grid fit of one body model -> parquet grid and JSON optima.

    ``settings`` (:meth:`GridFitSettings.from_config` of config ``fit``), ``model``
    (:meth:`ModelSettings.from_config` of ``simulation``, ``analysis``, ``controller``), ``comparison`` (the
    config section), ``paper_best_fit`` (config ``figures.best_fit``: ``beta``, ``sigma_r`` of the paper's
    set). The JSON is :func:`~dipbalance.fit.grid.fit_body_model`'s with ``seconds``.
    """
    t0 = time.perf_counter()
    human = read_human_curve(human_path, model.bands.centers())
    table, out = fit_body_model(body_problem(body, model, settings, human), comparison, settings, paper_best_fit)
    out["seconds"] = time.perf_counter() - t0
    write_table(table, out_grid, metadata={k: out[k] for k in ("body_model", "alpha", "rmse_f_min", "beta_ref")})
    write_json(out_optimum, out)
    return out


def run_sensitivity(
    body: BodyParams, model: ModelSettings, settings: SensitivitySettings, comparison: Mapping, human_path, out
):
    """Workflow stage: :func:`~dipbalance.fit.sensitivity.sensitivity` of one body model at the paper's best
    fit -> parquet (``settings``: :meth:`SensitivitySettings.from_config` of config ``fit`` and
    ``figures.best_fit``), with the wall and CPU time in its metadata."""
    t0, c0 = time.perf_counter(), time.process_time()
    df = sensitivity(body, model, read_human_curve(human_path, model.bands.centers()), comparison, settings)
    meta = {
        "body_model": body.name,
        "body": body.as_dict(),
        "seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - c0,
    }
    write_table(df, out, metadata=meta)
    return df
