"""Rules ``fit_grid`` and ``sensitivity``: the closed-form fit of (beta, sigma_r) to the human curve."""

from __future__ import annotations

import time

from ..core.model import BodyParams, body_from_config
from ..fit.grid import GridFitSettings, body_problem, fit_body_model
from ..fit.model import ModelSettings
from ..fit.sensitivity import SensitivitySettings, sensitivity
from ..io import read_human_curve, write_json, write_table
from .job import Job

__all__ = ["run_fit_grid", "run_sensitivity"]


def _body_model(job: Job) -> tuple[BodyParams, ModelSettings]:
    """The body model ``wildcards.body`` (its values ``params.body_spec``) and the curve model's settings
    (:meth:`ModelSettings.from_config` of ``params.simulation``, ``params.analysis``, ``params.controller``)."""
    p = job.params
    return body_from_config(job.wildcards.body, p.body_spec), ModelSettings.from_config(
        p.simulation, p.analysis, p.controller
    )


def run_fit_grid(job: Job) -> dict:
    """Rule ``fit_grid``: grid fit of one body model (``wildcards.body``, its values ``params.body_spec``) to the
    human curve ``input.human`` -> ``output.grid`` (Parquet) and ``output.optimum`` (JSON optima).

    ``params.fit``: :meth:`GridFitSettings.from_config`; ``params.comparison``: the config section;
    ``params.figures.best_fit``: ``beta``, ``sigma_r`` of the paper's set. The JSON is
    :func:`~dipbalance.fit.grid.fit_body_model`'s with ``seconds``.
    """
    t0 = time.perf_counter()
    (body, model), settings = _body_model(job), GridFitSettings.from_config(job.params.fit)
    human = read_human_curve(job.input.human, model.bands.centers())
    problem = body_problem(body, model, settings, human)
    table, out = fit_body_model(problem, job.params.comparison, settings, job.params.figures["best_fit"])
    out["seconds"] = time.perf_counter() - t0
    meta = {k: out[k] for k in ("body_model", "alpha", "rmse_f_min", "beta_ref")}
    write_table(table, job.output.grid, metadata=meta)
    write_json(job.output.optimum, out)
    return out


def run_sensitivity(job: Job):
    """Rule ``sensitivity``: :func:`~dipbalance.fit.sensitivity.sensitivity` of one body model
    (``wildcards.body``, its values ``params.body_spec``) at the paper's best fit -> ``output.table`` (Parquet;
    settings: :meth:`SensitivitySettings.from_config` of ``params.fit`` and ``params.figures.best_fit``), with the
    wall and CPU time in its metadata."""
    t0, c0 = time.perf_counter(), time.process_time()
    body, model = _body_model(job)
    settings = SensitivitySettings.from_config(job.params.fit, job.params.figures["best_fit"])
    human = read_human_curve(job.input.human, model.bands.centers())
    df = sensitivity(body, model, human, job.params.comparison, settings)
    meta = {
        "body_model": body.name,
        "body": body.as_dict(),
        "seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - c0,
    }
    write_table(df, job.output.table, metadata=meta)
    return df
