"""``python -m dipbalance ip``: the shipped raw text fixtures and a folder with one bad file, against the API's
numbers on the same files; the outputs, the skipped file's one line, the progress on a terminal and in a pipe,
the fit against the API's, and the argument errors."""

from __future__ import annotations

import io
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import dipbalance as db
from dipbalance.cli import Progress, main

ROOT = Path(__file__).resolve().parents[1]
FIX = ROOT / "tests/data/recordings"
STROKE, CONTROL = FIX / "Stroke 3.txt", FIX / "Control 4 trial 0.txt"
OUTPUTS = ["records.csv", "records.parquet", "curve.csv", "curve.parquet", "skipped.csv", "curve.png", "curve.pdf"]


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "dipbalance", "ip", *map(str, args)], capture_output=True, text=True, cwd=cwd
    )


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Stroke 3 under two names, a copy with a NaN force sample (line 101), and a heights file."""
    d = tmp_path_factory.mktemp("recs")
    shutil.copy(STROKE, d / "Stroke 3.txt")
    shutil.copy(STROKE, d / "Stroke 3 trial 1.txt")
    lines = STROKE.read_text().splitlines()
    cells = lines[100].split("\t")
    cells[2] = "NaN"
    lines[100] = "\t".join(cells)
    (d / "Stroke 9.txt").write_text("\n".join(lines) + "\n")
    (d / "heights.txt").write_text("Stroke 3\t1.525\nStroke 9\t1.7\n")
    return d


@pytest.fixture(scope="module")
def run(folder):
    out = folder / "out"
    r = _cli(folder, "--legs", "paretic", "non-paretic", "--heights", folder / "heights.txt", "-o", out)
    return r, out


def test_a_folder_with_one_bad_file(run, folder):
    r, out = run
    assert r.returncode == 0, r.stderr
    assert all((out / n).stat().st_size > 0 for n in OUTPUTS)
    # the bad file: one line naming it, the line and the column; the good ones, a plain line each (a pipe), in
    # natural order (' trial 1' sorts before '.txt')
    bad = [ln for ln in r.stderr.splitlines() if ln.startswith("skipped:")]
    assert bad == [
        f"skipped: recording {folder / 'Stroke 9.txt'}: line 101 (t = 0.99 s): paretic Fvert (N) is 'NaN'; "
        "finite numbers required"
    ]
    assert [ln for ln in r.stderr.splitlines() if ln.startswith("ip: ")] == [
        f"ip: 1/3 {folder / 'Stroke 3 trial 1.txt'}",
        f"ip: 2/3 {folder / 'Stroke 3.txt'}",
    ]
    assert "2 of 3 files analysed (1 skipped" in r.stdout
    skipped = pd.read_csv(out / "skipped.csv")
    assert list(skipped["path"]) == [str(folder / "Stroke 9.txt")] and "NaN" in skipped["reason"][0]


def test_the_command_gives_the_apis_numbers(run):
    """records.csv is the API's ip_curve of the same files; curve.csv its group curve (3-SD rule, ddof = 1)."""
    _, out = run
    rec = db.read_recording(STROKE, legs=["paretic", "non-paretic"], height=1.525)
    c = db.ip_curve([rec, rec])
    got = pd.read_csv(out / "records.csv")
    assert list(got.columns) == ["record", "subject", "leg", "f_hz", "ip_ratio", "ip_m", "gof", "masked", "excluded"]
    assert set(got["record"]) == {"Stroke 3", "Stroke 3 trial 1"} and set(got["subject"]) == {"Stroke 3"}
    want = c.table()
    np.testing.assert_allclose(got["ip_ratio"], want["ip_ratio"], rtol=1e-15)  # CSV keeps 17 digits
    np.testing.assert_allclose(got["gof"], want["gof"], rtol=1e-15)
    np.testing.assert_allclose(got["ip_m"], want["ip_ratio"] * 0.56 * 1.525, rtol=1e-14)
    pq = pd.read_parquet(out / "records.parquet")
    np.testing.assert_array_equal(pq["ip_ratio"], want["ip_ratio"])
    curve = pd.read_csv(out / "curve.csv")
    assert list(curve.columns) == ["f_hz", "n", "ip_ratio", "sd", "ip_m"]
    np.testing.assert_array_equal(curve["n"], 4)
    wide = want["ip_ratio"].to_numpy().reshape(4, 11)  # leg-records x bands
    np.testing.assert_allclose(curve["ip_ratio"], wide.mean(axis=0), rtol=1e-14)
    np.testing.assert_allclose(curve["sd"], wide.std(axis=0, ddof=1), rtol=1e-12)


