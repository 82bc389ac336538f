"""The delay and sensory-noise study (beyond the paper): every body model, feedback delay and sensory-noise
level of config ``delay_study`` at one set, in the closed form, with the refit of (beta, sigma_r).

The paper's Limitations leave the neural transmission delay and sensory noise out of the model. Per cell
(:func:`delay_closed_form`):

- the stability of the delayed loop (generalised Nyquist, :func:`dipbalance.core.stability.delay_stability`)
  and the gain's delay margin (:func:`dipbalance.core.stability.delay_margin`), also of the simulated
  (semi-implicit Euler, whole-sample delay) loop (:func:`dipbalance.core.stability.discrete_delay_margin`);
- the band-weighted closed form of Appendix 4 with the exact delay and the sensory noise
  (:func:`dipbalance.core.closed_form.ip_band_weighted`), its crossing frequency, 3-8 Hz asymptote and average
  differences from the human curve ("Comparison of Simulation and Human Experimental Results"), and the
  z-domain closed form of the simulated loop;
- the refit: :func:`delay_problem` is the body-model fit of :mod:`dipbalance.fit.grid` (the band-weighted
  closed form, the objective of config ``fit.scoring``) with the controller
  :class:`~dipbalance.fit.controller.DelayedLQR`, ``u = -K (x(t - tau_d) + n(t - tau_d))``: per beta one LQR
  design (eqs. 5-7), the Nyquist test of the delayed loop and one frequency response with the exact delay
  (:func:`dipbalance.core.closed_form.loop_components`). A beta whose gain the delay destabilises has NaN
  curves, so no optimum lands on it. :func:`refit` returns the grid optima (the engine's grid search and
  :func:`~dipbalance.fit.grid.paper_steps`, vectorised over the grid).

For the simulated cells (:func:`delay_effect`), the same metrics of the Monte Carlo mean (a set's
``summary.parquet``) and its largest deviation from the closed form in SE at bands >= ``fit.rmse_f_min``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..core.bands import band_centers
from ..core.closed_form import BandWeights, frequency_grid, ip_band_weighted, ip_band_weighted_discrete, ip_closed_form
from ..core.delay import Feedback, delay_samples
from ..core.model import BodyParams, body_from_config
from ..core.stability import delay_stability, discrete_delay_margin, discrete_loop, discrete_radius
from ..core.stats import compare_curve, crossing_frequency, window_difference
from ..core.study import DelayStudy, PSet
from .controller import DelayedLQR, LoopCache
from .engine import FitProblem, grid_search
from .grid import grid_values, paper_steps
from .model import CurveModel, FitGrid, Layout, ModelSettings
from .scoring import Scoring, objective

__all__ = [
    "DELAY_COLUMNS",
    "CLOSED_FORM_COLUMNS",
    "CURVE_COLUMNS",
    "REFIT_KEYS",
    "DelaySettings",
    "SimulatedCheck",
    "delay_problem",
    "refit",
    "delay_closed_form",
    "delay_effect",
]

#: Keys of :func:`refit` per optimum: (beta, sigma_r, rmse) of the rmse and paper-procedure optima.
REFIT_KEYS = ("beta_fit", "sigma_r_fit", "rmse_fit", "beta_fit_paper", "sigma_r_fit_paper")

#: The closed-form metrics of a cell, NaN where the delayed loop is unstable.
_CLOSED_FORM_METRICS = (
    "crossing_hz",
    "crossing_interp_hz",
    "crossing_pointwise_hz",
    "asymptote",
    "diff_low",
    "diff_high",
    "rmse",
    "asymptote_discrete",
)

#: Columns of ``results/tables/delay_effect.csv``, one row per body model x delay x sensory level.
DELAY_COLUMNS = [
    "body_model",
    "delay_s",
    "delay_samples",
    "sensory_level",
    "sensory_kind",
    "sensory_sd",
    "pset",
    "alpha",
    "beta",
    "sigma_r",
    "stable",
    "delay_margin_s",
    *_CLOSED_FORM_METRICS,
    "beta_fit",
    "sigma_r_fit",
    "rmse_fit",
    "beta_fit_paper",
    "sigma_r_fit_paper",
    "n_stable_betas",
    "simulated",
    "sim_status",
    "sim_n_trials",
    "sim_crossing_hz",
    "sim_crossing_interp_hz",
    "sim_asymptote",
    "sim_diff_low",
    "sim_diff_high",
    "sim_max_abs_z",
    "sim_max_abs_z_discrete",
]
_NAN = float("nan")
#: Columns of ``results/delay/closed_form.parquet`` (rule ``delay_closed_form``): ``cell`` (the
#: cell's position in the study) and every column of :data:`DELAY_COLUMNS` before the simulated ones.
CLOSED_FORM_COLUMNS = ["cell", *DELAY_COLUMNS[: DELAY_COLUMNS.index("simulated")]]
CURVE_COLUMNS = ["kind", "f_hz", "ip_ratio", "body_model", "pset", "delay_s", "sensory_level"]


@dataclass(frozen=True, eq=False)
class DelaySettings:
    """The delay study of config ``delay_study`` (:class:`~dipbalance.core.study.DelayStudy`; its body models'
    ``body_models`` entries) with its refit grid (``delay_study.refit``, filled from ``fit.beta`` /
    ``fit.sigma_r`` by the validated config), the refit's objective (``fit.scoring``, ``fit.rmse_f_min``) and
    step-1 beta (``fit.beta_ref``), the motor-noise unit ``simulation.sigma2`` of the sensory noise, and the
    frequencies of the pointwise closed form (``closed_form.f_grid``)."""

    study: DelayStudy
    bodies: Mapping
    grid: FitGrid
    scoring: Scoring
    beta_ref: float
    sigma2: float
    f: np.ndarray

    @classmethod
    def from_config(
        cls, delay_study: Mapping, body_models: Mapping, fit: Mapping, simulation: Mapping, closed_form: Mapping
    ) -> DelaySettings:
        study = DelayStudy.from_config(delay_study, body_models)
        refit_cfg = delay_study["refit"]
        return cls(
            study,
            {name: body_from_config(name, body_models[name]) for name in study.body_models},
            FitGrid(grid_values(refit_cfg["beta"]), grid_values(refit_cfg["sigma_r"])),
            objective(fit["scoring"], float(fit["rmse_f_min"])),
            float(fit["beta_ref"]),
            float(simulation["sigma2"]),
            frequency_grid(closed_form["f_grid"]),
        )


@dataclass(frozen=True, eq=False)
class _Ctx:
    """One run of the study: its settings, the closed-form model's (``simulation.fs``, bands, Q), the band
    weights, the human curve and the comparison windows."""

    settings: DelaySettings
    model: ModelSettings
    weights: BandWeights
    human: np.ndarray
    comparison: Mapping


def delay_problem(loops: LoopCache, feedback: Feedback, human, grid: FitGrid, scoring: Scoring) -> FitProblem:
    """The (beta, sigma_r) fit of the loop with ``feedback`` (delay, sensory noise) to ``human`` (IP / CoM per
    band of ``loops.weights``): the gains and loop components of ``loops`` (shared between the feedbacks of
    one body), IP / the body's upright CoM height, NaN where the delayed loop is unstable."""
    model = CurveModel(loops.body, DelayedLQR(loops, feedback), Layout(loops.weights, "bpf_pca"), strict=False)
    return FitProblem(model, grid, human, scoring)


