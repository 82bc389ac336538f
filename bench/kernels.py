"""How much the numbers of a study change with the BLAS kernel (a stand-in for another CPU).

    python bench/kernels.py --run [KERNEL ...]   # the tiny study under each OPENBLAS_CORETYPE
                                                 # ("default": unset), each compared with the first
    python bench/kernels.py RESULTS_A RESULTS_B  # two results/ directories of the same config

``--run`` copies the project into a temporary directory per kernel (as the workflow tests do) and
runs ``snakemake --configfile config/test/tiny.yaml --cores 2`` there (``--config FILE`` for
another study); "default" is the kernel OpenBLAS picks for the CPU (the variable unset). Per
kind of artifact it prints how many files are byte-identical and the largest
absolute and relative difference of any number in them, with the file and column where it is
largest; the relative difference is taken to the column's (or JSON field's) largest magnitude, so
that values crossing zero do not dominate. Text columns (statuses, verdicts) must be equal; a
differing cell is printed. Figures are not compared. The README's "Same config, same numbers"
quotes this script's output.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from fnmatch import fnmatchcase
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
KINDS = [  # (kind, pattern under results/: fnmatch, * spans folders), the first match names a file's kind
    ("gains", "gains/**/*.json"),
    ("trials", "sim/**/*.parquet"),
    ("ip bands", "ip/**/bands.parquet"),
    ("ip summaries", "ip/**/summary.parquet"),
    ("spectral", "ip/**/spectral*.parquet"),
    ("closed form", "closed_form/*.parquet"),
    ("appendix 1", "appendix1/*.parquet"),
    ("fit grids", "fit/**/grid.parquet"),
    ("fit optima", "fit/**/optimum.json"),
    ("sensitivity", "fit/**/sensitivity.parquet"),
    ("replicates", "replicates/**/*.parquet"),
    ("table", "tables/*.csv"),  # one row per table
    ("report", "report/*.md"),  # lines that differ
]
UNCOMPARED = ("seconds", "package_version")  # run times and versions are not results


def _frame(path: Path) -> pd.DataFrame:
    if path.suffix == ".json":
        return _json_frame(json.loads(path.read_text()))
    return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)


def _leaves(obj, key=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, f"{key}.{k}" if key else k)
    elif isinstance(obj, list) and obj and all(isinstance(v, (int, float)) for v in np.ravel(obj)):
        yield key, np.asarray(obj, dtype=float).ravel()
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaves(v, f"{key}[{i}]")
    else:
        yield key, obj


def _json_frame(obj) -> pd.DataFrame:
    """One column per JSON leaf (numeric arrays flattened; other leaves as one text cell)."""
    cols = {}
    for k, v in _leaves(obj):
        is_num = isinstance(v, np.ndarray) or (isinstance(v, (int, float)) and not isinstance(v, bool))
        cols[k] = pd.Series(np.atleast_1d(v).astype(float) if is_num else [str(v)])
    return pd.DataFrame(cols)


def compare_file(a: Path, b: Path) -> tuple[float, float, str, list[str]]:
    """(largest absolute difference, largest relative to the column's scale, where, differing text cells)."""
    fa, fb = _frame(a), _frame(b)
    worst_abs, worst_rel, where, text = 0.0, 0.0, "", []
    for c in fb.columns:
        x, y = fa[c], fb[c]
        if any(u in c for u in UNCOMPARED):
            continue
        if pd.api.types.is_numeric_dtype(y) and not pd.api.types.is_bool_dtype(y):
            x, y = x.to_numpy(float), y.to_numpy(float)
            ok = np.isfinite(x) & np.isfinite(y)
            if not np.array_equal(x[~ok], y[~ok], equal_nan=True) or (np.isfinite(x) != np.isfinite(y)).any():
                text.append(f"{c}: NaN or inf in one run only")
            d = np.abs(x[ok] - y[ok])
            if d.size and d.max() > 0:
                rel = d.max() / np.abs(y[ok]).max()
                worst_abs = max(worst_abs, d.max())
                if rel > worst_rel:
                    worst_rel, where = rel, c
        elif not x.astype(str).equals(y.astype(str)):
            bad = np.flatnonzero(x.astype(str).to_numpy() != y.astype(str).to_numpy())
            text += [f"{c}[{i}]: {x.iloc[i]!r} != {y.iloc[i]!r}" for i in bad[:3]]
    return worst_abs, worst_rel, where, text


def _kind(rel: str) -> tuple[str, str] | None:
    """(kind of artifact, row of the printout: the kind, or for a table its name)."""
    kind = next((k for k, g in KINDS if fnmatchcase(rel, g)), None)
    return None if kind is None else (kind, f"table {Path(rel).stem}" if kind == "table" else kind)


def _report_lines(a: Path, b: Path) -> tuple[int, int]:
    """Lines that differ between two reports (printed), and the line count."""
    la, lb = a.read_text().splitlines(), b.read_text().splitlines()
    diff = [(x, y) for x, y in zip(la, lb) if x != y]
    for x, y in diff[:5]:
        print(f"  report line differs:\n    {x[:150]}\n    {y[:150]}")
    return len(diff) + abs(len(la) - len(lb)), len(lb)


def compare(a: Path, b: Path) -> list[dict]:
    """One row per kind of artifact: files, byte-identical, largest abs and relative difference."""
    rows: dict[str, dict] = {}
    for pb in sorted(b.rglob("*")):
        rel = pb.relative_to(b).as_posix()
        kinds = _kind(rel) if pb.is_file() else None
        if kinds is None:
            continue
        (base, kind), blank = kinds, {"files": 0, "identical": 0, "abs": 0.0, "rel": 0.0, "where": ""}
        r = rows.setdefault(kind, {"base": base, "kind": kind, **blank})
        r["files"] += 1
        pa = a / rel
        if pa.read_bytes() == pb.read_bytes():
            r["identical"] += 1
            continue
        if kind == "report":
            n, total = _report_lines(pa, pb)
            r["where"] += f"{rel}: {n} of {total} lines differ; "
            continue
        d_abs, d_rel, col, text = compare_file(pa, pb)
        r["abs"] = max(r["abs"], d_abs)
        if d_rel > r["rel"]:
            r["rel"], r["where"] = d_rel, f"{rel}: {col}"
        for t in text:
            print(f"  text differs: {rel}: {t}")
    order = [k for k, _ in KINDS]
    return sorted(rows.values(), key=lambda r: (order.index(r["base"]), r["kind"]))


def run_study(kernel: str, config: str, dest: Path) -> Path:
    from workflow_helpers import copy_project, env

    wd = copy_project(dest / kernel)
    e = env(wd)
    e.pop("OPENBLAS_CORETYPE", None)  # "default": the kernel OpenBLAS picks for this CPU
    if kernel != "default":
        e["OPENBLAS_CORETYPE"] = kernel
    cmd = [sys.executable, "-m", "snakemake", "--configfile", config, "--cores", "2", "-q"]
    subprocess.run(cmd, cwd=wd, env=e, check=True, capture_output=True)
    return wd / "results"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dirs", nargs="*", help="two results/ directories, or with --run the kernels")
    ap.add_argument("--run", action="store_true", help="run the study under each kernel named in DIRS")
    ap.add_argument("--config", default="config/test/tiny.yaml")
    args = ap.parse_args(argv)
    if args.run:
        kernels = args.dirs or ["default", "Sandybridge"]
        tmp = Path(tempfile.mkdtemp(prefix="dipbalance-kernels-"))
        dirs = [run_study(k, args.config, tmp) for k in kernels]
        names = kernels
    else:
        dirs, names = [Path(d) for d in args.dirs], args.dirs
    for d, n in zip(dirs[1:], names[1:]):
        print(f"{n} against {names[0]}")
        print(f"  {'artifact':<28}{'files':>6}{'identical':>10}{'max abs':>10}{'max rel':>10}  where (rel)")
        for r in compare(dirs[0], d):
            nums = f"{r['abs']:>10.1e}{r['rel']:>10.1e}" if r["kind"] != "report" else " " * 20
            print(f"  {r['kind']:<28}{r['files']:>6}{r['identical']:>10}{nums}  {r['where']}")


if __name__ == "__main__":
    main()
