"""Rules ``delay_closed_form``, ``delay_effect``, ``fig_delay`` and ``delay_report``: the delay and
sensory-noise study.

Beyond the paper: its Limitations name the neural transmission delay of the
feedback and sensory noise as left out of the model. For every body model,
feedback delay and sensory-noise level of the config's ``delay_study``
(:class:`dipbalance.core.study.DelayStudy`) at one set (the paper's best fit):

- the stability of the delayed loop (generalised Nyquist,
  :func:`dipbalance.core.stability.delay_stability`) and the gain's delay
  margin (:func:`dipbalance.core.stability.delay_margin`);
- the band-weighted closed form of Appendix 4 with the exact delay and the
  sensory noise (:func:`dipbalance.core.closed_form.ip_band_weighted`), its
  crossing frequency, 3-8 Hz asymptote and average differences from the human
  curve ("Comparison of Simulation and Human Experimental Results");
- the grid refit of (beta, sigma_r) with the delay (:func:`dipbalance.fit.delay.refit`);
- for the simulated cells, the same metrics of the Monte Carlo mean
  (``results/ip/{set}/summary.parquet``) and its largest deviation from the
  closed form in SE at bands >= ``fit.rmse_f_min``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..core.bands import band_centers
from ..core.closed_form import BandWeights, band_weights, ip_band_weighted, ip_band_weighted_discrete, ip_closed_form
from ..core.delay import Feedback, delay_samples
from ..core.ip import IPSettings
from ..core.model import BodyParams, body_from_config
from ..core.stability import delay_stability, discrete_delay_margin, discrete_loop, discrete_radius
from ..core.stats import compare_curve, crossing_frequency
from ..core.study import DelayStudy, PSet
from ..fit.controller import LoopCache
from ..fit.delay import delay_problem, refit
from ..fit.grid import grid_values
from ..fit.model import FitGrid
from ..fit.scoring import Scoring, objective
from ..io import atomic_path, read_human_curve, read_table, write_table
from ..plots.delay import plot_delay_effect
from ..plots.style import save_figure
from .closed_form import frequency_grid

__all__ = [
    "DELAY_COLUMNS",
    "CLOSED_FORM_COLUMNS",
    "run_delay_closed_form",
    "run_delay_effect",
    "render_delay_figure",
    "write_delay_report",
    "delay_report",
]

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
_CURVE_COLUMNS = ["kind", "f_hz", "ip_ratio", "body_model", "pset", "delay_s", "sensory_level"]


@dataclass(frozen=True)
class _Ctx:
    study: DelayStudy
    ips: IPSettings
    weights: BandWeights
    human: np.ndarray
    f: np.ndarray
    fs: float
    sigma2: float
    betas: np.ndarray
    sigmas: np.ndarray
    comparison: Mapping
    scoring: Scoring
    beta_ref: float
    Q: object


@dataclass(frozen=True)
class _SimCtx:
    """What the simulated cells' metrics need (rule ``delay_effect``)."""

    human: np.ndarray
    comparison: Mapping
    rmse_f_min: float


def _context(delay_cfg, body_models, sim, analysis, comparison, fit_cfg, Q, f_grid, human_path) -> _Ctx:
    ips = IPSettings.from_config(analysis)
    refit_cfg = delay_cfg["refit"]  # the validated config fills it from fit.beta / fit.sigma_r
    return _Ctx(
        DelayStudy.from_config(delay_cfg, body_models),
        ips,
        band_weights(float(sim["fs"]), ips),
        read_human_curve(human_path, ips.centers()),
        frequency_grid(f_grid),
        float(sim["fs"]),
        float(sim["sigma2"]),
        grid_values(refit_cfg["beta"]),
        grid_values(refit_cfg["sigma_r"]),
        comparison,
        objective(fit_cfg["scoring"], float(fit_cfg["rmse_f_min"])),
        float(fit_cfg["beta_ref"]),
        Q,
    )


def _metrics(ratio, human, centers, comparison) -> dict:
    r = compare_curve(ratio, human, centers, comparison)
    return {
        "crossing_hz": r["crossing_hz"],
        "crossing_interp_hz": r["crossing_interp_hz"],
        "asymptote": r["asymptote_mean"],
        "diff_low": r["diff_low_mean"],
        "diff_high": r["diff_high_mean"],
    }


