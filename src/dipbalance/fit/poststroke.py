"""The post-stroke study's statistics over its recording groups: the group curves from the per-record IP
ratios, the simulated confirmations' mean curves and their RMSE beside the closed form's, and the comparisons
of the per-subject parameters between groups (within people: :func:`dipbalance.fit.recordings.paired_comparison`;
against a reference group: :func:`dipbalance.fit.recordings.effect_vs_reference`), Holm-adjusted over the table's
rows."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from ..core.inference import holm
from ..core.stats import mean_ci
from .recordings import PARAMS, effect_vs_reference, paired_comparison
from .scoring import rmse

__all__ = ["group_mean_sd", "simulated_mean_ci", "with_simulated_rmse", "comparisons"]


def group_mean_sd(ip_trials: pd.DataFrame) -> pd.DataFrame:
    """Per group and frequency: mean and SD (``ddof = 1``) of the leg-records the 3-SD rule keeps, and their
    number (the group curve of :func:`dipbalance.core.recordings.group_curve`); with an ``ip_m`` column, the mean
    and SD of the IP height in metres too (``mean_m``, ``sd_m``)."""
    kept = ip_trials[~ip_trials["excluded"].astype(bool)]
    by = kept.groupby(["group", "f_hz"], sort=False)
    out = by["ip_ratio"].agg(mean="mean", sd="std", n="count")
    if "ip_m" in kept:
        out = out.join(by["ip_m"].agg(mean_m="mean", sd_m="std"))
    return out.reset_index()


def simulated_mean_ci(simulated: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """Per group and frequency of the simulated confirmations (``simulated.parquet``): the mean of the trials
    the 3-SD rule keeps, its t-based CI (``lo``, ``hi``) and their number ``n``."""
    kept = simulated[~simulated["excluded"].astype(bool) & np.isfinite(simulated["ip_ratio"].to_numpy(float))]
    rows = []
    for (g, f), d in kept.groupby(["group", "f_hz"], sort=False):
        v = d["ip_ratio"].to_numpy(float)
        m, h = mean_ci(v, "t", confidence) if len(v) > 1 else (float(v.mean()), np.nan)
        rows.append({"group": g, "f_hz": float(f), "mean": m, "lo": m - h, "hi": m + h, "n": len(v)})
    return pd.DataFrame(rows, columns=["group", "f_hz", "mean", "lo", "hi", "n"])


def with_simulated_rmse(fits: pd.DataFrame, ip: pd.DataFrame, simulated: pd.DataFrame) -> pd.DataFrame:
    """The group fits with their simulated confirmation beside the closed form's ``rmse``: ``sim_rmse`` (the
    simulated mean curve against the group mean, over the bands), ``sim_n_trials`` (trials with every band
    finite), ``sim_pset`` (the parameter-set id simulated) and ``sim_status`` (``ok`` or the failure)."""
    means = group_mean_sd(ip).set_index(["group", "f_hz"])["mean"]
    sims = simulated_mean_ci(simulated).set_index(["group", "f_hz"])["mean"]
    extra = []
    for g in fits["group"]:
        s = simulated[simulated["group"] == g]
        ok = (s["status"] == "ok").all() and len(s) > 0
        d = (sims.get(g, pd.Series(dtype=float)) - means.get(g, pd.Series(dtype=float))).dropna()
        full = s.groupby("trial")["ip_ratio"].apply(lambda v: bool(np.isfinite(v.to_numpy(float)).all()))
        extra.append(
            {
                # the differences are aligned by frequency: their RMS is the RMSE of the two curves
                "sim_rmse": float(rmse(d.to_numpy(), np.zeros(len(d)))) if ok and len(d) else np.nan,
                "sim_n_trials": int(full.sum()),
                "sim_pset": str(s["pset"].iloc[0]) if len(s) else "",
                "sim_status": "ok" if ok else "; ".join(sorted(set(s["status"]) - {"ok"})) or "missing",
            }
        )
    return pd.concat([fits.reset_index(drop=True), pd.DataFrame(extra)], axis=1)


def _paired_rows(subjects: pd.DataFrame, a: str, b: str, rng, n_boot: int, level: float) -> list[dict]:
    wide = subjects[subjects["group"].isin([a, b])].pivot(index="subject", columns="group", values=list(PARAMS))
    wide = wide.dropna()
    rows = []
    for p in PARAMS:
        res = paired_comparison(wide[(p, a)].to_numpy(), wide[(p, b)].to_numpy(), rng, n_boot, level)
        rows.append({"comparison": "paired", "group": a, "reference": b, "parameter": p, **res})
    return rows


def _reference_rows(subjects: pd.DataFrame, ref: str, level: float) -> list[dict]:
    rows = []
    y = subjects[subjects["group"] == ref]
    for g in (n for n in subjects["group"].unique() if n != ref):
        x = subjects[subjects["group"] == g]
        for p in PARAMS:
            res = effect_vs_reference(x[p].to_numpy(), y[p].to_numpy(), alpha=1 - level)
            rows.append({"comparison": "vs_reference", "group": g, "reference": ref, "parameter": p, **res})
    return rows


def comparisons(subjects: pd.DataFrame, cmp: Mapping) -> pd.DataFrame:
    """The comparisons of ``recordings.comparison`` on the per-subject fits: the ``paired`` groups within
    people (Wilcoxon signed-rank, rank-biserial r, bootstrap CIs), every other group against ``reference``
    (Hedges' g with its CI, probability of superiority, power), one row per comparison and parameter; ``holm_p``:
    each row's p (Wilcoxon's, or the U test's) adjusted by Holm's step-down procedure over every row of the table
    (:func:`dipbalance.core.inference.holm`), the family of the study's comparisons."""
    rng = np.random.default_rng(cmp["seed"])
    rows = []
    if cmp["paired"]:
        rows += _paired_rows(subjects, *cmp["paired"], rng, cmp["n_boot"], cmp["confidence"])
    if cmp["reference"]:
        rows += _reference_rows(subjects, cmp["reference"], cmp["confidence"])
    out = pd.DataFrame(rows)
    if len(out):
        p = out["wilcoxon_p"] if "wilcoxon_p" in out else pd.Series(np.nan, index=out.index)
        out["holm_p"] = holm(p.fillna(out["mwu_p"]) if "mwu_p" in out else p)
    return out
