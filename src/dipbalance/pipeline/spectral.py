"""Rules ``spectral`` and ``spectral_tables``: the co-spectral IP (:mod:`dipbalance.core.spectral`) of every
trial of a set, and the study table of it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ..core.bands import SpectralSettings
from ..core.model import BodyParams
from ..core.spectral import spectral_ip
from ..core.stats import band_stats
from ..core.study import PSET_COLUMNS
from ..io import read_json, read_table, read_trial_columns, read_trial_metadata, write_table
from .analysis import RATIO_STATS, _common_rate, _failed_tables, _heights, ratio_stats
from .job import Job

__all__ = ["SPECTRAL_STATS", "SPECTRAL_TRIAL_COLUMNS", "analyse_set_spectral", "build_spectral_table"]


#: Statistics columns of ``spectral.parquet`` (one row per bin): the IP of the pooled spectra, the per-trial
#: statistics, and the goodness of fit of the estimator's definition (of the pooled spectra; mean of the trials').
SPECTRAL_STATS = [
    "n_trials",
    "ip_ratio_pooled",
    *RATIO_STATS,
    "ip_m_pooled",
    "com_height_m",
    "gof_pooled",
    "gof_mean",
]


#: Columns of ``spectral_trials.parquet`` (one row per trial and bin).
SPECTRAL_TRIAL_COLUMNS = [*PSET_COLUMNS, "estimator", "trial", "f_hz", "ip_m", "ip_ratio", "com_height_m", "gof"]


def analyse_set_spectral(job: Job) -> None:
    """Rule ``spectral``: co-spectral IP (:mod:`dipbalance.core.spectral`) of every trial of one set, and per
    bin, by the cross-spectral definition ``analysis.spectral.estimator`` (``params.analysis``).

    ``input.trials[k]``: trial ``k`` of the set of ``input.gains``, simulated under the ``base_seed`` of
    ``params.simulation`` (:func:`~dipbalance.io.read_trial_metadata` refuses another set's, trial's or seed's
    file). Writes ``output.trials`` (:data:`SPECTRAL_TRIAL_COLUMNS`: ``ip_m``, ``ip_ratio``, ``gof`` per trial
    and bin) and ``output.summary`` (one row per bin, ``estimator`` and :data:`SPECTRAL_STATS`): the IP of the
    trial-averaged cross-spectra (``*_pooled``) and the mean, SD, CI and t-test against 1 of the per-trial
    values, each divided by the CoM height of ``analysis.com_height``, and the goodness of fit.
    """
    trial_paths, analysis = job.input.trials, job.params.analysis
    g = read_json(job.input.gains)
    base = {**{k: g[k] for k in PSET_COLUMNS}, "estimator": analysis["spectral"]["estimator"]}
    settings = SpectralSettings.from_config(analysis["spectral"])
    metas = read_trial_metadata(trial_paths, g["pset"], job.params.simulation["base_seed"])
    failed = [m for m in metas if m.get("status") != "ok"]
    if failed:
        _, summary = _failed_tables(base, settings.bins(), failed, len(metas), SPECTRAL_STATS, "f_hz")
        trials = pd.DataFrame(columns=SPECTRAL_TRIAL_COLUMNS)
    else:
        fs = _common_rate(metas, g["pset"])
        data = [read_trial_columns(p, ("cop", "theta_f", "com_z")) for p in trial_paths]
        cols = {c: np.stack([d[c] for d in data]) for c in ("cop", "theta_f", "com_z")}
        h = _heights(analysis, cols["com_z"], BodyParams.from_dict(g["body"]).com_height_upright)
        trials, summary = _set_tables(base, [int(m["trial"]) for m in metas], cols, fs, h, analysis)
    write_table(trials, job.output.trials)
    write_table(summary, job.output.summary)


def _set_tables(base: Mapping, ids: Sequence[int], cols: Mapping, fs: float, h: np.ndarray, analysis: Mapping):
    """The trials and summary tables of one set's co-spectral estimate (``h``: each trial's CoM height)."""
    settings = SpectralSettings.from_config(analysis["spectral"])
    f, est = spectral_ip(cols["theta_f"], cols["cop"], fs, settings, base["estimator"])
    ip_t, ip_p = est.records.ip, est.pooled.ip
    nb = len(f)
    trials = pd.DataFrame(
        {
            **{k: [v] * (len(ids) * nb) for k, v in base.items()},
            "trial": np.repeat(ids, nb),
            "f_hz": np.tile(f, len(ids)),
            "ip_m": ip_t.ravel(),
            "ip_ratio": (ip_t / h[:, None]).ravel(),
            "com_height_m": np.repeat(h, nb),
            "gof": est.records.gof.ravel(),
        }
    )
    st = band_stats(ip_t / h[:, None], 1.0, None, analysis["confidence"])
    summary = pd.DataFrame(
        {
            **base,
            "f_hz": f,
            "n_trials": st.n,
            "ip_ratio_pooled": ip_p / h.mean(),
            **ratio_stats(st),
            "ip_m_pooled": ip_p,
            "com_height_m": float(h.mean()),
            "gof_pooled": est.pooled.gof,
            "gof_mean": est.records.gof.mean(axis=0),
            "status": "ok",
        }
    )
    return trials[SPECTRAL_TRIAL_COLUMNS], summary


def build_spectral_table(job: Job) -> None:
    """Rule ``spectral_tables``: the per-set co-spectral summaries ``input.summaries`` concatenated
    (``output.csv``, ``output.parquet``: ``results/tables/spectral_summary.*``)."""
    summ = pd.concat([read_table(p) for p in job.input.summaries], ignore_index=True)
    write_table(summ, job.output.csv)
    write_table(summ, job.output.parquet)