def _max_abs_z(mean, se, cf_ratio, keep) -> float:
    """The largest |mean - closed form| / SE over the bands ``keep``; NaN without a closed form."""
    return float(np.nanmax(np.abs((mean - cf_ratio) / se)[keep])) if np.isfinite(cf_ratio).all() else _NAN


def _sim_columns(ctx: _SimCtx, path, cf_ratio, cf_discrete) -> tuple[dict, pd.DataFrame | None]:
    """Metrics of a simulated cell's Monte Carlo mean, and its curve; NaN if not simulated or failed.
    ``cf_ratio``, ``cf_discrete``: the continuous and the z-domain band-weighted closed forms (IP/CoM)."""
    out = {
        "simulated": path is not None,
        "sim_status": "not simulated",
        "sim_n_trials": 0,
        **{
            f"sim_{k}": _NAN
            for k in (
                "crossing_hz",
                "crossing_interp_hz",
                "asymptote",
                "diff_low",
                "diff_high",
                "max_abs_z",
                "max_abs_z_discrete",
            )
        },
    }
    if path is None:
        return out, None
    s = read_table(path).sort_values("f_center_hz")
    out["sim_status"] = str(s["status"].iloc[0])
    if out["sim_status"] != "ok":
        return out, None
    c, mean = s["f_center_hz"].to_numpy(float), s["ip_ratio_mean"].to_numpy(float)
    n = int(s["n_trials"].min())
    se = s["ip_ratio_sd"].to_numpy(float) / math.sqrt(n)
    hi = c >= ctx.rmse_f_min - 1e-9
    out.update(
        {f"sim_{k}": v for k, v in _metrics(mean, ctx.human, c, ctx.comparison).items()},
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


def _cell(ctx: _Ctx, body: BodyParams, K, loops: LoopCache, ps: PSet, level: int, margin: float) -> tuple[dict, list]:
    """The closed-form part of one row of the table (one body model, delay, sensory level) and its
    closed-form curves (none if the delayed loop is unstable)."""
    d = delay_samples(ps.delay, ctx.fs)
    fb = Feedback(d / ctx.fs, ps.sensory_sd, ps.sensory_kind, ctx.sigma2, ctx.fs)
    stable = fb.delay == 0 or delay_stability(body, K, fb.delay).stable  # the Nyquist test itself, as rule gains
    h, centers = body.com_height_upright, ctx.ips.centers()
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
        bw = ip_band_weighted(body, K, ps.sigma_r, ctx.fs, ctx.ips, weights=ctx.weights, feedback=fb) / h
        pw = ip_closed_form(body, K, ctx.f, ps.sigma_r, fb) / h
        row.update(
            _metrics(bw, ctx.human, centers, ctx.comparison),
            rmse=float(ctx.scoring.score(bw, ctx.human, centers)),
        )
        row["crossing_pointwise_hz"] = crossing_frequency(pw, ctx.f)[1]
        bd = _discrete_curve(ctx, body, K, ps.sigma_r, d, fb) / h
        row["asymptote_discrete"] = _metrics(bd, ctx.human, centers, ctx.comparison)["asymptote"]
        frames += [
            pd.DataFrame({"kind": "band_weighted", "f_hz": centers, "ip_ratio": bw}),
            pd.DataFrame({"kind": "pointwise", "f_hz": ctx.f, "ip_ratio": pw}),
            pd.DataFrame({"kind": "band_weighted_discrete", "f_hz": centers, "ip_ratio": bd}),
        ]
    else:
        bw = np.full(len(centers), np.nan)
        row.update({k: _NAN for k in _CLOSED_FORM_METRICS})
    grid = FitGrid(ctx.betas, ctx.sigmas)
    fit = refit(delay_problem(loops, fb, ctx.human, grid, ctx.scoring), ctx.comparison, ctx.beta_ref)
    row.update(
        {k: fit[k] for k in ("beta_fit", "sigma_r_fit", "rmse_fit", "beta_fit_paper", "sigma_r_fit_paper")},
        n_stable_betas=fit["n_stable"],
    )
    tag = {"body_model": ps.body_model, "pset": ps.id, "delay_s": ps.delay, "sensory_level": level}
    return row, [fr.assign(**tag) for fr in frames]


def _discrete_curve(ctx: _Ctx, body: BodyParams, K, sigma_r: float, d: int, fb: Feedback) -> np.ndarray:
    """The band-weighted IP (m) of the simulated loop (z-domain, ``d`` whole samples of delay); NaN with sensory
    noise (not modelled there) or where the discrete loop is unstable."""
    n = len(ctx.weights.centers)
    if fb.has_sensory or discrete_radius(*discrete_loop(body, 1.0 / ctx.fs), K, d) >= 1.0:
        return np.full(n, _NAN)
    return ip_band_weighted_discrete(body, K, sigma_r, ctx.fs, ctx.weights, d)


def _margins(ctx: _Ctx, name: str, loops: LoopCache) -> list[dict]:
    """The delay margin of the LQR gain at every refit beta (and the study's beta), alpha fixed."""
    rows = []
    for b in np.unique(np.append(ctx.betas, ctx.study.beta)):
        m = loops.margin_of(float(b))
        study = bool(np.isclose(b, ctx.study.beta, rtol=1e-12, atol=0))
        dm = discrete_delay_margin(loops.body, loops.gain(float(b)), ctx.fs) if study and m else None
        rows.append(
            {
                "body_model": name,
                "alpha": ctx.study.alpha,
                "beta": float(b),
                "delay_margin_s": m.delay if m else _NAN,
                "margin_hz": m.f_hz if m else _NAN,
                "study_set": study,
                "discrete_margin_samples": dm.samples if dm else _NAN,
                "discrete_stable_samples": dm.stable if dm else -1,
                "discrete_dt_s": 1.0 / ctx.fs,
            }
        )
    return rows


def _body_cells(ctx: _Ctx, name: str, spec: Mapping) -> tuple[list[tuple[dict, list]], list[dict]]:
    """The cells of one body model (each its closed-form row and curves) and its delay margins."""
    body = body_from_config(name, spec)
    loops = LoopCache(body, ctx.study.alpha, ctx.Q, ctx.weights, ctx.fs)
    K = loops.gain(ctx.study.beta)
    if K is None:
        raise ValueError(
            f"delay_study: the LQR design of {name} at alpha={ctx.study.alpha:g}, beta={ctx.study.beta:g} is not stable"
        )
    margin = loops.margin(ctx.study.beta)
    cells = [_cell(ctx, body, K, loops, ps, level, margin) for b, _d, level, ps in ctx.study.cells() if b == name]
    return cells, _margins(ctx, name, loops)


def run_delay_closed_form(
    delay_cfg: Mapping,
    body_models: Mapping,
    sim: Mapping,
    analysis: Mapping,
    comparison: Mapping,
    fit_cfg: Mapping,
    Q,
    f_grid: Sequence,
    human_path,
    out_cells,
    out_curves,
    out_margins,
) -> pd.DataFrame:
    """Workflow stage (rule ``delay_closed_form``): what the delay study computes without the
    simulations, so that it runs while they do. Every cell's stability, closed form and refit ->
    ``out_cells`` (:data:`CLOSED_FORM_COLUMNS`), its closed-form curves (pointwise and
    band-weighted, ``kind``) -> ``out_curves``, the delay margins per beta -> ``out_margins``.
    """
    ctx = _context(delay_cfg, body_models, sim, analysis, comparison, fit_cfg, Q, f_grid, human_path)
    cells, margins = [], []
    for name in ctx.study.body_models:
        c, m = _body_cells(ctx, name, body_models[name])
        cells, margins = cells + c, margins + m
    table = pd.DataFrame([{"cell": k, **row} for k, (row, _) in enumerate(cells)], columns=CLOSED_FORM_COLUMNS)
    frames = [fr.assign(cell=k) for k, (_, frs) in enumerate(cells) for fr in frs]
    curves = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=[*_CURVE_COLUMNS, "cell"])
    write_table(table, out_cells)
    write_table(curves, out_curves)
    write_table(pd.DataFrame(margins), out_margins)
    return table


