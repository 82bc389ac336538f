"""One function per workflow stage: each reads artifacts, calls the science
modules and writes artifacts. Rule scripts are thin adapters to these.

Heavy imports (scipy, pandas, python-control) happen inside the functions; the
trial job (:func:`simulate_to_file`, from :mod:`dipbalance.trial`) imports
none of them, nor numpy.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from . import __version__
from .io import ArtifactError, read_json, read_metadata, read_trial_columns, write_json, write_table
from .model import BodyParams, body_from_config
from .trial import simulate_to_file

__all__ = ["gains_for_set", "simulate_to_file", "analyse_set", "load_human", "build_tables",
           "closed_form_curves", "appendix1_table", "body_from_dict"]

PSET_COLUMNS = ["pset", "body_model", "alpha", "beta", "sigma_r"]


def body_from_dict(d: Mapping) -> BodyParams:
    """Rebuild :class:`BodyParams` from :meth:`BodyParams.as_dict` output."""
    kw = {k: float(d[k]) for k in ("m1", "m2", "l1", "l2", "c1", "c2", "j1", "j2", "g")}
    ov = d.get("inertia_override")
    return BodyParams(**kw, inertia_override=None if ov is None else tuple(ov), name=d.get("name", "body"))


# ----------------------------------------------------------------------------- gains
def gains_for_set(pset: Mapping, body_spec: Mapping, Q, out: str | Path) -> dict:
    """LQR design of one set (eqs. 4-7) -> JSON with K, poles, A_lin, B_lin.

    A design that fails (e.g. python-control raises) is recorded with
    ``status: failed`` and the message, so that downstream tables name the set.
    """
    from .lqr import design  # noqa: PLC0415

    body = body_from_config(pset["body_model"], body_spec)
    rec = {"pset": pset["pset"], "body_model": pset["body_model"], "alpha": float(pset["alpha"]),
           "beta": float(pset["beta"]), "sigma_r": float(pset["sigma_r"]), "body": body.as_dict(),
           "Q": np.asarray(Q, dtype=float).tolist(), "package_version": __version__,
           "kernel_constants": body.kernel_constants().tolist(), "output_constants": body.output_constants().tolist()}
    try:
        g = design(body, pset["alpha"], pset["beta"], Q)
        if not np.all(np.isfinite(g.K)) or np.any(g.poles_closed.real >= 0):
            raise ValueError(f"closed loop not stable: poles {np.round(g.poles_closed, 4).tolist()}")
        rec.update(g.as_dict(), status="ok", message="")
    except Exception as e:  # noqa: BLE001 - any LQR failure is recorded, not fatal
        rec.update(status="failed", message=f"LQR design failed for {pset['pset']}: {e}")
    write_json(out, rec)
    return rec


# ----------------------------------------------------------------------------- simulate
# The trial job, :func:`dipbalance.trial.simulate_to_file`, lives in a module that imports
# neither numpy nor pyarrow (see there); it is re-exported here with the other stages.


# ----------------------------------------------------------------------------- ip per set
def analyse_set(trial_paths: Sequence, gains_path, settings: Mapping, out_bands, out_summary, workers: int = 1) -> None:
    """Band-wise IP of every trial of one set, and per-band statistics.

    ``settings``: the config's ``analysis`` mapping (band layout, filter,
    window, ``com_height`` = ``upright`` | ``trial_mean``, ``outlier_sd``,
    ``confidence``). Writes ``bands.parquet`` (one row per trial x band) and
    ``summary.parquet`` (one row per band).
    """
    import pandas as pd  # noqa: PLC0415

    from .ip import estimate_ip  # noqa: PLC0415
    from .stats import band_stats  # noqa: PLC0415

    g = read_json(gains_path)
    ips = ip_settings(settings)
    centers = ips.centers()
    base = {k: g[k] for k in PSET_COLUMNS}
    metas = [read_metadata(p) for p in trial_paths]
    failed = [m for m in metas if m.get("status") != "ok"]
    if failed:
        msg = failed[0].get("message", "unknown failure")
        bands = pd.DataFrame(columns=PSET_COLUMNS + ["trial", "f_center_hz", "ip_m", "ip_ratio", "com_height_m"])
        summary = pd.DataFrame({**base, "f_center_hz": centers, "n_trials": 0})
        for c in ("ip_ratio_mean", "ip_ratio_sd", "ip_ratio_ci95_low", "ip_ratio_ci95_high", "t_stat",
                  "p_value", "ip_m_mean", "com_z_mean", "com_z_min", "com_z_max"):
            summary[c] = np.nan
        summary["status"] = f"failed ({len(failed)} of {len(metas)} trials): {msg}"
        write_table(bands, out_bands)
        write_table(summary, out_summary)
        return
    fs = {m["fs"] for m in metas}
    if len(fs) != 1:
        raise ArtifactError(f"trials of {g['pset']} were simulated at different rates {sorted(fs)}; "
                            "delete results/sim for this set and rerun")
    fs = fs.pop()
    data = [read_trial_columns(p, ("cop", "theta_f", "com_z")) for p in trial_paths]
    cop = np.array([d["cop"] for d in data])
    th = np.array([d["theta_f"] for d in data])
    comz = np.array([d["com_z"] for d in data])
    ip_m = estimate_ip(cop, th, fs, ips, workers=workers)
    if settings.get("com_height", "upright") == "trial_mean":
        h = comz.mean(axis=1)
    else:
        h = np.full(len(data), body_from_dict(g["body"]).com_height_upright)
    ratio = ip_m / h[:, None]
    trials = [int(m["trial"]) for m in metas]
    nb = len(centers)
    bands = pd.DataFrame({**{k: [v] * (len(trials) * nb) for k, v in base.items()},
                          "trial": np.repeat(trials, nb), "f_center_hz": np.tile(centers, len(trials)),
                          "ip_m": ip_m.ravel(), "ip_ratio": ratio.ravel(), "com_height_m": np.repeat(h, nb)})
    st = band_stats(ratio, 1.0, settings.get("outlier_sd"), settings.get("confidence", 0.95))
    summary = pd.DataFrame({**base, "f_center_hz": centers, "n_trials": st.n, "ip_ratio_mean": st.mean,
                            "ip_ratio_sd": st.sd, "ip_ratio_ci95_low": st.ci_low, "ip_ratio_ci95_high": st.ci_high,
                            "t_stat": st.t_stat, "p_value": st.p_value, "ip_m_mean": np.nanmean(ip_m, axis=0),
                            "com_z_mean": float(comz.mean()), "com_z_min": float(comz.min()),
                            "com_z_max": float(comz.max()), "status": "ok"})
    write_table(bands, out_bands)
    write_table(summary, out_summary)


def ip_settings(settings: Mapping):
    """:class:`~dipbalance.ip.IPSettings` from the config's ``analysis`` mapping."""
    from .ip import IPSettings  # noqa: PLC0415

    keys = ("f_min", "f_max", "f_step", "bandwidth", "filter_order", "window")
    return IPSettings(**{k: settings[k] for k in keys if k in settings})


