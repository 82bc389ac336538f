"""Closed-form fit of (beta, sigma_r) to each human group's curve and to each subject's curve, how much a
subject's fit hinges on its scoring and its trials, and the two-sample test of the fitted parameters between
groups.

A group's curve is compared with the estimator that made it (config ``human_data.<group>.estimator``, one of
the definitions of :mod:`dipbalance.core.definitions` with a closed form,
:meth:`~dipbalance.fit.model.Layout.for_estimator`):

- a ``bpf_*`` definition (``bpf_pca``: the band-pass method of eqs. 9-10, the paper's, and its Boehm 2019 curve):
  the band-weighted closed form of App. 4 (:func:`dipbalance.core.closed_form.band_weights`) at the analysis
  band centres;
- a ``cpsd_*`` definition (``cpsd_pca``: the co-spectral method, dos Santos 2017 as processed by Shiozawa et al.
  2024): the closed form at the spectral bins weighted by the Hann window's spectral kernel at the Welch
  settings (:func:`dipbalance.core.closed_form.welch_weights`: the expectation of a Welch estimate, with the
  window's leakage; :func:`dipbalance.fit.model.pointwise_weights` is the co-spectrum at the bins themselves).

:func:`curve_model` is that closed form (:class:`~dipbalance.fit.model.CurveModel`) for the group's body
model, divided by the group's CoM height (the height the source divided by; default the body model's
upright CoM height). The goodness of fit is the RMSE over the frequencies of config ``fit.scoring`` (from
``fit.rmse_f_min`` by default, as the body-model fit; or all of them). :func:`fit_curves` fits any number of
curves on one (beta, sigma_r) grid with the engine (:mod:`dipbalance.fit.engine`: one grid search for all
curves, then each optimum refined off the grid); :func:`group_fit` and :func:`subject_fits` are rules
group_fit's and subject_fits' fits; :func:`subject_sensitivity` the grid optimum of each subject under each
scoring (:func:`dipbalance.fit.scoring.scorings`) and the exact bootstrap over its trials;
:func:`two_sample_test` compares the per-subject parameters of two groups.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from itertools import combinations_with_replacement

import numpy as np
import pandas as pd
from scipy import stats

from ..core.bands import CROSS_SPECTRAL
from ..core.model import BodyParams, body_from_config
from ..core.study import pset_id
from .controller import LQR
from .engine import FitProblem, Interval, Profile, grid_limits, grid_search, profile_interval, refine, refit_replicates
from .grid import grid_values
from .model import CurveModel, FitGrid, Layout, ModelSettings
from .scoring import Scoring, effect_wording, group_effects, objective, rmse, scorings

__all__ = [
    "AMBIGUOUS_REL",
    "REFINEMENT",
    "HumanGroup",
    "GroupFitSettings",
    "curve_model",
    "fit_curves",
    "near_optimal",
    "rounded",
    "group_fit",
    "scoring_variants",
    "fit_scored",
    "subject_trials",
    "bootstrap_over_trials",
    "subject_sensitivity",
    "subject_fits",
    "subject_curves",
    "confirmation",
    "two_sample_test",
    "compare_groups",
    "group_fit_row",
    "group_fit_curves",
    "SUBJECT_COLUMNS",
    "GROUP_FIT_COLUMNS",
    "SUBJECT_FIT_COLUMNS",
    "TEST_COLUMNS",
]

#: Columns of :func:`fit_curves`, in order.
SUBJECT_COLUMNS = [
    "beta",
    "sigma_r",
    "rmse",
    "n_bins",
    "beta_grid",
    "sigma_r_grid",
    "rmse_grid",
    "at_bound",
    "beta_other_side",
    "sigma_r_other_side",
    "rmse_other_side",
]
#: The scoring variants of the group and subject fits (:func:`dipbalance.fit.scoring.scorings`).
SCORING_NAMES = tuple(s.name for s in scorings(0.0))
#: The columns of each scoring's grid optimum in the group and subject tables.
SCORING_COLUMNS = [f"{k}_{v}" for v in SCORING_NAMES for k in ("beta", "sigma_r", "censored")]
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
    *SCORING_COLUMNS,
]
#: Columns of ``results/tables/subject_fits.csv``: the fit, then its sensitivity (the grid optimum under each
#: scoring, censored = on a grid limit; the exact bootstrap over the subject's trials; the profile range of beta
#: with the objective within AMBIGUOUS_REL of its minimum).
SUBJECT_FIT_COLUMNS = [
    "group",
    "subject",
    *SUBJECT_COLUMNS[:4],
    "n_trials",
    *SUBJECT_COLUMNS[4:],
    *SCORING_COLUMNS,
    "beta_boot_low",
    "beta_boot_high",
    "share_boot_above",
    "beta_profile_low",
    "beta_profile_high",
]
#: Columns of :func:`compare_groups`, in order.
TEST_COLUMNS = [
    "parameter",
    "group_a",
    "group_b",
    "n_a",
    "n_b",
    "median_a",
    "median_b",
    "q25_a",
    "q75_a",
    "q25_b",
    "q75_b",
    "at_bound_a",
    "at_bound_b",
    "shapiro_w_a",
    "shapiro_p_a",
    "shapiro_w_b",
    "shapiro_p_b",
    "levene_w",
    "levene_p",
    "welch_t",
    "welch_df",
    "welch_p",
    "gmean_ratio",
    "gmean_ratio_ci95_low",
    "gmean_ratio_ci95_high",
    "mwu_u",
    "mwu_p",
    "prob_superiority",
    "test",
    "statistic",
    "p_value",
    "reason",
    "ratio",
    "ratio_low",
    "ratio_high",
    "auc",
    "mwu_power",
    "share_a",
    "share_b",
    "share_diff",
    "share_diff_low",
    "share_diff_high",
    "fisher_p",
    "fisher_power",
    "low_mode_ratio",
    "low_mode_ratio_low",
    "low_mode_ratio_high",
    "n_censored_a",
    "n_censored_b",
    "median_uncensored_a",
    "median_uncensored_b",
    "wording",
]


#: Near-optimal: an RMSE within this fraction of the minimum (the ranges ``*_near_*`` of the group fits and
#: ``beta_profile_*`` of the subject fits; a subject whose best fit on the other side of beta = 1 is this close
#: is counted as undecided).
AMBIGUOUS_REL = 0.05
#: The group and subject optima off the grid: sigma_r profiled on a 49-point log scan of the grid's range
#: (then to 1e-5 in log sigma_r, kept only where lower), log beta to 1e-4 between the grid neighbours of the
#: grid optimum; the grid optimum kept where the refined one is not lower.
REFINEMENT = Profile(n_sigma=49, sigma_xatol=1e-5, beta_xatol=1e-4, guarded=True)


# ============================================================================ the fit of a group
@dataclass(frozen=True)
class HumanGroup:
    """A human group of config ``human_data``: its name, body model, estimator and the CoM height its source
    divided by (None: the body model's upright CoM height)."""

    name: str
    body: BodyParams
    estimator: str
    com_height: float | None

    @classmethod
    def from_config(cls, name: str, spec: Mapping, body_spec: Mapping) -> HumanGroup:
        """From ``human_data.<name>`` (``body_model``, ``estimator``, optional ``com_height``) and the body
        model's entry ``body_spec``."""
        return cls(name, body_from_config(spec["body_model"], body_spec), spec["estimator"], spec.get("com_height"))


@dataclass(frozen=True)
class GroupFitSettings:
    """The group and subject fits of config ``fit``: ``alpha``, the grid ``fit.groups`` (:func:`grid_values`;
    the validated config has it, from ``fit.beta`` / ``fit.sigma_r`` if not given), ``refine``, the objective
    (``scoring``, :func:`~dipbalance.fit.scoring.objective`) and ``rmse_f_min`` (of the other scorings)."""

    alpha: float
    grid: FitGrid
    refine: bool
    scoring: Scoring
    rmse_f_min: float

    @classmethod
    def from_config(cls, fit: Mapping) -> GroupFitSettings:
        g = fit["groups"]
        grid = FitGrid(grid_values(g["beta"]), grid_values(g["sigma_r"]))
        f_min = float(fit["rmse_f_min"])
        return cls(float(fit["alpha"]), grid, bool(fit["refine"]), objective(fit["scoring"], f_min), f_min)


def curve_model(group: HumanGroup, alpha: float, model: ModelSettings) -> CurveModel:
    """The :class:`~dipbalance.fit.model.CurveModel` of a group made with its estimator (a ``bpf_*``
    definition: band-weighted at the band centres of ``model.bands`` for records at ``model.fs`` Hz; a
    ``cpsd_*`` one: at the bins of ``model.spectral``, weighted by its Welch window's kernel): LQR at ``alpha``
    with ``model.Q``, divided by the group's CoM height."""
    layout = Layout.for_estimator(group.estimator, model.fs, model.bands, model.spectral)
    return CurveModel(group.body, LQR(alpha, model.Q), layout, group.com_height)


def _other_side(E_i: np.ndarray, betas, sigma_rs, beta: float, split: float) -> tuple[float, float, float]:
    """The best grid point with beta on the other side of ``split`` than ``beta`` (NaN if none)."""
    other = betas > split if beta <= split else betas <= split
    if not other.any():
        return float("nan"), float("nan"), float("nan")
    sub = np.where(other[:, None], E_i, np.inf)
    ib, js = np.unravel_index(int(np.argmin(sub)), sub.shape)
    return float(betas[ib]), float(sigma_rs[js]), float(E_i[ib, js])


def fit_curves(problem: FitProblem, refine_off_grid: bool = True, beta_split: float = 1.0):
    """Fit (beta, sigma_r) to each of the problem's curves (``(n_curves, n_f)``): the grid optimum of
    :func:`~dipbalance.fit.engine.grid_search`, then optionally refined off the grid (:data:`REFINEMENT`).

    Returns
    -------
    fits : pandas.DataFrame
        One row per curve, :data:`SUBJECT_COLUMNS` (``*_grid``: the grid optimum; ``beta``,
        ``sigma_r``, ``rmse``: the refined one, or the grid one without ``refine_off_grid``; ``n_bins``: the
        bins scored; ``at_bound``: which grid limits the optimum lies on, e.g. ``"beta_max"``, empty if none;
        ``*_other_side``: the best grid point with beta on the other side of ``beta_split``, 1 by default:
        ankle torque cheaper than hip torque in eq. 7 for beta < 1, dearer for beta > 1; the RMSE can have a
        minimum on each side).
    rmse : ndarray, shape (n_curves, n_beta, n_sigma)
        The RMSE grid.
    """
    g = problem.grid
    betas, sigma_rs = g.values("beta"), g.values("sigma_r")
    search = grid_search(problem)
    rows = []
    for i, y in enumerate(problem.curves):
        start = search.best(i)
        best = refine(problem, y, start, REFINEMENT) if refine_off_grid else start
        alt = _other_side(search.rmse[i], betas, sigma_rs, best["beta"], beta_split)
        rows.append(
            {
                **best,
                "n_bins": int((problem.scoring.bin_weights(problem.f, y) > 0).sum()),
                "beta_grid": start["beta"],
                "sigma_r_grid": start["sigma_r"],
                "rmse_grid": start["rmse"],
                "at_bound": grid_limits(best, g),
                "beta_other_side": alt[0],
                "sigma_r_other_side": alt[1],
                "rmse_other_side": alt[2],
            }
        )
    return pd.DataFrame(rows, columns=SUBJECT_COLUMNS), search.rmse


def near_optimal(E: np.ndarray, grid: FitGrid, rel: float = AMBIGUOUS_REL) -> dict:
    """Range of the grid's beta and sigma_r values whose RMSE (one curve's grid ``E``, ``(n_beta, n_sigma)``)
    is within ``rel`` of its minimum (:func:`~dipbalance.fit.engine.profile_interval`): how well the curve
    determines each parameter."""
    out = {"rel": float(rel)}
    for name in ("beta", "sigma_r"):
        p = profile_interval(E, grid, name, Interval("relative", rel=rel))
        out[name] = [p["lo"], p["hi"]]
    return out


def rounded(opt: Mapping, problem: FitProblem, curve, digits: int = 3) -> dict:
    """The optimum with beta and sigma_r rounded to ``digits`` significant digits (short set ids,
    as the grid's), its RMSE against ``curve`` recomputed there, and its set id for the model's body."""
    b, s = (float(f"{float(opt[k]):.{digits}g}") for k in ("beta", "sigma_r"))
    r = float(problem.score(problem.model.ratio(b, [s]), np.asarray(curve, dtype=float))[0])
    return {"beta": b, "sigma_r": s, "rmse": r, "pset": pset_id(problem.model.body.name, problem.model.alpha, b, s)}


def _floats(v) -> list[float]:
    return [float(x) for x in np.ravel(v)]


def _grid_table(name: str, problem: FitProblem, E) -> pd.DataFrame:
    g, m = problem.grid, problem.model
    bb, ss = np.repeat(g.values("beta"), len(g.sigma_r)), np.tile(g.values("sigma_r"), len(g.beta))
    body = m.body.name
    return pd.DataFrame(
        {
            "group": name,
            "body_model": body,
            "alpha": m.alpha,
            "beta": bb,
            "sigma_r": ss,
            "rmse": np.ravel(E),
            "pset": [pset_id(body, m.alpha, b, s) for b, s in zip(bb, ss)],
        }
    )


def group_fit(group: HumanGroup, problem: FitProblem, settings: GroupFitSettings, sd=None):
    """Rule group_fit's fit of one group's curve (the problem's one curve, ``(1, n_f)``): the grid table (one
    row per (beta, sigma_r): ``rmse``, ``pset``) and a dict with ``grid_optimum``, ``refined`` (off the grid if
    ``settings.refine``), ``optimum`` (the refined one rounded to 3 significant digits, with its ``pset`` id:
    the set the workflow simulates), ``at_bound``, ``near_optimal``, ``scorings`` (:func:`scoring_variants`;
    ``sd``: the curve's SD across subjects, if known) and ``curves`` (frequencies, human, model at
    ``optimum``)."""
    m, human = problem.model, problem.curves[0]
    fits, E = fit_curves(problem, settings.refine)
    best = fits.iloc[0]
    opt = rounded(best, problem, human)
    out = {
        "group": group.name,
        "body_model": m.body.name,
        "estimator": group.estimator,
        "com_height_m": m.height,
        "body_com_height_m": m.body.com_height_upright,
        "alpha": m.alpha,
        "scoring": problem.scoring.name,
        "scoring_f_min_hz": problem.scoring.floor,
        "n_bins": int(best["n_bins"]),
        "grid": {
            "beta": _floats(problem.grid.beta),
            "sigma_r": _floats(problem.grid.sigma_r),
            "refine": settings.refine,
        },
        "grid_optimum": {k: float(best[f"{k}_grid"]) for k in ("beta", "sigma_r", "rmse")},
        "refined": {k: float(best[k]) for k in ("beta", "sigma_r", "rmse")},
        "optimum": opt,
        "at_bound": str(best["at_bound"]),
        "near_optimal": near_optimal(E[0], problem.grid, AMBIGUOUS_REL),
        "scorings": scoring_variants(problem, sd, settings.rmse_f_min),
        "curves": {
            "f_hz": _floats(m.f),
            "human": _floats(human),
            "model": _floats(m.ratio(opt["beta"], [opt["sigma_r"]])[0]),
        },
    }
    return _grid_table(group.name, problem, E[0]), out


def scoring_variants(problem: FitProblem, sd, rmse_f_min: float) -> dict:
    """The group curve's grid optimum under each scoring (1/SE^2: ``sd``, the curve's SD across subjects,
    proportional to the SE; none without it)."""
    out = {}
    for sc in scorings(rmse_f_min):
        if sc.weights == "inverse_variance" and sd is None:
            out[sc.name] = {"beta": None, "sigma_r": None, "score": None, "censored": None, "at_bound": "no SE"}
            continue
        p = replace(problem, scoring=sc, se=None if sd is None else np.asarray(sd, dtype=float)[None])
        r = fit_scored(p).iloc[0]
        out[sc.name] = {k: (bool(r[k]) if k == "censored" else r[k]) for k in ("beta", "sigma_r", "score", "censored")}
        out[sc.name]["at_bound"] = str(r["at_bound"])
    return out


def confirmation(summary: pd.DataFrame, opt: Mapping, com_height: str) -> dict:
    """The simulated optimum of a group fit (``opt``: its ``optimum.json``) from the set's ``summary.parquet``
    (a ``bpf_*`` group) or ``spectral.parquet`` (a ``cpsd_*`` one: the mean of the per-trial values, as the
    human curves): its IP / (the group's CoM height) per frequency (``f``, ``mean``, ``lo``, ``hi``), ``status``,
    ``n_trials`` and ``rmse`` against the human curve over the bins the fit scored. ``com_height``: config
    ``analysis.com_height``, what the filter summary's IP/CoM was divided by (``upright`` or ``trial_mean``)."""
    col = "f_center_hz" if "f_center_hz" in summary.columns else "f_hz"
    df = summary.sort_values(col)
    status = str(df["status"].iloc[0])
    if opt["estimator"] in CROSS_SPECTRAL:
        height = float(df["com_height_m"].mean())
    else:
        height = float(df["com_z_mean"].iloc[0]) if com_height == "trial_mean" else float(opt["body_com_height_m"])
    scale = height / float(opt["com_height_m"])
    mean, lo, hi = (df[c].to_numpy(float) * scale for c in ("ip_ratio_mean", "ip_ratio_ci95_low", "ip_ratio_ci95_high"))
    f = np.asarray(opt["curves"]["f_hz"], dtype=float)
    human = np.where(f >= opt["scoring_f_min_hz"] - 1e-9, np.asarray(opt["curves"]["human"], dtype=float), np.nan)
    ok = status == "ok" and len(mean) == len(human)
    return {
        "f": df[col].to_numpy(float),
        "mean": mean,
        "lo": lo,
        "hi": hi,
        "status": status,
        "n_trials": int(df["n_trials"].min()) if status == "ok" else 0,
        "rmse": float(rmse(mean, human, np.isfinite(mean).astype(float))) if ok else float("nan"),
    }


def group_fit_row(name: str, opt: Mapping, sim: Mapping) -> dict:
    """A row of ``group_fits.csv`` (:data:`GROUP_FIT_COLUMNS`): the group fit ``opt`` (its ``optimum.json``) and
    its simulated confirmation ``sim`` (:func:`confirmation`)."""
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


def group_fit_curves(name: str, opt: Mapping, sim: Mapping, human_table: pd.DataFrame) -> pd.DataFrame:
    """The curves of a group fit's figure: ``kind`` human (± its SD where ``human_table`` has one), model (the
    closed form at the optimum) and simulation (its mean and 95 % CI), column ``group`` = ``name``."""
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


# ============================================================================ subjects
def fit_scored(problem: FitProblem, split: float = 1.0) -> pd.DataFrame:
    """Each of the problem's curves' grid optimum under its scoring: ``beta``, ``sigma_r``, ``score``,
    ``at_bound`` (the grid limits it lies on), ``censored`` (on a limit: the true optimum may lie beyond),
    ``above_split``."""
    search = grid_search(problem)
    rows = []
    for i in range(len(search.rmse)):
        best = search.best(i)
        bound = grid_limits(best, problem.grid)
        rows.append(
            {
                "scoring": problem.scoring.name,
                "beta": best["beta"],
                "sigma_r": best["sigma_r"],
                "score": best["rmse"],
                "at_bound": bound,
                "censored": bool(bound),
                "above_split": best["beta"] > split,
            }
        )
    return pd.DataFrame(rows)


def subject_trials(trials: pd.DataFrame, freqs) -> dict[int, np.ndarray]:
    """Subject -> its single-trial curves, shape (n_trials, n_f) (NaN where a trial has no value)."""
    freqs = np.asarray(freqs, dtype=float)
    df = trials.assign(k=np.searchsorted(freqs, trials["f_hz"].to_numpy(float) - 1e-9))
    out = {}
    for subj, g in df.groupby("subject", sort=True):
        wide = g.pivot_table(index="trial", columns="k", values="ip_ratio", aggfunc="mean")
        out[int(subj)] = wide.reindex(columns=range(len(freqs))).to_numpy(float)
    return out


def _multisets(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every multiset of ``n`` draws from ``n`` trials as counts (m, n), and its bootstrap probability."""
    combos = list(combinations_with_replacement(range(n), n))
    counts = np.zeros((len(combos), n))
    for i, c in enumerate(combos):
        np.add.at(counts[i], list(c), 1)
    logp = math.lgamma(n + 1) - np.sum([[math.lgamma(k + 1) for k in row] for row in counts], axis=1) - n * math.log(n)
    p = np.exp(logp)
    return counts, p / p.sum()


def bootstrap_over_trials(problem: FitProblem, trials: np.ndarray, split: float = 1.0) -> dict:
    """The exact bootstrap of one subject's fit over its trials (every multiset of its ``n`` trials,
    weighted by its multinomial probability; n <= 7), each resampled curve refitted on the problem's grid
    under its scoring (:func:`~dipbalance.fit.engine.refit_replicates`): the 2.5 and 97.5 % points of beta
    and the probability that the refitted beta lies above ``split``."""
    x = np.asarray(trials, dtype=float)
    n = x.shape[0]
    if n < 2 or n > 7:
        return {"beta_boot_low": math.nan, "beta_boot_high": math.nan, "share_boot_above": math.nan}
    counts, prob = _multisets(n)
    ok = np.isfinite(x)
    num = counts @ np.where(ok, x, 0.0)
    den = counts @ ok.astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        curves = np.where(den > 0, num / den, np.nan)
    b = refit_replicates(problem, curves)[:, 0]
    order = np.argsort(b)
    cdf = np.cumsum(prob[order])
    q = lambda p: float(b[order][min(int(np.searchsorted(cdf, p)), len(b) - 1)])  # noqa: E731
    return {
        "beta_boot_low": q(0.025),
        "beta_boot_high": q(0.975),
        "share_boot_above": min(1.0, float(prob[b > split].sum())),
    }


def subject_sensitivity(problem: FitProblem, trials: list, rmse_f_min: float, split: float = 1.0) -> pd.DataFrame:
    """Per subject (``trials``: its single-trial curves, (n_trials, n_f), in the order of the fits): the grid
    optimum under each of :func:`~dipbalance.fit.scoring.scorings` (``beta_<scoring>``, ``sigma_r_<scoring>``,
    ``censored_<scoring>``), the per-bin SE for 1/SE^2 being the SD across the subject's trials / sqrt(n);
    and the exact bootstrap over its trials of the fit under the problem's scoring (the fits' objective,
    config ``fit.scoring``; :func:`bootstrap_over_trials`)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        curves = np.vstack([np.nanmean(t, axis=0) for t in trials])
        n = np.vstack([np.isfinite(t).sum(axis=0) for t in trials])
        se = np.vstack([np.nanstd(t, axis=0, ddof=1) for t in trials]) / np.sqrt(n)
    out = pd.DataFrame(index=range(len(trials)))
    for sc in scorings(rmse_f_min):
        f = fit_scored(replace(problem, curves=curves, scoring=sc, se=se), split)
        out[f"beta_{sc.name}"] = f["beta"].to_numpy()
        out[f"sigma_r_{sc.name}"] = f["sigma_r"].to_numpy()
        out[f"censored_{sc.name}"] = f["censored"].to_numpy()
    boot = [bootstrap_over_trials(problem, t, split) for t in trials]
    return pd.concat([out, pd.DataFrame(boot, index=out.index)], axis=1)


