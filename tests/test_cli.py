"""``python -m dipbalance inspect PATH`` on each kind of file a newcomer may give it."""

from __future__ import annotations

import io
import subprocess
import sys

import pandas as pd
import pytest

from dipbalance.cli import inspect_file, main
from dipbalance.core.errors import ArtifactError
from dipbalance.io import write_json, write_table

FRAME = pd.DataFrame({"f_center_hz": [0.5, 0.7, 0.9], "ip_ratio": [1.5, 1.2, 0.9], "pset": ["a", "b", "c"]})


def _inspect(path) -> str:
    out = io.StringIO()
    inspect_file(str(path), out)
    return out.getvalue()


def _error(path, capsys) -> str:
    assert main(["inspect", str(path)]) == 2
    return capsys.readouterr().err


def _summary_line(text, column):
    return next(ln.split() for ln in text.splitlines() if ln.startswith(column))


def test_parquet_prints_metadata_schema_and_summary(tmp_path):
    write_table(FRAME, tmp_path / "t.parquet", metadata={"set": "x"})
    out = _inspect(tmp_path / "t.parquet")
    assert "rows: 3" in out and 'set: "x"' in out and "ip_ratio: double" in out
    assert _summary_line(out, "ip_ratio")[1:] == ["0.9", "1.2", "1.5"]  # min, mean, max
    # without dipbalance metadata there is no metadata line (docs/examples.md, Example 1)
    write_table(FRAME, tmp_path / "plain.parquet")
    assert "metadata:" not in _inspect(tmp_path / "plain.parquet")


def test_text_categorical_and_boolean_columns_are_summarised_as_text(tmp_path):
    """A text column that holds digits (a recording's ``trial``: "0", "1", "2") is text by its Parquet type: its
    distinct values and the most frequent, not a min, mean and max; so are categorical and boolean columns."""
    frame = pd.DataFrame(
        {
            "trial": ["0", "1", "0", "2", "0", None],
            "leg": pd.Categorical(["dominant", "non-dominant"] * 3),
            "excluded": [False, False, True, False, False, False],
            "ip_ratio": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        }
    )
    write_table(frame, tmp_path / "t.parquet")
    out = _inspect(tmp_path / "t.parquet")
    assert " ".join(_summary_line(out, "trial")) == 'trial text: 3 distinct; most frequent "0" (3 of 6); 1 empty'
    assert " ".join(_summary_line(out, "leg")) == 'leg categorical: 2 distinct; most frequent "dominant" (3 of 6)'
    assert " ".join(_summary_line(out, "excluded")) == "excluded boolean: 2 distinct; most frequent false (5 of 6)"
    assert _summary_line(out, "ip_ratio")[1:] == ["1", "3.5", "6"]
    # in a CSV file, the column types pandas reads: text and booleans as text
    frame.to_csv(tmp_path / "t.csv", index=False)
    out = _inspect(tmp_path / "t.csv")
    assert " ".join(_summary_line(out, "leg")) == 'leg text: 2 distinct; most frequent "dominant" (3 of 6)'
    assert " ".join(_summary_line(out, "excluded")) == "excluded boolean: 2 distinct; most frequent false (5 of 6)"


def test_csv_table_prints_columns_and_summary(tmp_path):
    FRAME.to_csv(tmp_path / "t.csv", index=False)
    out = _inspect(tmp_path / "t.csv")
    assert "rows: 3" in out and "ip_ratio: float64" in out
    assert _summary_line(out, "f_center_hz")[1:] == ["0.5", "0.7", "0.9"]
    assert " ".join(_summary_line(out, "pset")) == 'pset text: 3 distinct; most frequent "a" (1 of 3)'
    # a human-data file: '#' lines are comments
    (tmp_path / "h.csv").write_text("# source\nf_center_hz,ip_ratio\n0.5,1.5\n0.7,1.2\n")
    assert "rows: 2" in _inspect(tmp_path / "h.csv")


def test_json_record_prints_fields(tmp_path):
    write_json(tmp_path / "g.json", {"K": [[1.0, 2.0, 3.0, 4.0]] * 2 + [[0.0] * 4] * 5, "status": "ok", "alpha": 1e6})
    out = _inspect(tmp_path / "g.json")
    assert 'status: "ok"' in out and "alpha: 1000000.0" in out
    assert "K: array (7, 4), min 0, mean 0.714286, max 4" in out


def test_missing_path_says_no_such_file(tmp_path, capsys):
    err = _error(tmp_path / "nope.parquet", capsys)
    assert err.strip() == f"error: no such file: {tmp_path / 'nope.parquet'}"


def test_readable_non_parquet_file_is_not_called_corrupted(tmp_path, capsys):
    (tmp_path / "notes.md").write_text("# a report\n")
    err = _error(tmp_path / "notes.md", capsys)
    assert "is not a Parquet file" in err and "CSV and JSON" in err
    assert "delete" not in err and "corrupt" not in err
    err = _error(tmp_path, capsys)
    assert "is a directory" in err and "delete" not in err


@pytest.mark.parametrize("content", [b"written by hand", b"PAR1 then cut short"])
def test_unreadable_parquet_artifact_is_reported_as_truncated(tmp_path, capsys, content):
    (tmp_path / "t.parquet").write_bytes(content)
    err = _error(tmp_path / "t.parquet", capsys)
    assert "truncated or corrupted" in err and "delete it and rerun" in err


def test_unreadable_csv_and_json(tmp_path):
    (tmp_path / "t.json").write_text('{"K": [1, 2')
    with pytest.raises(ArtifactError, match="truncated or corrupted"):
        _inspect(tmp_path / "t.json")
    (tmp_path / "t.csv").write_bytes(b"\xff\xfe\x00a,b\n")
    with pytest.raises(ArtifactError, match="cannot be read as CSV") as e:
        _inspect(tmp_path / "t.csv")
    assert "delete" not in str(e.value)


def test_module_entry_point(tmp_path):
    FRAME.to_csv(tmp_path / "t.csv", index=False)
    r = subprocess.run(
        [sys.executable, "-m", "dipbalance", "inspect", str(tmp_path / "t.csv")], capture_output=True, text=True
    )
    assert r.returncode == 0 and "rows: 3" in r.stdout
    r = subprocess.run([sys.executable, "-m", "dipbalance", "inspect", "missing.csv"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr == "error: no such file: missing.csv\n"
    assert r.stdout == ""
