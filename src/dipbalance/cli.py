"""Command line: ``python -m dipbalance inspect PATH`` and ``python -m dipbalance reruns``.

``inspect`` prints a parquet artifact's metadata, schema and a per-column summary; ``reruns`` prints
which rules an edit of each config key and each library module reruns.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import yaml

from .core.errors import ArtifactError, ConfigError, SimulationError
from .io import corrupt_message, read_metadata
from .pipeline.config import check_config
from .pipeline.stages import format_matrix


def inspect_file(path: str, out=sys.stdout) -> None:
    """Print metadata, schema and a short summary (rows, duration, per-column
    min/mean/max) of a parquet artifact."""
    meta = read_metadata(path)
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as e:
        raise ArtifactError(corrupt_message(path, e)) from None
    print(f"file: {path}", file=out)
    print(f"rows: {table.num_rows}", file=out)
    if "t" in table.column_names and table.num_rows > 1:
        t = table.column("t").to_numpy()
        print(f"duration: {t[-1] - t[0] + (t[1] - t[0]):.6g} s", file=out)
    if meta:
        print("metadata:", file=out)
        for k, v in sorted(meta.items()):
            print(f"  {k}: {json.dumps(v)}", file=out)
    print("schema:", file=out)
    for field in table.schema:
        print(f"  {field.name}: {field.type}", file=out)
    print(f"{'column':<20}{'min':>14}{'mean':>14}{'max':>14}", file=out)
    for name in table.column_names:
        col = table.column(name)
        try:
            v = col.to_numpy(zero_copy_only=False).astype(float)
        except (TypeError, ValueError):
            print(f"{name:<20}{'(non-numeric)':>42}", file=out)
            continue
        if v.size == 0 or not np.any(np.isfinite(v)):
            print(f"{name:<20}{'(empty)':>42}", file=out)
            continue
        print(f"{name:<20}{np.nanmin(v):>14.6g}{np.nanmean(v):>14.6g}{np.nanmax(v):>14.6g}", file=out)


def print_reruns(configfile: str, workflow_dir: str, out=sys.stdout) -> int:
    """Print :func:`dipbalance.pipeline.stages.format_matrix` of the validated ``configfile``."""
    root = Path(workflow_dir)
    try:
        raw = yaml.safe_load(Path(configfile).read_text())
        cfg = check_config(raw, root / "workflow/schemas/config.schema.yaml", root).config
    except (OSError, ConfigError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out.write(format_matrix(cfg, root))
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m dipbalance", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    i = sub.add_parser("inspect", help="print a parquet artifact's metadata, schema and summary")
    i.add_argument("path")
    r = sub.add_parser("reruns", help="print the rules an edit of each config key and library module reruns")
    r.add_argument("--configfile", default="config/config.yaml", help="the study (default: config/config.yaml)")
    r.add_argument("--workflow", default=".", help="the workflow's directory (default: here)")
    a = p.parse_args(argv)
    if a.cmd == "reruns":
        return print_reruns(a.configfile, a.workflow)
    # SIGTERM (Snakemake or a cluster cancelling the job) unwinds like Ctrl-C, so the temporary
    # file of an unfinished artifact is removed.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    try:
        try:
            inspect_file(a.path)
        except BrokenPipeError:  # output piped into head & co.
            sys.stderr = None
        return 0
    except (ArtifactError, SimulationError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