def subject_fits(problem: FitProblem, trials: list, settings: GroupFitSettings) -> pd.DataFrame:
    """Rule subject_fits' fits of one group's subjects (the problem's curves: each subject's mean curve;
    ``trials``: each subject's single-trial curves): :func:`fit_curves`, :func:`subject_sensitivity` and the
    profile range of beta with the RMSE within :data:`AMBIGUOUS_REL` of its minimum (``beta_profile_low``,
    ``beta_profile_high``)."""
    fits, E = fit_curves(problem, settings.refine)
    sens = subject_sensitivity(problem, trials, settings.rmse_f_min)
    prof = [near_optimal(e, problem.grid, AMBIGUOUS_REL)["beta"] for e in E]
    sens = sens.assign(beta_profile_low=[p[0] for p in prof], beta_profile_high=[p[1] for p in prof])
    return pd.concat([fits, sens], axis=1)


def subject_curves(trials: pd.DataFrame, freqs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each subject's mean curve over its trials (NaN values left out of the mean).

    Parameters
    ----------
    trials : pandas.DataFrame
        Columns ``subject, trial, f_hz, ip_ratio`` (:func:`dipbalance.io.read_human_subjects`).
    freqs : array_like
        The frequencies of the curves, in order.

    Returns
    -------
    subjects : ndarray of int, shape (n,)
    curves : ndarray, shape (n, n_f)
        NaN where a subject has no value in any trial.
    n_trials : ndarray of int, shape (n,)
    """
    freqs = np.asarray(freqs, dtype=float)
    df = trials.assign(k=np.searchsorted(freqs, trials["f_hz"].to_numpy(float) - 1e-9))
    mean = df.groupby(["subject", "k"])["ip_ratio"].mean().unstack("k").reindex(columns=range(len(freqs)))
    n = df.groupby("subject")["trial"].nunique().reindex(mean.index)
    return mean.index.to_numpy(int), mean.to_numpy(float), n.to_numpy(int)


# ============================================================================ between-group test
def _reason(parameter: str, sw_a, sw_b, lev, names) -> str:
    return (
        "no normality pre-test chooses the test: the two-sided Mann-Whitney U test (rank-based), with the "
        f"Hodges-Lehmann ratio of {parameter} and its 95 % CI as the effect; for reference only, Shapiro-Wilk on "
        f"log {parameter}: p = {sw_a.pvalue:.3g} ({names[0]}), {sw_b.pvalue:.3g} ({names[1]}); Levene "
        f"(median-centred) on log {parameter}: p = {lev.pvalue:.3g} (unequal spreads: U tests stochastic "
        "dominance rather than a pure shift)"
    )


def two_sample_test(a, b, parameter: str = "beta", names=("a", "b"), alpha: float = 0.05) -> dict:
    """Two-sample comparison of a positive parameter between two groups of subjects.

    Assumptions checked on the log values (the parameters are ratios, fitted on a log grid):
    Shapiro-Wilk per group and Levene's test (median-centred, Brown-Forsythe). Both tests are
    computed: Welch's t-test on the logs (``welch_*``; ``gmean_ratio`` = ratio of geometric means
    a / b and its 95 % CI) and the two-sided Mann-Whitney U test (``mwu_*``; ``prob_superiority`` =
    P(a > b) + P(a = b) / 2 = U / (n_a n_b)). No pre-test chooses between them: ``test``,
    ``statistic`` and ``p_value`` are Mann-Whitney's (the per-subject estimates can be bimodal and
    censored at a grid limit, which no normal model describes); ``reason`` says so. ``alpha``: unused,
    kept for callers.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    la, lb = np.log(a), np.log(b)
    sw_a, sw_b = stats.shapiro(la), stats.shapiro(lb)
    lev = stats.levene(la, lb, center="median")
    welch = stats.ttest_ind(la, lb, equal_var=False)
    ci = welch.confidence_interval(0.95)
    mwu = stats.mannwhitneyu(a, b, alternative="two-sided")
    test, reason = "mann_whitney_u", _reason(parameter, sw_a, sw_b, lev, names)
    chosen = (float(mwu.statistic), float(mwu.pvalue))
    return {
        "shapiro_w_a": float(sw_a.statistic),
        "shapiro_p_a": float(sw_a.pvalue),
        "shapiro_w_b": float(sw_b.statistic),
        "shapiro_p_b": float(sw_b.pvalue),
        "levene_w": float(lev.statistic),
        "levene_p": float(lev.pvalue),
        "welch_t": float(welch.statistic),
        "welch_df": float(welch.df),
        "welch_p": float(welch.pvalue),
        "gmean_ratio": float(np.exp(la.mean() - lb.mean())),
        "gmean_ratio_ci95_low": float(np.exp(ci.low)),
        "gmean_ratio_ci95_high": float(np.exp(ci.high)),
        "mwu_u": float(mwu.statistic),
        "mwu_p": float(mwu.pvalue),
        "prob_superiority": float(mwu.statistic) / (len(a) * len(b)),
        "test": test,
        "statistic": chosen[0],
        "p_value": chosen[1],
        "reason": reason,
    }