def refit(problem: FitProblem, comparison: Mapping, beta_ref: float = 1.0) -> dict:
    """Grid refit of (beta, sigma_r) against the human curve, as :mod:`dipbalance.fit.grid` does.

    The grid point of least rmse (:meth:`~dipbalance.fit.engine.GridSearch.best`) and the paper's
    two-step procedure (:func:`~dipbalance.fit.grid.paper_steps`: at the grid beta nearest ``beta_ref``
    the sigma_r of least ``|diff_high|`` (3-8 Hz), then at that sigma_r the beta of least ``|diff_low|``
    (1.2-2.6 Hz), ``comparison``'s windows and sign), on the same grid and with the same tie-breaking
    (first in beta-major order), vectorised over the grid.

    Returns
    -------
    dict
        ``beta_fit``, ``sigma_r_fit``, ``rmse_fit`` (least rmse), ``beta_fit_paper``,
        ``sigma_r_fit_paper`` (the paper's procedure) and ``n_stable`` (grid betas
        whose delayed loop is stable); NaN where no grid point is stable.
    """
    R, g = problem.grid_curves().ratio, problem.grid
    out = dict.fromkeys(REFIT_KEYS, float("nan"))
    out["n_stable"] = int(np.isfinite(R).all(axis=(1, 2)).sum())
    best = grid_search(problem).best()
    if best is not None:
        out.update(beta_fit=float(best["beta"]), sigma_r_fit=float(best["sigma_r"]), rmse_fit=best["rmse"])
    dh, dl = (
        window_difference(R, problem.curves, problem.f, comparison[f"{w}_window"], comparison["sign"])
        for w in ("high", "low")
    )
    steps = paper_steps(dh, dl, g.values("beta"), beta_ref)
    if steps is not None:
        i, j = steps["index"]
        out.update(beta_fit_paper=float(g.beta[i]), sigma_r_fit_paper=float(g.sigma_r[j]))
    return out