def run_delay_effect(
    cells_path,
    curves_path,
    analysis: Mapping,
    comparison: Mapping,
    rmse_f_min: float,
    human_path,
    summaries: Mapping,
    out_csv,
    out_parquet,
    out_curves,
) -> pd.DataFrame:
    """Workflow stage (rule ``delay_effect``): the closed-form cells and curves of
    :func:`run_delay_closed_form` with the simulated cells' metrics -> ``delay_effect.csv``/
    ``.parquet`` (:data:`DELAY_COLUMNS`), and every curve (closed form, simulated means with CI,
    the human curve; ``kind`` says which) -> ``out_curves``.

    ``summaries`` maps the id of every simulated cell to its ``summary.parquet``; ``rmse_f_min``
    is ``fit.rmse_f_min`` (the simulated mean's largest z is taken over bands from there up).
    """
    centers = band_centers(analysis["f_min"], analysis["f_max"], analysis["f_step"])
    sc = _SimCtx(read_human_curve(human_path, centers), comparison, float(rmse_f_min))
    cf = read_table(curves_path)
    rows, frames = [], []
    for cell in read_table(cells_path).to_dict("records"):
        own = cf[cf["cell"] == cell.pop("cell")].drop(columns="cell")
        bw, bd = (
            own.loc[own["kind"] == k, "ip_ratio"].to_numpy(float) for k in ("band_weighted", "band_weighted_discrete")
        )
        bw = bw if bw.size else np.full(len(centers), _NAN)  # an unstable cell has no closed form
        bd = bd if bd.size else np.full(len(centers), _NAN)
        sim_cols, curve = _sim_columns(sc, summaries.get(cell["pset"]), bw, bd)
        rows.append({**cell, **sim_cols})
        frames += [own] if len(own) else []
        if curve is not None:
            frames.append(curve.assign(**{k: cell[k] for k in ("body_model", "pset", "delay_s", "sensory_level")}))
    frames.append(pd.DataFrame({"kind": "human", "f_hz": centers, "ip_ratio": sc.human, "pset": "human"}))
    table = pd.DataFrame(rows, columns=DELAY_COLUMNS)
    write_table(table, out_csv)
    write_table(table, out_parquet)
    write_table(pd.concat(frames, ignore_index=True), out_curves)
    return table


