"""Tests of dipbalance.io: trial files read back by pyarrow, pandas, polars and
DuckDB, their encoding and size budget, atomic writes, the error raised for
truncated artifacts, and the human-data reader."""

from __future__ import annotations

import errno
import json
import math
import os
import stat
import tempfile

import duckdb
import numpy as np
import pandas as pd
import polars as pl
import pyarrow.parquet as pq
import pytest
from matplotlib.figure import Figure

from dipbalance.core.bands import band_centers
from dipbalance.core.errors import ArtifactError, ConfigError
from dipbalance.core.lqr import design
from dipbalance.core.model import BodyParams
from dipbalance.core.noise import motor_noise, trial_rng
from dipbalance.core.simulate import COLUMNS, simulate_trial
from dipbalance.io import (
    atomic_path,
    json_safe,
    read_human_curve,
    read_human_subjects,
    read_json,
    read_metadata,
    read_table,
    read_trial_columns,
    write_json,
    write_table,
    write_trial,
)
from dipbalance.plots.style import save_figure


@pytest.fixture(scope="module")
def trial_columns():
    body = BodyParams()
    K = design(body, 1e6, 0.3).K
    w = motor_noise(trial_rng(7, "io", 0), 50_000, 0.9, 10.0)
    return simulate_trial(body, K, w, 1000.0)


META = {
    "pset": "alpha=1e6_beta=0.3_sigma_r=0.9",
    "trial": 3,
    "seed": [1, 2, 3],
    "fs": 1000.0,
    "body": {"name": "table1", "m1": 26.3},
    "note": None,
}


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


def _as_stored(name, v):
    """What a trial file holds: t as float64, everything else rounded to float32."""
    return np.asarray(v, dtype=np.float64 if name == "t" else np.float32)


def test_trial_file_reads_the_same_in_pyarrow_pandas_polars_duckdb(tmp_path, trial_columns):
    path = tmp_path / "trial_3.parquet"
    write_trial(path, trial_columns, META)
    expected = {c: _as_stored(c, trial_columns[c]) for c in COLUMNS}
    meta_json = json.loads(json.dumps(META))

    table = pq.read_table(path)
    assert table.column_names == list(COLUMNS)
    assert json.loads(table.schema.metadata[b"dipbalance"]) == meta_json
    frames = {
        "pyarrow": {c: table.column(c).to_numpy() for c in COLUMNS},
        "pandas": {c: v.to_numpy() for c, v in pd.read_parquet(path).items()},
        "polars": {c: v.to_numpy() for c, v in pl.read_parquet(path).to_dict().items()},
        "duckdb": duckdb.sql(f"select {', '.join(COLUMNS)} from '{path}'").fetchnumpy(),
    }
    for reader, cols in frames.items():
        assert list(cols) == list(COLUMNS), reader
        for c in COLUMNS:
            v = np.asarray(cols[c])
            assert v.dtype == expected[c].dtype, (reader, c, v.dtype)
            np.testing.assert_array_equal(v, expected[c], err_msg=f"{reader}: {c}")
    # the metadata through polars and DuckDB as well (pandas does not expose file key-value metadata)
    assert json.loads(pl.read_parquet_metadata(path)["dipbalance"]) == meta_json
    kv = dict(duckdb.sql(f"select key, value from parquet_kv_metadata('{path}')").fetchall())
    assert json.loads(kv[b"dipbalance"]) == meta_json
    # an aggregate in SQL over the float32 column agrees with numpy on the stored values
    mean_cop = duckdb.sql(f"select avg(cop) from '{path}'").fetchall()[0][0]
    assert mean_cop == pytest.approx(expected["cop"].astype(np.float64).mean(), rel=1e-12, abs=1e-15)