def compare_groups(fits: pd.DataFrame, parameters=("beta", "sigma_r"), alpha: float = 0.05) -> pd.DataFrame:
    """:func:`two_sample_test` of every parameter for every pair of groups in ``fits`` (columns
    ``group``, the parameters and ``at_bound``), in order of first appearance, with the effect sizes, CIs
    and powers of :func:`dipbalance.fit.scoring.group_effects` (split at 1), the censored counts (on a grid
    limit of the parameter), the medians of the uncensored values and the ``wording`` the evidence allows;
    :data:`TEST_COLUMNS`."""
    groups = list(dict.fromkeys(fits["group"].astype(str)))
    rows = []
    for i, ga in enumerate(groups):
        for gb in groups[i + 1 :]:
            A, B = fits[fits["group"] == ga], fits[fits["group"] == gb]
            for p in parameters:
                x, y = A[p].to_numpy(float), B[p].to_numpy(float)
                qa, qb = np.percentile(x, [25, 75]), np.percentile(y, [25, 75])
                rows.append(
                    {
                        "parameter": p,
                        "group_a": ga,
                        "group_b": gb,
                        "n_a": len(x),
                        "n_b": len(y),
                        "median_a": float(np.median(x)),
                        "median_b": float(np.median(y)),
                        "q25_a": qa[0],
                        "q75_a": qa[1],
                        "q25_b": qb[0],
                        "q75_b": qb[1],
                        "at_bound_a": int(A["at_bound"].str.contains(p).sum()),
                        "at_bound_b": int(B["at_bound"].str.contains(p).sum()),
                        **two_sample_test(x, y, p, (ga, gb), alpha),
                        **_effects(x, y, A["at_bound"].str.contains(p), B["at_bound"].str.contains(p), alpha),
                    }
                )
    return pd.DataFrame(rows, columns=TEST_COLUMNS)


def _effects(x, y, cens_a, cens_b, level: float) -> dict:
    e = group_effects(x, y, 1.0, level)
    ca, cb = np.asarray(cens_a, dtype=bool), np.asarray(cens_b, dtype=bool)
    p = stats.mannwhitneyu(x, y, alternative="two-sided").pvalue
    words = effect_wording(float(p), e["mwu_power"], (e["ratio_low"], e["ratio_high"]), 1.0, level)
    share = effect_wording(e["fisher_p"], e["fisher_power"], (e["share_diff_low"], e["share_diff_high"]), 0.0, level)
    return {
        **e,
        "n_censored_a": int(ca.sum()),
        "n_censored_b": int(cb.sum()),
        "median_uncensored_a": float(np.median(x[~ca])) if (~ca).any() else math.nan,
        "median_uncensored_b": float(np.median(y[~cb])) if (~cb).any() else math.nan,
        "wording": f"locations {words}; shares above 1 {share}",
    }