def render_delay_figure(table_path, curves_path, outputs: Sequence, figures: Mapping | None = None):
    """Rule ``fig_delay``: :func:`~dipbalance.plots.delay.plot_delay_effect` of the study's table and curves."""
    fig = plot_delay_effect(read_table(table_path), read_table(curves_path), figures)
    save_figure(fig, outputs)
    return fig


# ============================================================================ report section
def _num(v, fmt: str = ".3f") -> str:
    return "n/a" if v is None or not np.isfinite(float(v)) else format(float(v), fmt)


def _signed(v, fmt: str = "+.3f") -> str:
    return _num(v, fmt)


_TABLE_HEAD = (
    "| body model | delay (ms) | sensory noise | stable | crossing (Hz) | asymptote 3–8 Hz | "
    "diff 1.2–2.6 Hz | diff 3–8 Hz | refit β | refit σr | simulated crossing (Hz) | "
    "simulated asymptote | max abs(z) |\n"
    "| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
)


def _table_line(r) -> str:
    sens = "none" if r["sensory_kind"] == "none" else f"{r['sensory_kind']} [{r['sensory_sd']}]"
    return (
        f"| {r['body_model']} | {1e3 * r['delay_s']:g} | {sens} | {'yes' if r['stable'] else '**no**'} | "
        f"{_num(r['crossing_interp_hz'], '.2f')} | {_num(r['asymptote'])} | {_signed(r['diff_low'])} | "
        f"{_signed(r['diff_high'])} | {_num(r['beta_fit'], '.3g')} | {_num(r['sigma_r_fit'], '.3g')} | "
        f"{_num(r['sim_crossing_interp_hz'], '.2f')} | {_num(r['sim_asymptote'])} | "
        f"{_num(r['sim_max_abs_z'], '.1f')} |"
    )


def _seq(values, fmt: str) -> str:
    return ", ".join(_num(v, fmt) for v in values)


