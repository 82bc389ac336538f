"""Command line: ``python -m dipbalance inspect PATH`` and ``python -m dipbalance ip RECORDINGS...``.

``ip`` analyses a folder (or files) of one's own force-plate recordings without Snakemake
(:mod:`dipbalance.own`): a per-record table, the group's mean ± SD curve, a figure and, with
``--fit``, the recordings' controller fit; a progress bar over the files on a terminal (a plain line per file
otherwise), each bad file one line and left out.

``inspect`` prints an artifact's metadata, schema and a per-column summary: a Parquet file (by its
magic bytes), a CSV table or a JSON record (by the name's ending). A number column is summarised by its
min, mean and max; a text, categorical or boolean column (by its Parquet type, or its pandas type in a CSV
file, never by whether its values read as numbers) by its distinct values and the most frequent one.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .core.errors import ArtifactError, ConfigError, RecordingError, SimulationError
from .io import corrupt_message, read_json, read_metadata

PARQUET_MAGIC = b"PAR1"


def _text_summary(values) -> str:
    """``distinct values; the most frequent (its count of all)`` of a text, categorical or boolean column (ties:
    the first in sorted order); empty cells are counted apart."""
    v = np.asarray(values, dtype=object)
    present = np.array([x is not None and x == x for x in v], dtype=bool)  # x != x: NaN, pandas' empty cell
    if not present.any():
        return "(empty)"
    names, counts = np.unique(
        [json.dumps(x.item() if hasattr(x, "item") else x) for x in v[present]], return_counts=True
    )
    k = int(np.argmax(counts))
    empty = f"; {int((~present).sum())} empty" if not present.all() else ""
    return f"{len(names)} distinct; most frequent {names[k]} ({counts[k]} of {len(v)}){empty}"


def _print_columns(columns, out) -> None:
    """``name, min, mean, max`` of each ``(name, values, kind)``; a column of kind ``text``, ``categorical`` or
    ``boolean`` by :func:`_text_summary` instead."""
    print(f"{'column':<20}{'min':>14}{'mean':>14}{'max':>14}", file=out)
    for name, values, kind in columns:
        if kind != "number":
            print(f"{name:<20}  {kind}: {_text_summary(values)}", file=out)
            continue
        try:
            v = np.asarray(values).astype(float)
        except (TypeError, ValueError):
            print(f"{name:<20}  {'(non-numeric)'}", file=out)
            continue
        if v.size == 0 or not np.any(np.isfinite(v)):
            print(f"{name:<20}{'(empty)':>42}", file=out)
            continue
        print(f"{name:<20}{np.nanmin(v):>14.6g}{np.nanmean(v):>14.6g}{np.nanmax(v):>14.6g}", file=out)


def _arrow_kind(t: pa.DataType) -> str:
    if pa.types.is_dictionary(t):
        return "categorical"
    if pa.types.is_boolean(t):
        return "boolean"
    if pa.types.is_string(t) or pa.types.is_large_string(t):
        return "text"
    return "number"


def _pandas_kind(dtype) -> str:
    """The kind of a pandas column by its dtype: ``category``, bool (``b``), object or string (``O``), else number."""
    if str(dtype) == "category":
        return "categorical"
    return {"b": "boolean", "O": "text"}.get(dtype.kind, "number")


def inspect_parquet(path, out=sys.stdout) -> None:
    """Print metadata, schema and a short summary (rows, duration, per-column
    summary: :func:`_print_columns`) of a parquet artifact."""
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
    columns = ((f.name, table.column(f.name).to_numpy(zero_copy_only=False), _arrow_kind(f.type)) for f in table.schema)
    _print_columns(columns, out)


def inspect_csv(path, out=sys.stdout) -> None:
    """Print the rows, the columns with their types and a per-column summary of a CSV table
    (``#`` lines are comments, as in the human-data files)."""
    import pandas as pd  # noqa: PLC0415 - a slow import that a Parquet or JSON file does not need

    try:
        df = pd.read_csv(path, comment="#")
    except (OSError, ValueError, UnicodeDecodeError) as e:
        raise ArtifactError(f"{path} cannot be read as CSV: {e}") from None
    print(f"file: {path}", file=out)
    print(f"rows: {len(df)}", file=out)
    print("columns:", file=out)
    for name, dtype in df.dtypes.items():
        print(f"  {name}: {dtype}", file=out)
    _print_columns(((n, v.to_numpy(), _pandas_kind(v.dtype)) for n, v in df.items()), out)


def inspect_json(path, out=sys.stdout) -> None:
    """Print each top-level field of a JSON record: a scalar or short value as it is, a numeric
    array as its shape and min/mean/max, anything else as its type and size."""
    obj = read_json(path)
    print(f"file: {path}", file=out)
    if not isinstance(obj, dict):
        obj = {"(top level)": obj}
    print("fields:", file=out)
    for k, v in obj.items():
        text = json.dumps(v)
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            a = None
        if len(text) <= 80:
            print(f"  {k}: {text}", file=out)
        elif a is not None:
            print(
                f"  {k}: array {a.shape}, min {np.nanmin(a):.6g}, mean {np.nanmean(a):.6g}, max {np.nanmax(a):.6g}",
                file=out,
            )
        else:
            print(f"  {k}: {type(v).__name__} of {len(v)}, {text[:60]}...", file=out)


def inspect_file(path: str, out=sys.stdout) -> None:
    """Print a summary of the artifact at ``path``: Parquet (recognised by its first bytes), else CSV
    or JSON by the name's ending.

    Raises :class:`~dipbalance.core.errors.ArtifactError` with one line: no such file; a file that
    is neither (saying what is read); or a Parquet, CSV or JSON file that cannot be read
    (truncated or corrupted: delete it and rerun).
    """
    p = Path(path)
    if not p.exists():
        raise ArtifactError(f"no such file: {path}")
    if p.is_dir():
        raise ArtifactError(f"{path} is a directory; give one artifact file (Parquet, CSV or JSON)")
    with open(p, "rb") as f:
        head = f.read(4)
    if head == PARQUET_MAGIC:
        return inspect_parquet(path, out)
    suffix = p.suffix.lower()
    if suffix == ".csv":
        return inspect_csv(path, out)
    if suffix == ".json":
        return inspect_json(path, out)
    not_parquet = f"{path} is not a Parquet file: it does not start with {PARQUET_MAGIC!r}"
    if suffix == ".parquet":  # named as the workflow names its Parquet artifacts
        raise ArtifactError(
            f"{not_parquet}; if the workflow wrote it, it is truncated or corrupted: delete it and rerun"
        )
    raise ArtifactError(f"{not_parquet}, nor named .csv or .json; inspect reads Parquet, CSV and JSON artifacts")


IP_EPILOG = """Each file is read and checked as the workflow reads a record and estimated as its rule recording_ip:
text files with one header line (tab or comma), columns '<leg> Fap (N)', '<leg> Fvert (N)', '<leg> CPap (m)'
per leg and 'time (s)' unless --columns names them (Fap the plate's anterior-posterior shear, Fx = -Fap; CoP
in metres). Heights: --height M for every record, or --heights FILE (label<TAB>height_m; a label is a file's
name without its suffix, or the start of it: 'Control 4' for 'Control 4 trial 0.txt'). Outputs in -o DIR:
records.csv/.parquet, curve.csv/.parquet, skipped.csv, curve.png/.pdf and with --fit fit.csv."""


def _ip_parser(sub) -> None:
    i = sub.add_parser(
        "ip", help="IP curves of a folder of force-plate recordings (tables, figure, fit)", epilog=IP_EPILOG
    )
    i.add_argument("recordings", nargs="+", help="files, or folders of files of the format")
    i.add_argument("--format", choices=("text", "parquet", "c3d"), default="text")
    cols = i.add_mutually_exclusive_group()
    cols.add_argument("--legs", nargs="+", default=["left", "right"], help="leg names (default: left right)")
    cols.add_argument(
        "--columns",
        action="append",
        metavar="LEG=FAP,FVERT,COP",
        help="one leg's columns (repeat per leg); c3d: LEG=PLATFORM[,AP_AXIS,AP_SIGN]",
    )
    i.add_argument("--time", default="time (s)", help="time column (s) of text and Parquet files")
    h = i.add_mutually_exclusive_group(required=True)
    h.add_argument("--heights", metavar="FILE", help="subjects' heights: label<TAB>height_m per line")
    h.add_argument("--height", metavar="M", type=float, help="one height (m) for every record")
    i.add_argument("--method", default="bpf_geom", help="one of the six IP definitions (default bpf_geom)")
    i.add_argument("--fit", type=int, nargs="?", const=3, default=0, choices=(2, 3), help="fit 3 (or 2) parameters")
    i.add_argument("--mass", type=float, metavar="KG", help="the group's mean mass (kg), for --fit")
    i.add_argument("-o", "--out", default="ip_results", metavar="DIR", help="output folder (default ip_results)")


def _columns(specs, fmt: str) -> dict | None:
    """``--columns LEG=A,B,C`` as ``{leg: {fap, fvert, cop}}`` (c3d: ``{platform, ap_axis, ap_sign}``)."""
    if not specs:
        return None
    keys, kinds = (
        (("platform", "ap_axis", "ap_sign"), (int, str, int)) if fmt == "c3d" else (("fap", "fvert", "cop"), (str,) * 3)
    )
    out = {}
    for spec in specs:
        leg, _, rest = spec.partition("=")
        parts = rest.split(",")
        if not leg or not rest or len(parts) > 3 or (fmt != "c3d" and len(parts) != 3):
            form = "LEG=PLATFORM[,AP_AXIS,AP_SIGN]" if fmt == "c3d" else "LEG=FAP,FVERT,COP"
            raise ConfigError(f"--columns {spec!r}: expected {form}")
        out[leg] = {k: kind(v.strip()) for k, kind, v in zip(keys, kinds, parts)}
    return out


class Progress:
    """The files done: on a terminal one bar redrawn in place, otherwise a plain line per file; a bad file is
    one line either way."""

    def __init__(self, stream=sys.stderr):
        self.stream, self.tty = stream, stream.isatty()

    def __call__(self, k: int, n: int, path, error) -> None:
        if error:
            print(("\r\033[K" if self.tty else "") + f"skipped: {error}", file=self.stream)
        if self.tty:
            bar = "#" * (30 * k // n)
            end = "\n" if k == n else ""
            print(f"\r\033[Kip [{bar:<30}] {k}/{n} {Path(path).name}", end=end, file=self.stream, flush=True)
        elif not error:
            print(f"ip: {k}/{n} {path}", file=self.stream)


def run_ip_command(a) -> int:
    """``python -m dipbalance ip``: the options in, :func:`dipbalance.own.run_ip`, the outputs named."""
    from . import own  # noqa: PLC0415 - the analysis' imports (scipy, pandas, matplotlib) after parsing
    from .recordings_io import read_heights  # noqa: PLC0415 - as the line above

    if a.fit and a.mass is None:
        raise ConfigError("--fit needs --mass KG, the group's mean mass (the body of the fit)")
    heights = read_heights(a.heights) if a.heights else None
    columns = _columns(a.columns, a.format)
    legs = tuple(columns or a.legs)
    options = own.ReadOptions(a.format, legs, columns, a.time, a.height, heights, a.method, a.fit, a.mass)
    files = own.files_of(a.recordings, a.format, skip=[a.heights] if a.heights else [])
    result = own.run_ip(files, options, a.out, Progress())
    n_bad = len(result["skipped"])
    print(f"{len(files) - n_bad} of {len(files)} files analysed ({n_bad} skipped, listed in skipped.csv); wrote:")
    for p in result["written"]:
        print(f"  {p}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m dipbalance", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    i = sub.add_parser("inspect", help="print a Parquet, CSV or JSON artifact's metadata, schema and summary")
    i.add_argument("path")
    _ip_parser(sub)
    a = p.parse_args(argv)
    # SIGTERM (Snakemake or a cluster cancelling the job) unwinds like Ctrl-C, so the temporary
    # file of an unfinished artifact is removed.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    try:
        try:
            if a.cmd == "ip":
                return run_ip_command(a)
            inspect_file(a.path)
        except BrokenPipeError:  # output piped into head & co.
            sys.stderr = None
        return 0
    except (ArtifactError, SimulationError, ConfigError, RecordingError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
