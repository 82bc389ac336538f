"""Tests of dipbalance.io: parquet round trip, size budget, atomic writes and
the error raised for truncated artifacts."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from dipbalance.io import (ArtifactError, atomic_path, read_json, read_metadata, read_table, read_trial_columns,
                           write_json, write_table, write_trial)
from dipbalance.lqr import design
from dipbalance.model import BodyParams
from dipbalance.simulate import COLUMNS, draw_noise, simulate_trial, trial_seed


@pytest.fixture(scope="module")
def trial_columns():
    body = BodyParams()
    K = design(body, 1e6, 0.3).K
    w = draw_noise(trial_seed(7, "io", 0), 50_000, 0.9, 10.0)
    return simulate_trial(body, K, w, 1000.0)


META = {"pset": "alpha=1e6_beta=0.3_sigma_r=0.9", "trial": 3, "seed": [1, 2, 3], "fs": 1000.0,
        "body": {"name": "table1", "m1": 26.3}, "note": None}


def _leftovers(d):
    return [p.name for p in d.iterdir() if p.name.startswith(".")]


def test_trial_round_trip_and_size(tmp_path, trial_columns):
    path = tmp_path / "sub" / "trial_3.parquet"
    write_trial(path, trial_columns, META)
    assert path.exists() and not _leftovers(path.parent)
    assert path.stat().st_size <= 3 * 1024 * 1024
    assert read_metadata(path) == json.loads(json.dumps(META))
    back = read_trial_columns(path, COLUMNS)
    assert list(back) == list(COLUMNS)
    for name in COLUMNS:
        v = np.asarray(trial_columns[name], dtype=float)
        assert back[name].dtype == np.float64 and back[name].shape == (50_000,)
        if name == "t":
            np.testing.assert_array_equal(back[name], v)  # time kept in float64
        else:
            # float32 storage: exactly the float32 rounding of the input
            np.testing.assert_array_equal(back[name], v.astype(np.float32).astype(np.float64))
            np.testing.assert_allclose(back[name], v, rtol=2**-23, atol=np.finfo(np.float32).tiny)


def test_read_subset_of_columns(tmp_path, trial_columns):
    path = tmp_path / "t.parquet"
    write_trial(path, trial_columns, META)
    sub = read_trial_columns(path, ["cop", "theta_f"])
    assert set(sub) == {"cop", "theta_f"}
    with pytest.raises(ArtifactError):
        read_trial_columns(path, ["no_such_column"])


def test_metadata_absent_is_empty(tmp_path):
    path = tmp_path / "plain.parquet"
    write_table(pd.DataFrame({"a": [1.0, 2.0]}), path)
    assert read_metadata(path) == {}


def test_atomic_path_success_and_failure(tmp_path):
    target = tmp_path / "out.txt"
    with atomic_path(target) as tmp:
        assert tmp != target and tmp.parent == target.parent
        tmp.write_text("complete")
        assert not target.exists()  # not visible before the body finishes
    assert target.read_text() == "complete"
    assert not _leftovers(tmp_path)

    fresh = tmp_path / "never.txt"
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(fresh) as tmp:
            tmp.write_text("partial")
            raise RuntimeError("boom")
    assert not fresh.exists()
    assert not _leftovers(tmp_path)

    # a failed rewrite leaves the previous complete file untouched
    with pytest.raises(KeyError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise KeyError("x")
    assert target.read_text() == "complete"
    assert not _leftovers(tmp_path)


def test_truncated_parquet_raises_artifact_error(tmp_path, trial_columns):
    path = tmp_path / "trial_9.parquet"
    write_trial(path, trial_columns, META)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    for reader in (lambda: read_trial_columns(path, ["cop"]), lambda: read_metadata(path), lambda: read_table(path)):
        with pytest.raises(ArtifactError) as ei:
            reader()
        msg = str(ei.value)
        assert str(path) in msg
        assert "delete" in msg


def test_missing_file_raises_artifact_error(tmp_path):
    path = tmp_path / "missing.parquet"
    with pytest.raises(ArtifactError, match="delete"):
        read_trial_columns(path, ["cop"])


def test_json_round_trip_and_truncation(tmp_path):
    path = tmp_path / "gains.json"
    obj = {"K": [[1.5, -2.0, 3.25, 4.0]], "alpha": 1e6, "name": "x"}
    write_json(path, obj)
    assert read_json(path) == obj
    assert not _leftovers(tmp_path)
    path.write_text(path.read_text()[:10])
    with pytest.raises(ArtifactError) as ei:
        read_json(path)
    assert str(path) in str(ei.value) and "delete" in str(ei.value)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_table_round_trip(tmp_path, suffix):
    df = pd.DataFrame({"band": [0.5, 0.7, 0.9], "ip": [2.1, 1.5, 1.2], "set": ["a", "b", "c"]})
    path = tmp_path / f"table{suffix}"
    write_table(df, path, metadata={"k": 1} if suffix == ".parquet" else None)
    back = read_table(path)
    pd.testing.assert_frame_equal(back.reset_index(drop=True), df, check_dtype=False)
    if suffix == ".parquet":
        assert read_metadata(path) == {"k": 1}
    assert not _leftovers(tmp_path)
