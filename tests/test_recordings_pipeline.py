"""Tests of dipbalance.pipeline.recordings by direct calls on the shipped post-stroke recordings: the
ip_trials table against the estimator called on each record, the exclusion flags against the group
curve, the masking of a low goodness of fit, the sum of legs, a too-short record named with its file, and
the fit tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dipbalance.core.errors import RecordingError
from dipbalance.core.recordings import RecordingSettings, group_curve, record_ip, record_ip_ratio, sum_legs
from dipbalance.fit.model import FitGrid
from dipbalance.fit.recordings import PARAMS
from dipbalance.io import read_metadata
from dipbalance.pipeline import recordings as stage
from dipbalance.pipeline.job import Job
from dipbalance.recordings_io import (
    POSTSTROKE_LEGS,
    RecordingGroup,
    RecordingSource,
    read_columns,
    read_manifest,
    read_record,
)
from dipbalance.recordings_io import write_record_parquet as write_parquet

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "config/recordings/poststroke/poststroke.csv"
SOURCE = RecordingSource("parquet", POSTSTROKE_LEGS)
PARETIC = RecordingGroup("paretic", str(MANIFEST), SOURCE, ("paretic",), "error")
SMALL = FitGrid(beta=(0.1, 0.3, 0.7, 1.6), sigma_r=(0.5, 0.9, 2.0), omega=(-0.9, 0.0, 0.9))


def _recording_fit(ip_trials, n_boot: int, paths) -> dict:
    """Rule recording_fit's stage on ``ip_trials`` with the grid SMALL and a body of 86 kg, 1.69 m -> ``paths``."""
    fit = {
        "alpha": 1e6,
        **{k: list(getattr(SMALL, k)) for k in ("beta", "sigma_r", "omega")},
        "n_boot": n_boot,
        "seed": 22,
    }
    recordings = {"fit": fit, "estimator": {"com_height_factor": 0.56}}
    params = {"recordings": recordings, "body": {"body": {"mass_kg": 86.0, "height_m": 1.69}}, "body_spec": None}
    return stage.run_recording_fit(Job({"ip": ip_trials}, dict(zip(("fit", "subjects", "curve"), paths)), params))


