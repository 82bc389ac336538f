"""Rules ``ip`` and ``tables``: band-wise IP of every trial of a set, and the study tables.

The co-spectral estimator's stage is :mod:`dipbalance.pipeline.spectral`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ..core.bands import band_centers
from ..core.errors import ArtifactError
from ..core.ip import IPSettings, estimate_ip
from ..core.model import BodyParams
from ..core.stats import band_stats, compare_curve
from ..core.study import PSET_COLUMNS
from ..io import read_human_curve, read_json, read_table, read_trial_columns, read_trial_metadata, write_table
from .job import Job

__all__ = [
    "BAND_COLUMNS",
    "SUMMARY_STATS",
    "RATIO_STATS",
    "ratio_stats",
    "analyse_set",
    "set_tables",
    "build_tables",
]

#: Columns of ``bands.parquet`` (one row per trial and band).
BAND_COLUMNS = [*PSET_COLUMNS, "trial", "f_center_hz", "ip_m", "ip_ratio", "com_height_m"]
#: Statistics columns of ``summary.parquet`` (one row per band).
#: The per-band statistics of the IP ratio (:func:`ratio_stats`), shared with the co-spectral summary.
RATIO_STATS = ["ip_ratio_mean", "ip_ratio_sd", "ip_ratio_ci95_low", "ip_ratio_ci95_high", "t_stat", "p_value"]
SUMMARY_STATS = [
    "n_trials",
    *RATIO_STATS,
    "ip_m_mean",
    "com_z_mean",
    "com_z_min",
    "com_z_max",
]


def analyse_set(job: Job) -> None:
    """Rule ``ip``: band-wise IP of every trial of one set, and per-band statistics (eqs. 9-10).

    ``input.trials[k]``: trial ``k`` of the set of ``input.gains``, simulated under the ``base_seed`` of
    ``params.simulation``; a file that records another set, trial or seed is refused
    (:func:`~dipbalance.io.read_trial_metadata`). ``params.analysis``: the config's ``analysis`` mapping (band
    layout, filter, window, ``com_height`` = ``upright`` | ``trial_mean``, ``outlier_sd``, ``confidence``).
    Writes ``output.bands`` (one row per trial x band, :data:`BAND_COLUMNS`) and ``output.summary`` (one row per
    band), with ``threads`` workers. A set with a failed trial gets zero-row bands and a summary whose
    ``status`` names the failure.
    """
    trial_paths, settings = job.input.trials, job.params.analysis
    g = read_json(job.input.gains)
    base = {k: g[k] for k in PSET_COLUMNS}
    centers = IPSettings.from_config(settings).centers()
    metas = read_trial_metadata(trial_paths, g["pset"], job.params.simulation["base_seed"])
    failed = [m for m in metas if m.get("status") != "ok"]
    if failed:
        bands, summary = _failed_tables(base, centers, failed, len(metas))
    else:
        fs = _common_rate(metas, g["pset"])
        data = [read_trial_columns(p, ("cop", "theta_f", "com_z")) for p in trial_paths]
        cols = {c: np.stack([d[c] for d in data]) for c in ("cop", "theta_f", "com_z")}
        upright = BodyParams.from_dict(g["body"]).com_height_upright
        trials = [int(m["trial"]) for m in metas]
        bands, summary = set_tables(base, trials, cols, fs, settings, upright, job.threads)
    write_table(bands, job.output.bands)
    write_table(summary, job.output.summary)


def set_tables(
    base: Mapping,
    trials: Sequence[int],
    cols: Mapping,
    fs: float,
    settings: Mapping,
    upright_height: float,
    workers: int = 1,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The bands and summary tables of one set from its trials' ``cop``, ``theta_f`` and ``com_z``
    (arrays of shape (n_trials, n_samples)).

    IP/CoM uses ``upright_height`` (``analysis.com_height: upright``, the paper) or each trial's mean
    ``com_z`` (``trial_mean``, the authors' code).
    """
    ips = IPSettings.from_config(settings)
    centers = ips.centers()
    ip_m = estimate_ip(cols["cop"], cols["theta_f"], fs, ips, workers=workers)
    comz = cols["com_z"]
    h = _heights(settings, comz, upright_height)
    ratio = ip_m / h[:, None]
    nb = len(centers)
    bands = pd.DataFrame(
        {
            **{k: [v] * (len(trials) * nb) for k, v in base.items()},
            "trial": np.repeat(trials, nb),
            "f_center_hz": np.tile(centers, len(trials)),
            "ip_m": ip_m.ravel(),
            "ip_ratio": ratio.ravel(),
            "com_height_m": np.repeat(h, nb),
        }
    )
    st = band_stats(ratio, 1.0, settings["outlier_sd"], settings["confidence"])
    summary = pd.DataFrame(
        {
            **base,
            "f_center_hz": centers,
            "n_trials": st.n,
            **ratio_stats(st),
            "ip_m_mean": np.nanmean(ip_m, axis=0),
            "com_z_mean": float(comz.mean()),
            "com_z_min": float(comz.min()),
            "com_z_max": float(comz.max()),
            "status": "ok",
        }
    )
    return bands, summary