def _delay_sentence(t: pd.DataFrame, body: str) -> str:
    """Crossing, asymptote, low-window difference and refit at every stable delay (no sensory noise)."""
    d = t[(t["body_model"] == body) & (t["sensory_level"] == 0)].sort_values("delay_s")
    ok, bad = d[d["stable"]], d[~d["stable"]]
    if len(ok) < 2:
        return f"- **{body}**: fewer than two configured delays leave the loop stable."
    ref, top = ok.iloc[0], ok.iloc[-1]
    shift = _signed(top["crossing_interp_hz"] - ref["crossing_interp_hz"], "+.2f")
    unstable = f"; {_seq(1e3 * bad['delay_s'], 'g')} ms destabilise it: failed, not simulated" if len(bad) else ""
    return (
        f"- **{body}** (at {_seq(1e3 * ok['delay_s'], 'g')} ms{unstable}): crossing frequency "
        f"{_seq(ok['crossing_interp_hz'], '.2f')} Hz ({shift} Hz "
        f"from {1e3 * ref['delay_s']:g} to {1e3 * top['delay_s']:g} ms); 3–8 Hz asymptote "
        f"{_seq(ok['asymptote'], '.3f')}; 1.2–2.6 Hz difference {_seq(ok['diff_low'], '+.3f')}; "
        f"refit β {_seq(ok['beta_fit'], '.3g')} and σr {_seq(ok['sigma_r_fit'], '.3g')}."
    )


def _sensory_sentence(t: pd.DataFrame, body: str) -> list[str]:
    d0 = t["delay_s"].iloc[0]
    d = t[(t["body_model"] == body) & (t["delay_s"] == d0)].sort_values("sensory_level")
    ref, out = d.iloc[0], []
    for _, r in d.iloc[1:].iterrows():
        out.append(
            f"- **{body}**, {r['sensory_kind']} sensory noise [{r['sensory_sd']}] at {1e3 * d0:g} ms: "
            f"crossing {_signed(r['crossing_interp_hz'] - ref['crossing_interp_hz'], '+.2f')} Hz, asymptote "
            f"{_signed(r['asymptote'] - ref['asymptote'])} (to {_num(r['asymptote'])}), refit β "
            f"{_num(r['beta_fit'], '.3g')} and σr {_num(r['sigma_r_fit'], '.3g')} (without it "
            f"{_num(ref['beta_fit'], '.3g')} and {_num(ref['sigma_r_fit'], '.3g')})."
        )
    return out


def _margin_lines(t: pd.DataFrame, margins: pd.DataFrame) -> list[str]:
    out = []
    for body, m in margins.groupby("body_model", sort=False):
        s = m[m["study_set"]].iloc[0]
        best = m.loc[m["delay_margin_s"].idxmax()]
        disc = (
            f"; the simulated loop (semi-implicit Euler at {1e3 * s['discrete_dt_s']:g}-ms steps, whole-sample delay) "
            f"reaches the unit circle at {s['discrete_margin_samples']:.2f} samples: "
            f"{int(s['discrete_stable_samples'])} samples stable, {int(s['discrete_stable_samples']) + 1} not"
            if "discrete_margin_samples" in s and np.isfinite(s["discrete_margin_samples"])
            else ""
        )
        out.append(
            f"- **{body}**: {1e3 * s['delay_margin_s']:.1f} ms at β = {s['beta']:g} (the first "
            f"characteristic root reaches the imaginary axis at {s['margin_hz']:.2f} Hz{disc}); over the refit "
            f"grid β = {m['beta'].min():g} … {m['beta'].max():g} it ranges from "
            f"{1e3 * m['delay_margin_s'].min():.1f} to {1e3 * best['delay_margin_s']:.1f} ms "
            f"(largest at β = {best['beta']:.3g})."
        )
    return out


