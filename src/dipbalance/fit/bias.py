"""The bias of the IP estimators against their closed forms, on simulated trials of a set.

- :func:`mc_vs_closed_form`, :func:`estimate_vs_closed_form` -- a Monte Carlo mean (or any estimate with
  its SE) against the closed form per frequency: bias, relative bias, z;
- :func:`jackknife_pooled` -- the IP of the trial-averaged cross-spectra and its jackknife SE;
- :func:`set_bias` -- every estimator on one set's trials (rule estimator_bias): the filter method
  (``bpf_pca``) with a Hamming and a Hann window (``variant``) against the band-weighted closed form, the
  co-spectral definition of ``analysis.spectral.estimator`` per trial and pooled against the pointwise closed
  form at its bins and against the closed form weighted by the Welch window's kernel (the estimator's leakage);
- :func:`window_summary` -- the bias over a frequency window per set, estimator and variant.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np
import pandas as pd

from ..core.bands import SpectralSettings
from ..core.closed_form import welch_weights
from ..core.definitions import ip_fit, pool
from ..core.ip import IPSettings, estimate_ip
from ..core.model import BodyParams
from ..core.spectral import cross_spectra
from ..core.study import PSET_COLUMNS
from .model import Layout

__all__ = [
    "BIAS_COLUMNS",
    "VARIANTS",
    "estimate_vs_closed_form",
    "mc_vs_closed_form",
    "jackknife_pooled",
    "set_bias",
    "window_summary",
]

#: How a definition was run (``variant`` of ``estimator_bias.csv``): the window over the record of the
#: filter method, or the per-trial and pooled spectra of a cross-spectral definition.
VARIANTS = ("hamming", "hann", "per_trial", "pooled")
#: Columns of ``results/tables/estimator_bias.csv`` (IP in metres; ``bias_ratio``: bias / CoM height).
BIAS_COLUMNS = [
    *PSET_COLUMNS,
    "estimator",
    "variant",
    "closed_form",
    "f_hz",
    "n_trials",
    "mc_mean_m",
    "mc_se_m",
    "closed_form_m",
    "bias_m",
    "rel_bias",
    "rel_se",
    "z",
    "bias_ratio",
    "com_height_m",
    "status",
]


def estimate_vs_closed_form(mean, se, n_trials, closed_form) -> dict:
    """An estimate (``mean`` with standard error ``se`` per frequency) against the closed-form expectation.

    Returns ``n_trials``, ``mc_mean``, ``mc_se``, ``closed_form``, ``bias`` (mean - closed form),
    ``rel_bias`` (bias / closed form), ``rel_se`` and ``z`` (bias / SE), as arrays.
    """
    mean, se, cf = (np.asarray(v, dtype=float) for v in (mean, se, closed_form))
    return {
        "n_trials": np.broadcast_to(n_trials, mean.shape),
        "mc_mean": mean,
        "mc_se": se,
        "closed_form": cf,
        "bias": mean - cf,
        "rel_bias": (mean - cf) / cf,
        "rel_se": se / np.abs(cf),
        "z": (mean - cf) / se,
    }


def mc_vs_closed_form(ip_trials, closed_form) -> dict:
    """Monte Carlo mean of per-trial IP estimates (``(n_trials, n_f)``) against the closed form, per
    frequency, with SE = SD / sqrt(n) (:func:`estimate_vs_closed_form`)."""
    ip = np.atleast_2d(np.asarray(ip_trials, dtype=float))
    n = np.sum(np.isfinite(ip), axis=0)
    return estimate_vs_closed_form(np.nanmean(ip, axis=0), np.nanstd(ip, axis=0, ddof=1) / np.sqrt(n), n, closed_form)


def jackknife_pooled(G: np.ndarray, estimator: str = "cpsd_pca") -> tuple[np.ndarray, np.ndarray]:
    """IP of the trial-averaged cross-spectra ``G`` (``(n_trials, n_f, 2, 2)``) by the cross-spectral
    definition ``estimator`` and its jackknife SE (leave one trial out)."""
    n = G.shape[0]
    pooled = ip_fit(estimator, pool(estimator, G)).ip
    loo = ip_fit(estimator, (G.sum(axis=0)[None] - G) / (n - 1)).ip
    se = np.sqrt((n - 1) / n * np.sum((loo - loo.mean(axis=0)) ** 2, axis=0))
    return pooled, se


def _bias_frame(g: Mapping, series: tuple[str, str], kind: str, f, cmp: Mapping, height: float) -> pd.DataFrame:
    """``series``: ``(estimator, variant)``."""
    return pd.DataFrame(
        {
            **{k: g[k] for k in PSET_COLUMNS},
            "estimator": series[0],
            "variant": series[1],
            "closed_form": kind,
            "f_hz": f,
            "n_trials": cmp["n_trials"],
            "mc_mean_m": cmp["mc_mean"],
            "mc_se_m": cmp["mc_se"],
            "closed_form_m": cmp["closed_form"],
            "bias_m": cmp["bias"],
            "rel_bias": cmp["rel_bias"],
            "rel_se": cmp["rel_se"],
            "z": cmp["z"],
            "bias_ratio": cmp["bias"] / height,
            "com_height_m": height,
            "status": "ok",
        }
    )


def set_bias(
    g: Mapping, cop: np.ndarray, theta_f: np.ndarray, fs: float, analysis: Mapping, workers: int = 1
) -> pd.DataFrame:
    """Bias of each estimator on one set's trials (arrays ``(n_trials, n_samples)``; ``g``: the set's gains
    record, with its body and K) against its closed form (:class:`~dipbalance.fit.model.Layout`): the filter
    method (``bpf_pca``) with a Hamming and a Hann window against the band-weighted closed form, the
    cross-spectral definition ``analysis.spectral.estimator`` per trial and pooled (jackknife SE) against the
    pointwise closed form at its bins and against the closed form weighted by the Welch window's kernel (the
    estimator's leakage). ``analysis``: the config section."""
    body, K, sr = BodyParams.from_dict(g["body"]), np.asarray(g["K"], dtype=float), float(g["sigma_r"])
    h = body.com_height_upright
    ips = IPSettings.from_config(analysis)
    cf_band = Layout.band_weighted(fs, ips, "bpf_pca").ip(body, K, sr)
    out = []
    for window in ("hamming", "hann"):
        ip = estimate_ip(cop, theta_f, fs, replace(ips, window=window), workers=workers)
        out.append(
            _bias_frame(g, ("bpf_pca", window), "band_weighted", ips.centers(), mc_vs_closed_form(ip, cf_band), h)
        )
    ss, est = SpectralSettings.from_config(analysis["spectral"]), analysis["spectral"]["estimator"]
    f, G = cross_spectra(theta_f, cop, fs, ss)
    per_trial, pooled = ip_fit(est, G).ip, jackknife_pooled(G, est)
    layouts = (
        ("pointwise", Layout.pointwise(f, est)),
        ("welch_kernel", Layout(welch_weights(f, ss.fs, ss.segment()[0]), est)),
    )
    for kind, layout in layouts:
        cf = layout.ip(body, K, sr)
        out.append(_bias_frame(g, (est, "per_trial"), kind, f, mc_vs_closed_form(per_trial, cf), h))
        out.append(_bias_frame(g, (est, "pooled"), kind, f, estimate_vs_closed_form(*pooled, len(G), cf), h))
    return pd.concat(out, ignore_index=True)[BIAS_COLUMNS]


def window_summary(bias: pd.DataFrame, lo: float, hi: float, keys=("pset", "estimator", "variant")) -> pd.DataFrame:
    """Per set, estimator and variant: the bias over the frequencies in ``[lo, hi]`` Hz (``n_freqs``; mean
    ``bias_m`` and ``rel_bias``; mean ``|rel_bias|``; the largest ``|z|``)."""
    sel = bias[(bias["f_hz"] >= lo - 1e-9) & (bias["f_hz"] <= hi + 1e-9)]
    g = sel.groupby(list(keys), sort=False)
    out = pd.DataFrame(
        {
            "n_freqs": g["f_hz"].size(),
            "f_min_hz": g["f_hz"].min(),
            "f_max_hz": g["f_hz"].max(),
            "mean_bias_m": g["bias_m"].mean(),
            "mean_rel_bias": g["rel_bias"].mean(),
            "mean_abs_rel_bias": g["rel_bias"].apply(lambda v: float(np.mean(np.abs(v)))),
            "max_abs_z": g["z"].apply(lambda v: float(np.max(np.abs(v)))),
        }
    )
    return out.reset_index()
