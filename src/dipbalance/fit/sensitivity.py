"""Sensitivity of the crossing frequency and the asymptote to the body parameters (Table 1).

Each parameter is scaled by ``1 +/- rel`` and the band-weighted closed form
(Appendix 4) of one set is evaluated for the perturbed body, optionally with
the fit of :mod:`dipbalance.fit.grid` redone (:func:`~dipbalance.fit.grid.body_fit`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import pandas as pd

from ..core.model import BodyParams
from .engine import FitProblem
from .grid import GridFitSettings, body_fit, body_problem, curve_metrics
from .model import Layout, ModelSettings

__all__ = [
    "TABLE1_PARAMETERS",
    "THETA_PARAMETERS",
    "SENSITIVITY_COLUMNS",
    "SensitivitySettings",
    "perturbations",
    "sensitivity",
]

#: Table 1 parameters perturbed by :func:`sensitivity` (``g`` is not a body parameter).
TABLE1_PARAMETERS = ("m1", "m2", "l1", "l2", "c1", "c2", "j1", "j2")
#: Mass-matrix constants perturbed in addition for a body with ``inertia_override``.
THETA_PARAMETERS = ("theta1", "theta2", "theta3")
#: Columns of :func:`sensitivity` without refit (refit adds ``refit_*`` columns).
SENSITIVITY_COLUMNS = [
    "body_model",
    "alpha",
    "beta",
    "sigma_r",
    "rel",
    "parameter",
    "sign",
    "base_value",
    "value",
    "crossing_hz",
    "crossing_interp_hz",
    "asymptote",
    "diff_low_mean",
    "diff_high_mean",
    "rmse",
    "base_crossing_interp_hz",
    "base_asymptote",
    "d_crossing",
    "d_asymptote",
]


@dataclass(frozen=True)
class SensitivitySettings:
    """Rule sensitivity's settings: the relative perturbation ``rel`` (config ``fit.sensitivity_rel``), the
    set ``beta``, ``sigma_r`` (config ``figures.best_fit``; alpha is ``fit.alpha``) and the refit
    (``fit``: alpha, the coarse grid ``fit.refit_beta`` x ``fit.refit_sigma_r``, the objective, ``beta_ref``,
    ``refine``); ``refit`` False: the metrics at the set only."""

    rel: float
    beta: float
    sigma_r: float
    fit: GridFitSettings
    refit: bool

    @classmethod
    def from_config(cls, fit: Mapping, best_fit: Mapping) -> SensitivitySettings:
        """From config ``fit`` and ``figures.best_fit``; the config always has the refit grid."""
        refit = GridFitSettings.from_config(fit, ("refit_beta", "refit_sigma_r"))
        return cls(float(fit["sensitivity_rel"]), float(best_fit["beta"]), float(best_fit["sigma_r"]), refit, True)


_METRICS = ("crossing_hz", "crossing_interp_hz", "asymptote", "diff_low_mean", "diff_high_mean", "rmse")


def _evaluate(problem: FitProblem, comparison: Mapping, settings: SensitivitySettings) -> dict:
    """Metrics of one body at the set, and the refit on the settings' grid if asked for."""
    m = curve_metrics(problem.model.ratio(settings.beta, [settings.sigma_r])[0], problem, comparison)
    out = {k: m[k] for k in _METRICS}
    if not settings.refit:
        return out
    _, opt = body_fit(problem, comparison, settings.fit.beta_ref, settings.fit.refine)
    out.update(_optima("refit", opt["paper_procedure"], opt["rmse"]))
    if settings.fit.refine:
        out.update(_optima("refined", opt["paper_procedure_refined"], opt["rmse_refined"]))
    return out


def _optima(prefix: str, paper: Mapping, rmse: Mapping) -> dict:
    """The columns ``<prefix>_paper_*`` and ``<prefix>_rmse*`` of a refit's two optima: the paper's procedure
    (``beta``, ``sigma_r``) and the smallest RMSE (``beta``, ``sigma_r``, ``rmse``)."""
    return {
        f"{prefix}_paper_beta": paper["beta"],
        f"{prefix}_paper_sigma_r": paper["sigma_r"],
        f"{prefix}_rmse_beta": rmse["beta"],
        f"{prefix}_rmse_sigma_r": rmse["sigma_r"],
        f"{prefix}_rmse": rmse["rmse"],
    }