def test_trial_file_encoding_and_codec(tmp_path, trial_columns):
    path = tmp_path / "t.parquet"
    write_trial(path, trial_columns, META)
    meta = pq.ParquetFile(path).metadata
    assert meta.num_row_groups == 1 and meta.num_columns == len(COLUMNS) and meta.num_rows == 50_000
    for i in range(meta.num_columns):
        col = meta.row_group(0).column(i)
        name = col.path_in_schema
        assert col.physical_type == ("DOUBLE" if name == "t" else "FLOAT"), name
        assert col.compression == "ZSTD", name
        assert "BYTE_STREAM_SPLIT" in col.encodings, (name, col.encodings)
        assert not {"PLAIN", "PLAIN_DICTIONARY", "RLE_DICTIONARY"} & set(col.encodings), (name, col.encodings)


def test_zero_row_trial_file(tmp_path):
    path = tmp_path / "failed.parquet"
    meta = {"status": "failed", "message": "diverged at t = 1.234 s"}
    write_trial(path, {c: np.empty(0) for c in COLUMNS}, meta)
    table = pq.read_table(path)
    assert table.num_rows == 0 and table.column_names == list(COLUMNS)
    assert str(table.schema.field("t").type) == "double" and str(table.schema.field("cop").type) == "float"
    assert read_metadata(path) == meta
    back = read_trial_columns(path, COLUMNS)
    assert all(v.shape == (0,) and v.dtype == np.float64 for v in back.values())
    assert pl.read_parquet(path).shape == (0, len(COLUMNS))
    assert duckdb.sql(f"select count(*) from '{path}'").fetchall() == [(0,)]
    assert pd.read_parquet(path).shape == (0, len(COLUMNS))


def test_trial_values_beyond_float32_and_non_finite(tmp_path):
    """Values are the float32 rounding of the input: NaN, inf and -0.0 survive, 1e39 becomes inf."""
    v = np.array([np.nan, np.inf, -np.inf, -0.0, 1e39, 1e-50, 0.1])
    path = tmp_path / "odd.parquet"
    with np.errstate(over="ignore"):
        write_trial(path, {"t": v, "x": v}, {})
        v32 = v.astype(np.float32)
    assert np.isposinf(v32[4])
    back = pq.read_table(path)
    np.testing.assert_array_equal(back.column("t").to_numpy().view(np.uint64), v.view(np.uint64))
    np.testing.assert_array_equal(back.column("x").to_numpy().view(np.uint32), v32.view(np.uint32))
    assert read_metadata(path) == {}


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


def test_atomic_path_never_sets_the_umask(tmp_path, monkeypatch):
    """Jobs write on several of Snakemake's threads at once, and reading the umask means setting it
    (to 0, for a moment, for every thread of the process): atomic writes must not touch it, and
    still give each file the usual 0666 minus the umask."""
    mask = os.umask(0)
    os.umask(mask)

    def no_umask(_):
        raise AssertionError("os.umask called while other threads may be creating files")

    monkeypatch.setattr(os, "umask", no_umask)
    for i in range(3):
        with atomic_path(tmp_path / f"f{i}.txt") as tmp:
            tmp.write_text("x")
    assert {stat.S_IMODE(p.stat().st_mode) for p in tmp_path.glob("f*.txt")} == {0o666 & ~mask}


def _full_disk(code: int, written: int = 1000):
    """A writer that fills the file system: ``written`` bytes of the file, then ``OSError(code)``."""

    def write(_data, where, *args, **kwargs):
        with open(where, "wb") as f:
            f.write(b"x" * written)
        raise OSError(code, os.strerror(code))

    return write


def _no_space_line(path, reason: str = "no space left on device") -> str:
    return (
        f"cannot write artifact {path}: {reason}; nothing partial was kept. "
        "Free space on its file system and rerun the workflow."
    )


