"""Compare the results/ trees of the SLURM run and the local run of tests/slurm/run.sh.

- both trees hold the same parquet, CSV, JSON and Markdown files;
- every parquet file holds the same table (pyarrow ``Table.equals``: same schema and values; the
  file bytes may differ), and the same schema metadata once the wall/CPU timings are dropped;
- every CSV and Markdown file has the same text, every JSON file the same content once the timings
  are dropped (``seconds``, ``cpu_seconds``: the fit records how long it took);
- the simulate jobs went to SLURM in group jobs: ``--packed-trials`` trials in
  ceil(packed_trials / group_components) submissions, and no simulate job on its own.

PNG figures are not compared (they are drawn from the compared tables). Exit code 0 when everything
matches, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import pyarrow.parquet as pq

TIMING_KEYS = {"seconds", "cpu_seconds", "cpu_s"}
SUFFIXES = (".parquet", ".csv", ".json", ".md")


def _files(root: Path, suffix: str) -> set[Path]:
    return {p.relative_to(root) for p in root.rglob(f"*{suffix}") if p.is_file()}


def _drop_timings(obj):
    if isinstance(obj, dict):
        return {k: _drop_timings(v) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, list):
        return [_drop_timings(v) for v in obj]
    return obj


def _metadata(table) -> dict:
    out = {}
    for key, value in (table.schema.metadata or {}).items():
        try:
            out[key] = _drop_timings(json.loads(value))
        except ValueError:
            out[key] = value
    return out


def _same(suffix: str, x: Path, y: Path) -> str | None:
    """None when x and y hold the same thing, else what differs."""
    if suffix == ".parquet":
        tx, ty = pq.read_table(x), pq.read_table(y)
        if not tx.equals(ty):
            return "parquet data differ"
        if _metadata(tx) != _metadata(ty):
            return "parquet metadata differ"
    elif suffix == ".json":
        if _drop_timings(json.loads(x.read_text())) != _drop_timings(json.loads(y.read_text())):
            return "JSON differs"
    elif x.read_text() != y.read_text():
        return f"{suffix[1:].upper()} text differs"
    return None


def tree_differences(a: Path, b: Path, names=("the first run", "the second run")) -> tuple[list[str], dict]:
    """What differs between two results/ trees (files only in one, and files whose content differs), and
    how many files of each suffix were compared."""
    problems: list[str] = []
    counts = {}
    for suffix in SUFFIXES:
        fa, fb = _files(a, suffix), _files(b, suffix)
        problems += [f"only in {names[0]}: {p}" for p in sorted(fa - fb)]
        problems += [f"only in {names[1]}: {p}" for p in sorted(fb - fa)]
        same = sorted(fa & fb)
        counts[suffix] = len(same)
        problems += [f"{why}: {rel}" for rel in same if (why := _same(suffix, a / rel, b / rel))]
    return problems, counts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("slurm", type=Path, help="results/ of the SLURM run")
    ap.add_argument("local", type=Path, help="results/ of the local run")
    ap.add_argument("--group-components", type=int, required=True, help="trials per group job")
    ap.add_argument(
        "--packed-trials", type=int, required=True, help="trials simulated in the run that is checked for packing"
    )
    ap.add_argument(
        "--packed-submissions", type=int, required=True, help="SLURM submissions of the simulate group in that run"
    )
    ap.add_argument("--lone-simulate", type=int, default=0, help="simulate jobs submitted on their own (in all runs)")
    args = ap.parse_args(argv)
    problems, counts = tree_differences(args.slurm, args.local, ("the SLURM run", "the local run"))
    if counts[".parquet"] == 0:
        problems.append("no parquet files to compare")

    trials = args.packed_trials
    expected = math.ceil(trials / args.group_components)
    print(
        "compared " + ", ".join(f"{counts[s]} {s[1:]}" for s in SUFFIXES) + " files; "
        f"{trials} trials went in {args.packed_submissions} group jobs "
        f"(expected ceil({trials}/{args.group_components}) = {expected})"
    )
    if trials == 0:
        problems.append("no trials were simulated")
    if args.lone_simulate:
        problems.append(f"{args.lone_simulate} simulate jobs were submitted on their own, not grouped")
    if args.packed_submissions != expected:
        problems.append(f"{args.packed_submissions} group jobs for {trials} trials, expected {expected}")

    for p in problems:
        print("  " + p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