@pytest.fixture(scope="module")
def paretic(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "ip_trials.parquet"
    return out, stage.group_ip_trials(PARETIC, RecordingSettings(), out)


def test_ip_trials_table(paretic):
    out, df = paretic
    assert list(df.columns) == stage.IP_COLUMNS and len(df) == 12 * 11
    assert set(df["estimator"]) == {"bpf_geom"} and set(df["leg"]) == {"paretic"}
    assert read_metadata(out)["group"] == "paretic"
    entries = read_manifest(MANIFEST)
    rec = read_record(entries[5], SOURCE)
    r = record_ip(*rec.legs["paretic"], rec.fs, entries[5].height_m)
    got = df[df["record"] == "stroke_5"]
    np.testing.assert_array_equal(got["f_hz"], r.f)
    np.testing.assert_array_equal(got["ip_ratio"], r.ip_ratio)
    np.testing.assert_array_equal(got["gof"], r.gof)
    assert not df["masked"].any()  # no threshold by default
    wide = df.pivot(index="record", columns="f_hz", values="ip_ratio").loc[[f"stroke_{i}" for i in range(12)]]
    flags = df.pivot(index="record", columns="f_hz", values="excluded").loc[wide.index]
    np.testing.assert_array_equal(flags.to_numpy(bool), group_curve(wide.to_numpy()).excluded)


def test_masking_a_low_goodness_of_fit(paretic, tmp_path):
    """min_gof: a value whose goodness of fit is below it is masked, excluded, left out of the 3-SD rule of the
    rest and of the fit, which counts it (n_masked); the goodness of fit and IP are those of the unmasked table."""
    _, plain = paretic
    threshold = float(plain["gof"].quantile(0.2))
    out = tmp_path / "ip.parquet"
    df = stage.group_ip_trials(PARETIC, RecordingSettings(min_gof=threshold), out)
    np.testing.assert_array_equal(df["ip_ratio"], plain["ip_ratio"])
    np.testing.assert_array_equal(df["masked"], plain["gof"] < threshold)
    assert 0 < df["masked"].sum() < len(df) and (df["excluded"] >= df["masked"]).all()
    kept = df.assign(ip_ratio=df["ip_ratio"].where(~df["masked"]))
    wide = kept.pivot(index="record", columns="f_hz", values="ip_ratio").loc[[f"stroke_{i}" for i in range(12)]]
    flags = df.pivot(index="record", columns="f_hz", values="excluded").loc[wide.index]
    np.testing.assert_array_equal(flags.to_numpy(bool), group_curve(wide.to_numpy()).excluded)
    paths = [tmp_path / n for n in ("fit.csv", "subjects.csv", "curve.parquet")]
    row = _recording_fit(out, 5, paths)
    assert row["n_masked"] == int(df["masked"].sum()) and row["estimator"] == "bpf_geom"
    subj = pd.read_csv(paths[1]).set_index("subject")
    left = (~df["masked"]).groupby(df["subject"]).any()  # one record per subject here
    assert np.isfinite(row["rmse"]) and left.any() and not left.all()
    assert np.isfinite(subj.loc[left[left].index, "rmse"]).all()
    assert (subj.loc[left[~left].index, "at_bound"] == "no value left to fit").all()


def test_sum_of_legs(tmp_path):
    both = RecordingGroup("both", str(MANIFEST), SOURCE, ("paretic", "non-paretic"), "error")
    df = stage.group_ip_trials(both, RecordingSettings(legs="sum"), tmp_path / "ip.parquet")
    assert set(df["leg"]) == {"sum"} and len(df) == 12 * 11
    e = read_manifest(MANIFEST)[0]
    legs = read_record(e, SOURCE).legs
    net = sum_legs(*(np.stack([legs["paretic"][i], legs["non-paretic"][i]]) for i in range(3)))
    ip = record_ip_ratio(*net, 100.0, e.height_m)[1]
    np.testing.assert_array_equal(df[df["record"] == "stroke_0"]["ip_ratio"], ip)


def test_too_short_record_names_its_file(tmp_path):
    cols = read_columns(ROOT / "config/recordings/poststroke/poststroke/stroke_0.parquet", "parquet")
    write_parquet(tmp_path / "short.parquet", {k: v[:500] for k, v in cols.items()}, {"source": "test"})
    (tmp_path / "m.csv").write_text("subject,trial,path,height_m\nS,0,short.parquet,1.7\n")
    g = RecordingGroup("x", str(tmp_path / "m.csv"), SOURCE, ("paretic",), "error")
    with pytest.raises(RecordingError, match=r"short.parquet, leg 'paretic': 500 samples .* lowest band"):
        stage.group_ip_trials(g, RecordingSettings(), tmp_path / "ip.parquet")


def test_fit_tables(paretic, tmp_path):
    out, df = paretic
    paths = [tmp_path / n for n in ("fit.csv", "subjects.csv", "curve.parquet")]
    row = _recording_fit(out, 20, paths)
    table = pd.read_csv(tmp_path / "fit.csv")
    assert len(table) == 1 and table["group"][0] == "paretic" and row["n_subjects"] == 12
    assert table["estimator"][0] == "bpf_geom" and table["n_masked"][0] == 0
    for p in PARAMS:
        assert {p, f"{p}_grid", f"{p}_lo", f"{p}_hi", f"{p}_boot_lo", f"{p}_boot_hi"} <= set(table.columns)
        assert row[f"{p}_lo"] <= row[f"{p}_grid"] <= row[f"{p}_hi"]
    assert row["rmse"] <= row["rmse_grid"] + 1e-12
    subj = pd.read_csv(tmp_path / "subjects.csv")
    assert len(subj) == 12 and subj["n_records"].eq(1).all()
    assert "beta_boot_lo" not in subj.columns  # one record per subject: no bootstrap