# ----------------------------------------------------------------------------- human data
def load_human(path, centers) -> "np.ndarray":
    """Read a human IP/CoM curve (CSV: ``f_center_hz, ip_ratio``; ``#`` comments).

    Raises :class:`~dipbalance.study.ConfigError` naming the file and the
    problem if the bands do not match ``centers`` or a value is not a finite,
    positive number.
    """
    from .study import ConfigError  # noqa: PLC0415

    import pandas as pd  # noqa: PLC0415

    key = f"human_data ({path})"
    try:
        df = pd.read_csv(path, comment="#")
    except (OSError, ValueError) as e:
        raise ConfigError(f"{key}: cannot be read as CSV: {e}") from None
    need = {"f_center_hz", "ip_ratio"}
    if not need <= set(df.columns):
        raise ConfigError(f"{key}: columns {list(df.columns)}; required columns: f_center_hz, ip_ratio")
    if len(df) != len(centers):
        raise ConfigError(f"{key}: {len(df)} rows; the analysis has {len(centers)} bands "
                          f"({centers[0]:g} ... {centers[-1]:g} Hz), one row each is required")
    f = pd.to_numeric(df["f_center_hz"], errors="coerce").to_numpy(float)
    v = pd.to_numeric(df["ip_ratio"], errors="coerce").to_numpy(float)
    bad = np.flatnonzero(~np.isfinite(f) | ~np.isfinite(v))
    if bad.size:
        i = int(bad[0])
        raise ConfigError(f"{key}: row {i + 1} has a non-numeric or NaN value "
                          f"({df['f_center_hz'].iloc[i]!r}, {df['ip_ratio'].iloc[i]!r}); finite numbers required")
    if np.any(np.abs(f - np.asarray(centers)) > 1e-6):
        i = int(np.flatnonzero(np.abs(f - np.asarray(centers)) > 1e-6)[0])
        raise ConfigError(f"{key}: band centre {f[i]:g} Hz in row {i + 1} does not match the analysis band "
                          f"{centers[i]:g} Hz; the file must list the analysis band centres in order")
    if np.any(v <= 0):
        i = int(np.flatnonzero(v <= 0)[0])
        raise ConfigError(f"{key}: ip_ratio {v[i]:g} in row {i + 1} is not > 0; heights must be positive")
    return v