def _metrics(ratio, human, centers, comparison) -> dict:
    r = compare_curve(ratio, human, centers, comparison)
    return {
        "crossing_hz": r["crossing_hz"],
        "crossing_interp_hz": r["crossing_interp_hz"],
        "asymptote": r["asymptote_mean"],
        "diff_low": r["diff_low_mean"],
        "diff_high": r["diff_high_mean"],
    }


def _cell(ctx: _Ctx, body: BodyParams, K, loops: LoopCache, ps: PSet, level: int, margin: float) -> tuple[dict, list]:
    """The closed-form part of one row of the table (one body model, delay, sensory level) and its
    closed-form curves (none if the delayed loop is unstable)."""
    st, fs, f = ctx.settings, ctx.model.fs, ctx.settings.f
    d = delay_samples(ps.delay, fs)
    fb = Feedback(d / fs, ps.sensory_sd, ps.sensory_kind, st.sigma2, fs)
    stable = fb.delay == 0 or delay_stability(body, K, fb.delay).stable  # the Nyquist test itself, as rule gains
    h, centers = body.com_height_upright, ctx.model.bands.centers()
    row = {
        "body_model": ps.body_model,
        "delay_s": ps.delay,
        "delay_samples": d,
        "sensory_level": level,
        "sensory_kind": ps.sensory_kind if any(ps.sensory_sd) else "none",
        "sensory_sd": ",".join(f"{v:g}" for v in ps.sensory_sd),
        "pset": ps.id,
        "alpha": ps.alpha,
        "beta": ps.beta,
        "sigma_r": ps.sigma_r,
        "stable": bool(stable),
        "delay_margin_s": margin,
    }
    frames = []
    if stable:
        bw = ip_band_weighted(body, K, ps.sigma_r, fs, ctx.model.bands, weights=ctx.weights, feedback=fb) / h
        pw = ip_closed_form(body, K, f, ps.sigma_r, fb) / h
        row.update(
            _metrics(bw, ctx.human, centers, ctx.comparison), rmse=float(st.scoring.score(bw, ctx.human, centers))
        )
        row["crossing_pointwise_hz"] = crossing_frequency(pw, f)[1]
        bd = _discrete_curve(ctx, body, K, ps.sigma_r, d, fb) / h
        row["asymptote_discrete"] = _metrics(bd, ctx.human, centers, ctx.comparison)["asymptote"]
        frames += [
            pd.DataFrame({"kind": "band_weighted", "f_hz": centers, "ip_ratio": bw}),
            pd.DataFrame({"kind": "pointwise", "f_hz": f, "ip_ratio": pw}),
            pd.DataFrame({"kind": "band_weighted_discrete", "f_hz": centers, "ip_ratio": bd}),
        ]
    else:
        row.update({k: _NAN for k in _CLOSED_FORM_METRICS})
    fit = refit(delay_problem(loops, fb, ctx.human, st.grid, st.scoring), ctx.comparison, st.beta_ref)
    row.update({k: fit[k] for k in REFIT_KEYS}, n_stable_betas=fit["n_stable"])
    tag = {"body_model": ps.body_model, "pset": ps.id, "delay_s": ps.delay, "sensory_level": level}
    return row, [fr.assign(**tag) for fr in frames]


