"""Rule ip's stage (`pipeline.analysis.analyse_set`) on synthetic trial files whose IP is known by construction."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dipbalance.core.bands import band_centers
from dipbalance.core.model import BodyParams
from dipbalance.io import write_json, write_trial
from dipbalance.pipeline.analysis import analyse_set
from dipbalance.pipeline.job import Job

FS, DURATION, N_TRIALS = 1000.0, 50.0, 20
SEED = 20211201  # the base seed every trial file records
ANALYSIS = {
    "f_min": 0.5,
    "f_max": 7.9,
    "f_step": 0.2,
    "bandwidth": 0.2,
    "filter_order": 2,
    "window": "hamming",
    "com_height": "upright",
    "outlier_sd": None,
    "confidence": 0.95,
}
CENTERS = band_centers(0.5, 7.9, 0.2)
TONES = np.arange(0, len(CENTERS), 2)  # a sine at every other band centre, none in between
IP_TRUE = 1.3 - 0.08 * CENTERS  # metres, per band: CoP / theta_F of the tone in that band
BODY = BodyParams()
PSET = {
    "pset": "table1/alpha=1e+06_beta=0.3_sigma_r=0.9",
    "body_model": "table1",
    "alpha": 1e6,
    "beta": 0.3,
    "sigma_r": 0.9,
}


def _write_set(tmp_path, ip_by_trial, com_z):
    """Trials whose CoP has a tone at each band of TONES and theta_F = that tone / IP: the principal axis of
    the band-passed (CoP, theta_F) has slope 1/IP exactly."""
    rng = np.random.default_rng(5)
    t = np.arange(int(FS * DURATION)) / FS
    paths = []
    for k in range(N_TRIALS):
        cop, th = np.zeros_like(t), np.zeros_like(t)
        for b in TONES:
            s = 0.004 * np.sin(2 * np.pi * CENTERS[b] * t + rng.uniform(0, 2 * np.pi))
            cop += s
            th += s / ip_by_trial[k, b]
        p = tmp_path / f"trial_{k:02d}.parquet"
        write_trial(
            p,
            {"t": t, "cop": cop, "theta_f": th, "com_z": np.full_like(t, com_z[k])},
            {**PSET, "trial": k, "base_seed": SEED, "fs": FS, "status": "ok"},
        )
        paths.append(p)
    write_json(tmp_path / "gains.json", {**PSET, "body": BODY.as_dict(), "status": "ok"})
    return paths


def _analyse(tmp_path, paths, analysis):
    """Rule ip's stage on the trial files ``paths`` of the set in ``tmp_path``."""
    analyse_set(
        Job(
            input={"trials": paths, "gains": tmp_path / "gains.json"},
            output={"bands": tmp_path / "b.parquet", "summary": tmp_path / "s.parquet"},
            params={"analysis": analysis, "simulation": {"base_seed": SEED}},
        )
    )


def _run(tmp_path, ip_by_trial, com_z, **settings):
    paths = _write_set(tmp_path, ip_by_trial, com_z)
    _analyse(tmp_path, paths, {**ANALYSIS, **settings})
    return pd.read_parquet(tmp_path / "b.parquet"), pd.read_parquet(tmp_path / "s.parquet")


def _spread(rng):
    return IP_TRUE[None, :] * (1 + 0.01 * rng.standard_normal((N_TRIALS, 1)))


def test_ip_ratio_to_upright_com(tmp_path):
    """IP in every tone band equals the constructed one; the ratio divides by the body's upright CoM height."""
    ip = _spread(np.random.default_rng(1))
    bands, summary = _run(tmp_path, ip, np.full(N_TRIALS, 0.9))
    got = bands.pivot(index="trial", columns="f_center_hz", values="ip_m").to_numpy()
    # float32 storage (7 digits) and the filter's leakage from tones 0.4 Hz away: well below 0.1 %
    np.testing.assert_allclose(got[:, TONES], ip[:, TONES], rtol=1e-3)
    h = BODY.com_height_upright
    np.testing.assert_allclose(bands["com_height_m"], h)
    np.testing.assert_allclose(summary["ip_ratio_mean"].to_numpy()[TONES], ip[:, TONES].mean(axis=0) / h, rtol=1e-3)
    assert (summary["n_trials"] == N_TRIALS).all() and (summary["status"] == "ok").all()


def test_ip_ratio_to_trial_mean_com(tmp_path):
    """`com_height: trial_mean` divides each trial by its own mean CoM height."""
    ip = _spread(np.random.default_rng(2))
    com_z = np.linspace(0.85, 1.0, N_TRIALS)
    bands, _ = _run(tmp_path, ip, com_z, com_height="trial_mean")
    ratio = bands.pivot(index="trial", columns="f_center_hz", values="ip_ratio").to_numpy()
    np.testing.assert_allclose(ratio[:, TONES], ip[:, TONES] / com_z[:, None], rtol=2e-3)


@pytest.mark.parametrize("outlier_sd, expected_n", [(None, N_TRIALS), (3.0, N_TRIALS - 1)])
def test_outlier_rule(tmp_path, outlier_sd, expected_n):
    """One trial whose IP in one band is 3x the others is dropped from that band (and from no other tone band)
    only with outlier_sd = 3. (The bands between tones see that tone's leakage, so they are not checked.)"""
    ip = _spread(np.random.default_rng(3))
    b = TONES[5]
    ip[0, b] *= 3.0
    _, summary = _run(tmp_path, ip, np.full(N_TRIALS, 0.9), outlier_sd=outlier_sd)
    n = summary["n_trials"].to_numpy()
    assert n[b] == expected_n
    assert (n[np.setdiff1d(TONES, [b])] == N_TRIALS).all()
    kept = ip[1:, b] if outlier_sd else ip[:, b]
    assert summary["ip_ratio_mean"].iloc[b] == pytest.approx(kept.mean() / BODY.com_height_upright, rel=1e-3)


def test_failed_trial_marks_the_set(tmp_path):
    """A failed trial gives zero-row bands and a summary whose status names the failure."""
    paths = _write_set(tmp_path, _spread(np.random.default_rng(4)), np.full(N_TRIALS, 0.9))
    write_trial(
        paths[3],
        {"t": np.empty(0), "cop": np.empty(0), "theta_f": np.empty(0), "com_z": np.empty(0)},
        {**PSET, "trial": 3, "base_seed": SEED, "fs": FS, "status": "failed", "message": "diverged at t = 1 s"},
    )
    _analyse(tmp_path, paths, ANALYSIS)
    bands, summary = pd.read_parquet(tmp_path / "b.parquet"), pd.read_parquet(tmp_path / "s.parquet")
    assert len(bands) == 0
    assert summary["status"].str.contains("failed \\(1 of 20 trials\\): diverged at t = 1 s").all()
    assert summary["ip_ratio_mean"].isna().all()