# ----------------------------------------------------------------------------- tables
def comparison_row(curve, human, centers, comp: Mapping) -> dict:
    """Differences, asymptote and crossing of one mean curve (see :mod:`dipbalance.stats`)."""
    from .stats import asymptote, average_difference, crossing_frequency  # noqa: PLC0415

    lo, hi = comp["low_window"], comp["high_window"]
    kw = dict(ci_method=comp.get("ci_method", "t"), confidence=comp.get("confidence", 0.95))
    row = {}
    if human is not None:
        row["diff_low_mean"], row["diff_low_ci95"] = average_difference(curve, human, centers, *lo,
                                                                        sign=comp.get("sign", "sim_minus_human"), **kw)
        row["diff_high_mean"], row["diff_high_ci95"] = average_difference(curve, human, centers, *hi,
                                                                          sign=comp.get("sign", "sim_minus_human"), **kw)
    else:
        row.update(diff_low_mean=np.nan, diff_low_ci95=np.nan, diff_high_mean=np.nan, diff_high_ci95=np.nan)
    row["asymptote_mean"], row["asymptote_ci95"] = asymptote(curve, centers, *hi, **kw)
    row["crossing_hz"], row["crossing_interp_hz"] = crossing_frequency(curve, centers)
    return row


def build_tables(summary_paths: Sequence, human_path, analysis: Mapping, comp: Mapping,
                 out_summary_csv, out_summary_parquet, out_comparison) -> None:
    """Concatenate per-set summaries and compare every set with the human curve.

    ``human_comparison.csv`` has one row per set plus ``pset = human``; a set
    that failed keeps its row with NaN values and the failure in ``status``.
    """
    import pandas as pd  # noqa: PLC0415

    centers = ip_settings(analysis).centers()
    human = load_human(human_path, centers)
    summ = pd.concat([pd.read_parquet(p) for p in summary_paths], ignore_index=True)
    cols = PSET_COLUMNS + ["f_center_hz", "n_trials", "ip_ratio_mean", "ip_ratio_sd", "ip_ratio_ci95_low",
                           "ip_ratio_ci95_high", "t_stat", "p_value", "status"]
    write_table(summ[cols], out_summary_csv)
    write_table(summ, out_summary_parquet)
    rows = [{"pset": "human", "body_model": "", "alpha": np.nan, "beta": np.nan, "sigma_r": np.nan,
             **comparison_row(human, None, centers, comp), "status": "ok"}]
    for pid, df in summ.groupby("pset", sort=False):
        df = df.sort_values("f_center_hz")
        base = df.iloc[0][PSET_COLUMNS].to_dict()
        status = df["status"].iloc[0]
        if status != "ok":
            rows.append({**base, **{k: np.nan for k in rows[0] if k not in PSET_COLUMNS and k != "status"},
                         "status": status})
            continue
        rows.append({**base, **comparison_row(df["ip_ratio_mean"].to_numpy(), human, centers, comp),
                     "status": "ok"})
    out = pd.DataFrame(rows)
    order = PSET_COLUMNS + ["diff_low_mean", "diff_low_ci95", "diff_high_mean", "diff_high_ci95",
                            "asymptote_mean", "asymptote_ci95", "crossing_hz", "crossing_interp_hz", "status"]
    write_table(out[order], out_comparison)