def ratio_stats(st) -> dict:
    """The :data:`RATIO_STATS` columns of a :func:`~dipbalance.core.stats.band_stats` result."""
    return dict(zip(RATIO_STATS, (st.mean, st.sd, st.ci_low, st.ci_high, st.t_stat, st.p_value)))


def _failed_tables(base, freqs, failed, n_trials, stats=SUMMARY_STATS, freq_col="f_center_hz"):
    msg = failed[0].get("message", "unknown failure")
    summary = pd.DataFrame({**base, freq_col: freqs, "n_trials": 0})
    for c in stats[1:]:
        summary[c] = np.nan
    summary["status"] = f"failed ({len(failed)} of {n_trials} trials): {msg}"
    cols = BAND_COLUMNS if freq_col == "f_center_hz" else [c if c != "f_center_hz" else "f_hz" for c in BAND_COLUMNS]
    return pd.DataFrame(columns=cols), summary


def _common_rate(metas, pset) -> float:
    fs = {m["fs"] for m in metas}
    if len(fs) != 1:
        raise ArtifactError(
            f"trials of {pset} were simulated at different rates {sorted(fs)}; "
            "delete results/sim for this set and rerun"
        )
    return fs.pop()


def _heights(analysis: Mapping, comz: np.ndarray, upright: float) -> np.ndarray:
    """CoM height of each trial for IP/CoM: each trial's mean ``com_z`` or the upright height."""
    if analysis["com_height"] == "trial_mean":
        return comz.mean(axis=1)
    return np.full(len(comz), float(upright))


def build_tables(job: Job) -> None:
    """Rule ``tables``: concatenate the sets' summaries (``input.summaries``) and compare every set with the human
    curve ``input.human`` (``params.analysis``: the bands; ``params.comparison``: the comparison's settings).

    Writes ``output.summary_csv`` and ``output.summary_parquet`` (every set's bands) and ``output.comparison``
    (``human_comparison.csv``: one row per set plus ``pset = human``; a set that failed keeps its row with NaN
    values and the failure in ``status``).
    """
    summary_paths, human_path = job.input.summaries, job.input.human
    analysis, comp = job.params.analysis, job.params.comparison
    centers = band_centers(analysis["f_min"], analysis["f_max"], analysis["f_step"])
    human = read_human_curve(human_path, centers)
    summ = pd.concat([read_table(p) for p in summary_paths], ignore_index=True)
    cols = [*PSET_COLUMNS, "f_center_hz", *SUMMARY_STATS[: SUMMARY_STATS.index("p_value") + 1], "status"]
    write_table(summ[cols], job.output.summary_csv)
    write_table(summ, job.output.summary_parquet)
    rows = [
        {
            "pset": "human",
            "body_model": "",
            "alpha": np.nan,
            "beta": np.nan,
            "sigma_r": np.nan,
            **compare_curve(human, None, centers, comp),
            "status": "ok",
        }
    ]
    for _, df in summ.groupby("pset", sort=False):
        df = df.sort_values("f_center_hz")
        base = df.iloc[0][list(PSET_COLUMNS)].to_dict()
        status = df["status"].iloc[0]
        if status != "ok":
            rows.append(
                {**base, **{k: np.nan for k in rows[0] if k not in PSET_COLUMNS and k != "status"}, "status": status}
            )
            continue
        rows.append({**base, **compare_curve(df["ip_ratio_mean"].to_numpy(), human, centers, comp), "status": "ok"})
    out = pd.DataFrame(rows)
    order = [
        *PSET_COLUMNS,
        "diff_low_mean",
        "diff_low_ci95",
        "diff_high_mean",
        "diff_high_ci95",
        "asymptote_mean",
        "asymptote_ci95",
        "crossing_hz",
        "crossing_interp_hz",
        "status",
    ]
    write_table(out[order], job.output.comparison)