def _discrete_curve(ctx: _Ctx, body: BodyParams, K, sigma_r: float, d: int, fb: Feedback) -> np.ndarray:
    """The band-weighted IP (m) of the simulated loop (z-domain, ``d`` whole samples of delay); NaN with sensory
    noise (not modelled there) or where the discrete loop is unstable."""
    n, fs = len(ctx.weights.centers), ctx.model.fs
    if fb.has_sensory or discrete_radius(*discrete_loop(body, 1.0 / fs), K, d) >= 1.0:
        return np.full(n, _NAN)
    return ip_band_weighted_discrete(body, K, sigma_r, fs, ctx.weights, d)


def _margins(ctx: _Ctx, name: str, loops: LoopCache) -> list[dict]:
    """The delay margin of the LQR gain at every refit beta (and the study's beta), alpha fixed."""
    study, fs = ctx.settings.study, ctx.model.fs
    rows = []
    for b in np.unique(np.append(ctx.settings.grid.values("beta"), study.beta)):
        m = loops.margin_of(float(b))
        at_set = bool(np.isclose(b, study.beta, rtol=1e-12, atol=0))
        dm = discrete_delay_margin(loops.body, loops.gain(float(b)), fs) if at_set and m else None
        rows.append(
            {
                "body_model": name,
                "alpha": study.alpha,
                "beta": float(b),
                "delay_margin_s": m.delay if m else _NAN,
                "margin_hz": m.f_hz if m else _NAN,
                "study_set": at_set,
                "discrete_margin_samples": dm.samples if dm else _NAN,
                "discrete_stable_samples": dm.stable if dm else -1,
                "discrete_dt_s": 1.0 / fs,
            }
        )
    return rows


def _body_cells(ctx: _Ctx, name: str) -> tuple[list[tuple[dict, list]], list[dict]]:
    """The cells of one body model (each its closed-form row and curves) and its delay margins."""
    study = ctx.settings.study
    loops = LoopCache(ctx.settings.bodies[name], study.alpha, ctx.model.Q, ctx.weights, ctx.model.fs)
    K = loops.gain(study.beta)
    if K is None:
        raise ValueError(
            f"delay_study: the LQR design of {name} at alpha={study.alpha:g}, beta={study.beta:g} is not stable"
        )
    margin = loops.margin(study.beta)
    cells = [_cell(ctx, loops.body, K, loops, ps, level, margin) for b, _d, level, ps in study.cells() if b == name]
    return cells, _margins(ctx, name, loops)


def delay_closed_form(settings: DelaySettings, model: ModelSettings, comparison: Mapping, human):
    """Rule delay_closed_form's study: what it computes without the simulations, so that it runs while they
    do. Every cell's stability, closed form and refit (:data:`CLOSED_FORM_COLUMNS`), its closed-form curves
    (pointwise and band-weighted, ``kind``; :data:`CURVE_COLUMNS` and ``cell``) and the delay margins per
    beta, as three tables; ``human``: the human curve at the band centres of ``model.bands``."""
    weights = Layout.band_weighted(model.fs, model.bands).weights
    ctx = _Ctx(settings, model, weights, np.asarray(human, dtype=float), comparison)
    cells, margins = [], []
    for name in settings.study.body_models:
        c, m = _body_cells(ctx, name)
        cells, margins = cells + c, margins + m
    table = pd.DataFrame([{"cell": k, **row} for k, (row, _) in enumerate(cells)], columns=CLOSED_FORM_COLUMNS)
    frames = [fr.assign(cell=k) for k, (_, frs) in enumerate(cells) for fr in frs]
    curves = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=[*CURVE_COLUMNS, "cell"])
    return table, curves, pd.DataFrame(margins)


# ============================================================================ the simulated cells
@dataclass(frozen=True)
class SimulatedCheck:
    """What the simulated cells' metrics take from the config (rule delay_effect): the analysis band centres
    (``analysis.f_min``, ``f_max``, ``f_step``), the comparison windows (``comparison``) and ``fit.rmse_f_min``,
    the lowest band of the largest deviation from the closed form."""

    centers: np.ndarray
    comparison: Mapping
    rmse_f_min: float

    @classmethod
    def from_config(cls, analysis: Mapping, comparison: Mapping, fit: Mapping) -> SimulatedCheck:
        centers = band_centers(analysis["f_min"], analysis["f_max"], analysis["f_step"])
        return cls(centers, comparison, float(fit["rmse_f_min"]))