def perturbations(body: BodyParams, rel: float) -> list[tuple[str, int, float, float, BodyParams]]:
    """Bodies with one parameter scaled by ``1 +/- rel``.

    Every Table 1 parameter (:data:`TABLE1_PARAMETERS`). For a body with an
    ``inertia_override`` (the ``authors_code`` model) the mass matrix is
    fixed by ``(theta1, theta2, theta3)``, so perturbing ``j1``, ``j2`` changes
    nothing and ``m*``, ``l1``, ``c*`` change only gravity and the CoM
    kinematics; the three constants are then perturbed as well
    (:data:`THETA_PARAMETERS`).

    Returns
    -------
    list of (parameter, sign, base_value, value, body)
    """
    out = []
    for name in TABLE1_PARAMETERS:
        base = float(getattr(body, name))
        for sign in (+1, -1):
            v = base * (1.0 + sign * rel)
            out.append((name, sign, base, v, replace(body, **{name: v})))
    if body.inertia_override is not None:
        th = tuple(float(t) for t in body.inertia_override)
        for k, name in enumerate(THETA_PARAMETERS):
            for sign in (+1, -1):
                v = th[k] * (1.0 + sign * rel)
                new = th[:k] + (v,) + th[k + 1 :]
                out.append((name, sign, th[k], v, replace(body, inertia_override=new)))
    return out


def sensitivity(body: BodyParams, model: ModelSettings, human, comparison: Mapping, settings: SensitivitySettings):
    """Sensitivity of the crossing frequency and asymptote to the body parameters (Table 1).

    For each parameter of :func:`perturbations` and sign, the band-weighted
    closed form (App. 4) of the set ``(fit.alpha, beta, sigma_r)`` for the
    perturbed body, its IP / CoM height (the perturbed body's upright CoM
    height, as the study normalises) and the comparison metrics of
    :func:`~dipbalance.fit.grid.curve_metrics` against ``human`` (IP / CoM per band).
    With ``settings.refit`` the fit is redone for every perturbed body on the coarse
    grid: columns ``refit_paper_beta``, ``refit_paper_sigma_r``, ``refit_rmse_beta``,
    ``refit_rmse_sigma_r``, ``refit_rmse`` (grid optima) and, with ``fit.refine``,
    ``refined_paper_*`` / ``refined_rmse_*`` (off the grid, within the grid's range),
    each also as ``base_*`` for the unperturbed body.

    Returns
    -------
    pandas.DataFrame
        One row per (parameter, sign): :data:`SENSITIVITY_COLUMNS` (``d_* =
        perturbed - unperturbed``) and the refit columns.
    """
    layout = Layout.band_weighted(model.fs, model.bands)
    base = _evaluate(body_problem(body, model, settings.fit, human, layout), comparison, settings)
    rows = []
    for name, sign, v0, v, b in perturbations(body, settings.rel):
        r = _evaluate(body_problem(b, model, settings.fit, human, layout), comparison, settings)
        row = {
            "body_model": body.name,
            "alpha": settings.fit.alpha,
            "beta": settings.beta,
            "sigma_r": settings.sigma_r,
            "rel": settings.rel,
            "parameter": name,
            "sign": int(sign),
            "base_value": v0,
            "value": v,
            **r,
            "base_crossing_interp_hz": base["crossing_interp_hz"],
            "base_asymptote": base["asymptote"],
            "d_crossing": r["crossing_interp_hz"] - base["crossing_interp_hz"],
            "d_asymptote": r["asymptote"] - base["asymptote"],
        }
        for k in base:
            if k.startswith(("refit_", "refined_")):
                row[f"base_{k}"] = base[k]
        rows.append(row)
    extra = [k for k in rows[0] if k not in SENSITIVITY_COLUMNS]
    return pd.DataFrame(rows, columns=SENSITIVITY_COLUMNS + extra)
