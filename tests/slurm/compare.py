"""Compare the results/ trees of the SLURM run and the local run of tests/slurm/run.sh.

Every parquet file must hold the same table (pyarrow ``Table.equals``: same schema, schema metadata
and values; file
bytes may differ), every CSV and JSON file the same content, and both trees the same set of files.
Also checks that the simulate jobs were submitted as group jobs of ``--group-components`` trials.
Exit code 0 when everything matches, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import pyarrow.parquet as pq


def _files(root: Path, suffix: str) -> set[Path]:
    return {p.relative_to(root) for p in root.rglob(f"*{suffix}") if p.is_file()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("slurm", type=Path)
    ap.add_argument("local", type=Path)
    ap.add_argument("--group-components", type=int, required=True)
    ap.add_argument("--simulate-submissions", type=int, required=True,
                    help="number of SLURM submissions of the simulate group")
    ap.add_argument("--ungrouped-simulate", type=int, default=0,
                    help="number of simulate jobs submitted on their own")
    args = ap.parse_args(argv)
    problems: list[str] = []

    counts = {}
    for suffix in (".parquet", ".csv", ".json"):
        a, b = _files(args.slurm, suffix), _files(args.local, suffix)
        for p in sorted(a - b):
            problems.append(f"only in the SLURM run: {p}")
        for p in sorted(b - a):
            problems.append(f"only in the local run: {p}")
        same = sorted(a & b)
        counts[suffix] = len(same)
        for rel in same:
            x, y = args.slurm / rel, args.local / rel
            if suffix == ".parquet":
                tx, ty = pq.read_table(x), pq.read_table(y)
                if not tx.equals(ty, check_metadata=True):
                    problems.append(f"parquet data differ: {rel}")
            elif suffix == ".csv":
                if x.read_text() != y.read_text():
                    problems.append(f"CSV differs: {rel}")
            elif json.loads(x.read_text()) != json.loads(y.read_text()):
                problems.append(f"JSON differs: {rel}")
    if counts[".parquet"] == 0:
        problems.append("no parquet files to compare")

    trials = len(_files(args.slurm / "sim", ".parquet")) if (args.slurm / "sim").is_dir() else 0
    expected = math.ceil(trials / args.group_components)
    print(f"compared {counts['.parquet']} parquet, {counts['.csv']} CSV, {counts['.json']} JSON files; "
          f"{trials} trials in {args.simulate_submissions} simulate submissions "
          f"(expected {expected} = ceil({trials}/{args.group_components}))")
    if args.ungrouped_simulate:
        problems.append(f"{args.ungrouped_simulate} simulate jobs were submitted on their own, not grouped")
    if trials and args.simulate_submissions != expected:
        problems.append(f"{args.simulate_submissions} simulate submissions, expected {expected}")

    for p in problems:
        print("  " + p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