@pytest.mark.parametrize(
    "code, reason",
    [(errno.ENOSPC, "no space left on device"), (errno.EDQUOT, "disk quota exceeded, no space left for this user")],
)
def test_a_full_file_system_is_one_line_naming_the_file_and_leaves_nothing_partial(
    tmp_path, monkeypatch, trial_columns, code, reason
):
    """The trial writer (pyarrow) and the table writer fail half-way through a file with ENOSPC (or a quota's
    EDQUOT): one ArtifactError naming the file, the temporary file removed, a previous complete file kept."""
    path = tmp_path / "trial_00.parquet"
    write_trial(path, trial_columns, META)
    before = path.read_bytes()
    monkeypatch.setattr(pq, "write_table", _full_disk(code))
    for write in (lambda: write_trial(path, trial_columns, META), lambda: write_table(pd.DataFrame({"a": [1]}), path)):
        with pytest.raises(ArtifactError) as e:
            write()
        assert str(e.value) == _no_space_line(path, reason) and e.value.__suppress_context__
        assert path.read_bytes() == before and not _leftovers(tmp_path)


def test_a_full_file_system_when_the_temporary_file_is_created_or_by_a_text_writer(tmp_path, monkeypatch):
    """ENOSPC from creating the temporary file (no inode left) or from Python's own write: the same line;
    any other OSError passes as it is."""
    target = tmp_path / "x.json"

    def no_inode(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with monkeypatch.context() as m:
        m.setattr(tempfile, "mkstemp", no_inode)
        with pytest.raises(ArtifactError, match="^cannot write artifact .*x.json: no space left on device;"):
            write_json(target, {"a": 1})
    with pytest.raises(ArtifactError) as e:
        with atomic_path(target) as tmp:
            tmp.write_text("partial")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert str(e.value) == _no_space_line(target) and not target.exists() and not _leftovers(tmp_path)
    with pytest.raises(PermissionError):
        with atomic_path(target) as tmp:
            raise PermissionError(errno.EACCES, "Permission denied")
    assert not _leftovers(tmp_path)


def test_a_full_file_system_while_a_figure_is_drawn(tmp_path, monkeypatch):
    fig = Figure()
    fig.add_subplot().plot([0, 1])
    monkeypatch.setattr(Figure, "savefig", lambda self, where, **kw: _full_disk(errno.ENOSPC)(None, where))
    with pytest.raises(ArtifactError) as e:
        save_figure(fig, [tmp_path / "fig.png"])
    assert str(e.value) == _no_space_line(tmp_path / "fig.png") and not list(tmp_path.iterdir())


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


def test_json_safe():
    obj = {
        "a": np.float64(1.5),
        "b": [np.int64(3), math.nan, math.inf],
        "c": np.array([1.0, -math.inf]),
        "d": (np.bool_(True), None, "s"),
        4: {"x": np.float32(0.25)},
    }
    out = json_safe(obj)
    assert out == {"a": 1.5, "b": [3, None, None], "c": [1.0, None], "d": [True, None, "s"], "4": {"x": 0.25}}
    assert type(out["a"]) is float and type(out["b"][0]) is int and type(out["d"][0]) is bool
    json.dumps(out, allow_nan=False)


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


def _human_csv(path, rows, header="f_center_hz,ip_ratio"):
    path.write_text("# comment line\n" + header + "\n" + "".join(f"{a},{b}\n" for a, b in rows))
    return path


def test_read_human_curve(tmp_path):
    c = band_centers()
    v = 2.0 / (1.0 + c)
    got = read_human_curve(_human_csv(tmp_path / "h.csv", zip(c, v)), c)
    np.testing.assert_allclose(got, v, rtol=1e-15)
    # columns in another order, extra columns allowed
    p = tmp_path / "h2.csv"
    p.write_text("ip_ratio,note,f_center_hz\n" + "".join(f"{b},x,{a}\n" for a, b in zip(c, v)))
    np.testing.assert_allclose(read_human_curve(p, c), v, rtol=1e-15)


@pytest.mark.parametrize(
    "case,match",
    [
        ("missing_column", "required columns"),
        ("few_rows", "one row each"),
        # the line as an editor numbers it (a comment line and the header come first)
        ("nan", r"line 6 \(f_center_hz '1.1', ip_ratio 'nan'\): ip_ratio is not a finite number"),
        ("text", r"line 6 .*'abc'"),
        ("wrong_band_line", "on line 8"),
        ("wrong_band", "does not match"),
        ("negative", "not > 0"),
        ("no_file", "cannot be read"),
    ],
)
def test_read_human_curve_errors_name_the_file(tmp_path, case, match):
    c = band_centers()
    rows = [[f"{a:g}", "1.0"] for a in c]
    header = "f_center_hz,ip_ratio"
    if case == "missing_column":
        header = "f_center_hz,ratio"
    elif case == "few_rows":
        rows = rows[:-1]
    elif case == "nan":
        rows[3][1] = "nan"
    elif case == "text":
        rows[3][1] = "abc"
    elif case in ("wrong_band", "wrong_band_line"):
        rows[5][0] = "1.55"
    elif case == "negative":
        rows[7][1] = "-0.2"
    path = tmp_path / "human.csv"
    if case != "no_file":
        _human_csv(path, rows, header)
    with pytest.raises(ConfigError, match=match) as ei:
        read_human_curve(path, c)
    assert str(path) in str(ei.value)


def test_human_curve_with_a_missing_or_extra_band_names_them_and_the_config_key(tmp_path):
    c = band_centers()
    rows = [[f"{a:g}", "1.0"] for a in c]
    path = _human_csv(tmp_path / "h.csv", rows[:3] + rows[4:9] + rows[10:] + [["8.1", "1.0"], ["8.3", "1.0"]])
    with pytest.raises(ConfigError) as ei:
        read_human_curve(path, c, key="human_data.young.curve")
    msg = str(ei.value)
    assert msg.startswith(f"config key human_data.young.curve (file {path}): frequency 1.3 Hz on line 6 does not")
    assert msg.endswith("(missing: 1.1, 2.3 Hz; not in the analysis: 8.1, 8.3 Hz)")
    with pytest.raises(ConfigError) as ei:
        read_human_curve(_human_csv(tmp_path / "h2.csv", rows[:3] + rows[4:]), c)
    assert str(ei.value).endswith(
        "37 rows; the analysis has 38 bands (0.5 ... 7.9 Hz), one row each is required: missing: 1.1 Hz"
    )


def _subjects_csv(path, blocks):
    lines = ["# per-subject values", "subject,trial,f_hz,ip_ratio"]
    lines += [f"{s},{t},{f:g},{v}" for s, t, fs in blocks for f, v in zip(fs, [1.0] * len(fs))]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_human_subjects_errors_name_the_subject_trial_lines_and_bands(tmp_path):
    f = [0.5, 0.7, 0.9, 1.1]
    ok = _subjects_csv(tmp_path / "ok.csv", [(1, 0, f), (1, 1, f), (2, 0, f)])
    assert read_human_subjects(ok, f, as_frame=False)["subject"].tolist() == [1] * 8 + [2] * 4
    bad = _subjects_csv(tmp_path / "bad.csv", [(1, 0, f), (1, 1, f[:2] + f[3:]), (2, 0, f)])
    with pytest.raises(ConfigError) as ei:
        read_human_subjects(bad, f, key="human_data.old.subjects")
    msg = str(ei.value)
    assert msg.startswith(f"config key human_data.old.subjects (file {bad}): subject 1 trial 1 (lines 7-9) has 3 rows")
    assert msg.endswith("missing: 0.9 Hz")
    shifted = _subjects_csv(tmp_path / "s.csv", [(1, 0, f), (2, 0, [0.5, 0.7, 1.1, 0.9])])
    with pytest.raises(ConfigError, match=r"subject 2 trial 0 \(lines 7-10\): frequency 1.1 Hz on line 9"):
        read_human_subjects(shifted, f)