def test_the_controls_fixture_by_its_columns_and_a_heights_prefix(tmp_path):
    """--columns names each leg's columns; the heights label 'Control 4' is the start of 'Control 4 trial 0'."""
    (tmp_path / "h.txt").write_text("Control 4\t1.62\nControl 40\t1.9\n")
    cols = ["--columns=d=dominant Fap (N),dominant Fvert (N),dominant CPap (m)"]
    r = _cli(CONTROL, *cols, "--heights", tmp_path / "h.txt", "--method", "cpsd_pca", "-o", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    got = pd.read_csv(tmp_path / "o/records.csv")
    want = db.ip_curve(db.read_recording(CONTROL, legs=["dominant"], height=1.62), method="cpsd_pca").table()
    assert set(got["leg"]) == {"d"} and set(got["subject"]) == {"Control 4"}
    np.testing.assert_allclose(got["ip_ratio"], want["ip_ratio"], rtol=1e-15)


def test_fit_is_the_apis_fit(tmp_path):
    r = _cli(STROKE, "--legs", "paretic", "non-paretic", "--height", "1.525", "--fit", "--mass", "86", "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    fit = pd.read_csv(tmp_path / "fit.csv")
    curve = db.ip_curve(db.read_recording(STROKE, legs=["paretic", "non-paretic"], height=1.525))
    want = db.fit_ip_curve(curve, db.body_from_mass_height(86.0, 1.525))
    for k in ("beta", "sigma_r", "omega", "rmse", "beta_grid", "omega_grid"):
        assert fit[k][0] == pytest.approx(want[k], rel=1e-12), k


def test_progress_bar_on_a_terminal():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    s = Tty()
    p = Progress(s)
    p(1, 2, "a.txt", None)
    p(2, 2, "b.txt", "recording b.txt: bad")
    text = s.getvalue()
    assert text.startswith("\r\033[Kip [" + "#" * 15 + " " * 15 + "] 1/2 a.txt")
    assert "\r\033[Kskipped: recording b.txt: bad\n" in text and text.endswith("] 2/2 b.txt\n")


@pytest.mark.parametrize(
    "args, match",
    [
        (["--legs", "paretic", "--height", "1.5", "--fit"], "error: --fit needs --mass KG"),
        (["--legs", "paretic", "--height", "152.5"], r"error: recordings: every file is bad"),
        (["--legs", "paretic", "--height", "1.5", "--method", "zip"], r"method: 'zip' is not one of"),
        (["--height", "1.5", "--columns", "a=x,y"], r"--columns 'a=x,y': expected LEG=FAP,FVERT,COP"),
    ],
)
def test_argument_errors_one_line(args, match, capsys, tmp_path):
    assert main(["ip", str(STROKE), "-o", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any(re.search(match, ln) for ln in err), err


def test_mixed_rates_are_one_error_as_in_the_workflow(tmp_path):
    lines = STROKE.read_text().splitlines()
    rows = [r.split("\t") for r in lines[1:]]
    for r in rows:
        r[0] = f"{0.8 * float(r[0]):.6f}"  # 125 Hz
    (tmp_path / "fast.txt").write_text("\n".join([lines[0], *("\t".join(r) for r in rows)]) + "\n")
    r = _cli(STROKE, tmp_path / "fast.txt", "--legs", "paretic", "--height", "1.5", "-o", tmp_path / "o")
    assert r.returncode == 2
    assert r.stderr.splitlines()[-1].startswith(
        "error: recordings group 'ip': mixed sampling rates (100 Hz: Stroke 3.txt; 125 Hz: fast.txt)"
    )


def test_help_starts_without_the_analysis():
    """``ip --help`` imports neither scipy nor pandas nor matplotlib: the command starts as fast as numpy does."""
    code = (
        "import sys\nfrom dipbalance.cli import main\ntry:\n    main(['ip', '--help'])\nexcept SystemExit as e:\n"
        "    print(e.code, *(m in sys.modules for m in ('scipy', 'pandas', 'matplotlib')), file=sys.stderr)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "--heights FILE" in r.stdout and r.stderr.split() == ["0", "False", "False", "False"], r.stderr