def _max_abs_z(mean, se, cf_ratio, keep) -> float:
    """The largest |mean - closed form| / SE over the bands ``keep``; NaN without a closed form."""
    return float(np.nanmax(np.abs((mean - cf_ratio) / se)[keep])) if np.isfinite(cf_ratio).all() else _NAN


def _sim_columns(check: SimulatedCheck, human, summary, cf_ratio, cf_discrete) -> tuple[dict, pd.DataFrame | None]:
    """Metrics of a simulated cell's Monte Carlo mean (``summary``: its set's ``summary.parquet``, None if not
    simulated), and its curve; NaN if not simulated or failed. ``cf_ratio``, ``cf_discrete``: the continuous
    and the z-domain band-weighted closed forms (IP/CoM)."""
    keys = (
        "crossing_hz",
        "crossing_interp_hz",
        "asymptote",
        "diff_low",
        "diff_high",
        "max_abs_z",
        "max_abs_z_discrete",
    )
    out = {
        "simulated": summary is not None,
        "sim_status": "not simulated",
        "sim_n_trials": 0,
        **{f"sim_{k}": _NAN for k in keys},
    }
    if summary is None:
        return out, None
    s = summary.sort_values("f_center_hz")
    out["sim_status"] = str(s["status"].iloc[0])
    if out["sim_status"] != "ok":
        return out, None
    c, mean = s["f_center_hz"].to_numpy(float), s["ip_ratio_mean"].to_numpy(float)
    n = int(s["n_trials"].min())
    se = s["ip_ratio_sd"].to_numpy(float) / math.sqrt(n)
    hi = c >= check.rmse_f_min - 1e-9
    out.update(
        {f"sim_{k}": v for k, v in _metrics(mean, human, c, check.comparison).items()},
        sim_n_trials=n,
        sim_max_abs_z=_max_abs_z(mean, se, cf_ratio, hi),
        sim_max_abs_z_discrete=_max_abs_z(mean, se, cf_discrete, hi),
    )
    curve = pd.DataFrame(
        {
            "kind": "simulated",
            "f_hz": c,
            "ip_ratio": mean,
            "ip_ratio_low": s["ip_ratio_ci95_low"],
            "ip_ratio_high": s["ip_ratio_ci95_high"],
        }
    )
    return out, curve


def delay_effect(cells: pd.DataFrame, curves: pd.DataFrame, summaries: Mapping, check: SimulatedCheck, human):
    """Rule delay_effect's join: the closed-form cells and curves of :func:`delay_closed_form` with the
    simulated cells' metrics (``summaries``: each simulated cell's set id -> its ``summary.parquet`` table) ->
    the table (:data:`DELAY_COLUMNS`) and every curve (closed form, simulated means with CI, the ``human`` curve
    at ``check.centers``; ``kind`` says which)."""
    n = len(check.centers)
    rows, frames = [], []
    for cell in cells.to_dict("records"):
        own = curves[curves["cell"] == cell.pop("cell")].drop(columns="cell")
        bw, bd = (
            own.loc[own["kind"] == k, "ip_ratio"].to_numpy(float) for k in ("band_weighted", "band_weighted_discrete")
        )
        bw = bw if bw.size else np.full(n, _NAN)  # an unstable cell has no closed form
        bd = bd if bd.size else np.full(n, _NAN)
        sim_cols, curve = _sim_columns(check, human, summaries.get(cell["pset"]), bw, bd)
        rows.append({**cell, **sim_cols})
        frames += [own] if len(own) else []
        if curve is not None:
            frames.append(curve.assign(**{k: cell[k] for k in ("body_model", "pset", "delay_s", "sensory_level")}))
    frames.append(pd.DataFrame({"kind": "human", "f_hz": check.centers, "ip_ratio": human, "pset": "human"}))
    return pd.DataFrame(rows, columns=DELAY_COLUMNS), pd.concat(frames, ignore_index=True)