def _discrete_check(sim: pd.DataFrame) -> str:
    """The same check against the z-domain closed form of the simulated loop (cells without sensory noise)."""
    z = sim["sim_max_abs_z_discrete"] if "sim_max_abs_z_discrete" in sim else pd.Series(dtype=float)
    ok = sim[np.isfinite(z.to_numpy(float))] if len(z) else sim.iloc[:0]
    if ok.empty:
        return ""
    w = ok.loc[ok["sim_max_abs_z_discrete"].idxmax()]
    return (
        " Against the closed form of the loop the simulation runs (the z-domain response of the semi-implicit "
        "Euler step with the delay in whole samples; cells without sensory noise): largest "
        f"{w['sim_max_abs_z_discrete']:.1f} SE ({w['body_model']}, {1e3 * w['delay_s']:g} ms; the continuous closed "
        f"form: {w['sim_max_abs_z']:.1f} SE there), median {ok['sim_max_abs_z_discrete'].median():.1f} SE. Near the "
        "margin the delayed loop has a lightly damped mode at about 2.2 Hz whose band has the smallest Monte Carlo "
        "SE; there the discretised loop's IP differs from the continuous one by a few SE: most of the per-band "
        "mismatch the continuous closed form shows at 60–75 ms. What remains near the margin, a 3–8 Hz asymptote "
        "about 0.01 high, is the per-trial estimator's own bias (the mean of per-trial ratios): the IP of the "
        "trial-averaged band covariances follows the z-domain closed form (tests/test_discrete_margin.py)."
    )


def delay_report(table: pd.DataFrame, margins: pd.DataFrame) -> str:
    """The markdown section on the delay and sensory-noise study (numbers from the table)."""
    r0 = table.iloc[0]
    bodies = list(dict.fromkeys(table["body_model"]))
    sim = table[table["sim_status"] == "ok"]
    lines = [
        "## Beyond the paper: neural transmission delay and sensory noise",
        "",
        "The paper's Limitations name the neural transmission delay of feedback control and sensory noise as "
        "features its model leaves out. Here the controller is u = −K (x(t − τd) + n(t − τd)) with the motor "
        f"noise of eq. (3) unchanged, at α = {r0['alpha']:g}, β = {r0['beta']:g}, σr = {r0['sigma_r']:g} "
        "(the paper's best fit). The closed form is the band-weighted IP of Appendix 4 with the exact delay "
        "e^(−jωτd) on the feedback path and the sensory noise entering through it; crossings are interpolated "
        "between bands, differences are simulation − human, and the refit is the closed-form grid fit "
        "(least RMSE from 1.1 Hz) of β and σr with the delay in the loop.",
        "",
        "**The largest delay the LQR gain still stabilises** (smallest delay with a characteristic root on "
        "the imaginary axis; confirmed by the generalised Nyquist test):",
        "",
        *_margin_lines(table, margins),
        "",
        "**Delay** (no sensory noise):",
        "",
        *[_delay_sentence(table, b) for b in bodies],
        "",
        "**Sensory noise** (per-sample SD of q1, q2 in rad and dq1, dq2 in rad/s; for a random walk, of "
        "each step of the angles):",
        "",
        *[ln for b in bodies for ln in _sensory_sentence(table, b)],
        "",
    ]
    if not sim.empty:
        worst = sim.loc[sim["sim_max_abs_z"].idxmax()]
        lines += [
            f"**Monte Carlo check**: {len(sim)} simulated cells ({int(sim['sim_n_trials'].min())} trials "
            f"each, motor noise paired with the paper's set trial by trial). Largest deviation of the "
            f"simulated mean from the closed form at any band from 1.1 Hz: {worst['sim_max_abs_z']:.1f} SE "
            f"({worst['body_model']}, {1e3 * worst['delay_s']:g} ms, "
            f"{1e3 * (worst['delay_margin_s'] - worst['delay_s']):.1f} ms below its delay margin); median "
            f"over cells {sim['sim_max_abs_z'].median():.1f} SE.{_discrete_check(sim)}",
            "",
        ]
    first = table["delay_s"].iloc[0]
    shown = table[(table["sensory_level"] == 0) | (table["delay_s"] == first)]
    lines += [
        _TABLE_HEAD,
        *[_table_line(r) for _, r in shown.iterrows()],
        "",
        "Every delay × sensory level, with the paper-procedure refit and the simulated differences: "
        "`results/tables/delay_effect.csv`; delay margins per β: `results/tables/delay_margin.csv`; "
        "figure: `results/figures/delay_effect.*`.",
        "",
    ]
    return "\n".join(lines)


def write_delay_report(table_path, margins_path, out) -> str:
    """Rule ``delay_report``: :func:`delay_report` of the study's tables -> markdown."""
    text = delay_report(read_table(table_path), read_table(margins_path))
    with atomic_path(out) as tmp:
        tmp.write_text(text)
    return text