# ----------------------------------------------------------------------------- closed form
def closed_form_curves(gains_paths: Sequence, fs: float, analysis: Mapping, f_grid: Sequence, out) -> None:
    """Closed-form IP curves (App. 4) of every set, plus the two bounds
    (``sigma_r = 0`` and ``sigma_r = inf``) of every (body model, alpha, beta).

    Rows: ``kind = "pointwise"`` on the grid ``f_grid = [f_lo, f_hi, df]`` and
    ``kind = "band_weighted"`` at the analysis band centres (what the
    time-domain estimator measures).
    """
    import pandas as pd  # noqa: PLC0415

    from .closed_form import ip_closed_form  # noqa: PLC0415
    from .fit import band_weights, ip_from_components, noise_components  # noqa: PLC0415

    ips = ip_settings(analysis)
    centers = ips.centers()
    # closed_form.ip_band_weighted for every set, with the band weights computed once and one
    # frequency response per set (equal to it: tests/test_fit.py)
    weights = band_weights(fs, ips)
    f = np.round(np.arange(f_grid[0], f_grid[1] + f_grid[2] / 2, f_grid[2]), 9)
    frames, done_bounds = [], set()
    for p in gains_paths:
        g = read_json(p)
        if g["status"] != "ok":
            continue
        body, K = body_from_dict(g["body"]), np.asarray(g["K"])
        h = body.com_height_upright
        sig = [(g["sigma_r"], "set")]
        key = (g["body_model"], g["alpha"], g["beta"])
        if key not in done_bounds:
            done_bounds.add(key)
            sig += [(0.0, "bound_sigma_r_0"), (math.inf, "bound_sigma_r_inf")]
        for s, role in sig:
            base = {"pset": g["pset"] if role == "set" else "", "body_model": g["body_model"], "alpha": g["alpha"],
                    "beta": g["beta"], "sigma_r": s, "role": role}
            v = ip_closed_form(body, K, f, s)
            frames.append(pd.DataFrame({**base, "kind": "pointwise", "f_hz": f, "ip_m": v, "ip_ratio": v / h}))
            if role == "set":
                vb = ip_from_components(*noise_components(body, K, weights), [s])[0]
                frames.append(pd.DataFrame({**base, "kind": "band_weighted", "f_hz": centers, "ip_m": vb,
                                            "ip_ratio": vb / h}))
    cols = ["pset", "body_model", "alpha", "beta", "sigma_r", "role", "kind", "f_hz", "ip_m", "ip_ratio"]
    write_table(pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=cols), out)


# ----------------------------------------------------------------------------- appendix 1
def appendix1_table(body_spec: Mapping, body_name: str, alphas: Sequence, trials: int, fs: float,
                    duration: float, sigma: float, base_seed: int, angle_bound: float, analysis: Mapping,
                    f_grid: Sequence, out) -> None:
    """Single inverted pendulum (App. 1): simulated band-wise IP for several
    LQR controllers and the closed form ``(j' W^2 + m g c) / (m c W^2)``."""
    import pandas as pd  # noqa: PLC0415

    from .closed_form import ip_single_closed_form  # noqa: PLC0415
    from .ip import estimate_ip  # noqa: PLC0415
    from .lqr import design_single  # noqa: PLC0415
    from .model import single_from_body  # noqa: PLC0415
    from .simulate import draw_noise, simulate_single, trial_seed  # noqa: PLC0415

    sip = single_from_body(body_from_config(body_name, body_spec))
    ips = ip_settings(analysis)
    centers = ips.centers()
    n = int(round(fs * duration))
    frames = []
    for a in alphas:
        K = design_single(sip, a).K
        cops, ths = [], []
        for k in range(trials):
            w = draw_noise(trial_seed(base_seed, f"single/{body_name}/alpha={a:g}", k), n, 1.0, sigma)[:, 1]
            r = simulate_single(sip, K, w, fs, angle_bound,
                                label=f"single pendulum alpha={a:g}, trial {k}")
            cops.append(r["cop"])
            ths.append(r["theta_f"])
        ipm = estimate_ip(np.array(cops), np.array(ths), fs, ips)
        sd = ipm.std(axis=0, ddof=1)
        frames.append(pd.DataFrame({"kind": "simulated", "alpha": float(a), "f_hz": centers,
                                    "ip_m": ipm.mean(axis=0), "ip_m_se": sd / np.sqrt(trials),
                                    "ip_ratio": ipm.mean(axis=0) / sip.c, "n_trials": trials}))
    f = np.round(np.arange(f_grid[0], f_grid[1] + f_grid[2] / 2, f_grid[2]), 9)
    v = ip_single_closed_form(sip, f)
    frames.append(pd.DataFrame({"kind": "closed_form", "alpha": np.nan, "f_hz": f, "ip_m": v, "ip_m_se": 0.0,
                                "ip_ratio": v / sip.c, "n_trials": 0}))
    meta = {"m": sip.m, "c": sip.c, "j": sip.j, "g": sip.g, "ip_high_frequency": sip.ip_high_frequency()}
    write_table(pd.concat(frames, ignore_index=True), out, metadata=meta)
