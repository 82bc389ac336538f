"""Force-plate recordings in: text (tab or comma, one header line), Parquet and C3D files, a manifest
or a file-name pattern naming each record's subject, trial and height, and one clear error per bad
input (the io layer, beside :mod:`dipbalance.io`).

A record is one file holding, for each leg, the anterior-posterior shear ``Fap`` (N), the vertical
force ``Fvert`` (N) and the anterior-posterior centre of pressure ``CPap`` (m) at a uniform rate.
Where the columns are is a :class:`RecordingSource`: a column name per quantity and leg (text and
Parquet), or a force platform per leg (C3D, read with ``ezc3d``, which computes the centre of
pressure from the platform's forces, moments and origin). Every problem raises
:class:`~dipbalance.core.errors.RecordingError` naming the file and the row or time:
a missing column (with the columns found), a non-increasing or non-uniform time column, a NaN or
infinite sample, a leg's ``Fvert <= 0`` (a foot off its plate), mixed rates in a group, a subject
without a height, an unreadable file.
"""

from __future__ import annotations

import csv
import fnmatch
import json
import re
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import ezc3d
import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from .core.errors import RecordingError
from .io import META_KEY, atomic_path, json_safe

__all__ = [
    "FORMATS",
    "LegColumns",
    "C3DLeg",
    "RecordingSource",
    "RecordEntry",
    "Record",
    "POSTSTROKE_LEGS",
    "CONTROLS_LEGS",
    "read_columns",
    "read_record",
    "read_manifest",
    "read_heights",
    "entries_from_pattern",
    "check_rates",
    "glob_files",
    "write_record_parquet",
    "convert_text_to_parquet",
    "column_names",
    "source_from_config",
    "entries_from_config",
]

FORMATS = ("text", "parquet", "c3d")


@dataclass(frozen=True)
class LegColumns:
    """Column names of one leg's ``Fap`` (N), ``Fvert`` (N) and ``CPap`` (m) in a text or Parquet file."""

    fap: str
    fvert: str
    cop: str


@dataclass(frozen=True)
class C3DLeg:
    """One leg's force platform in a C3D file.

    Attributes
    ----------
    platform : int
        1-based index of the platform (``FORCE_PLATFORM:USED`` order).
    ap_axis : {"x", "y"}
        The lab axis that points anterior-posterior.
    ap_sign : {1, -1}
        ``+1`` if that axis points anterior, ``-1`` if posterior.
    """

    platform: int
    ap_axis: str = "y"
    ap_sign: int = 1


@dataclass(frozen=True)
class RecordingSource:
    """Where a group's files keep their signals.

    Attributes
    ----------
    format : {"text", "parquet", "c3d"}
    legs : mapping of leg name to LegColumns (text, parquet) or C3DLeg (c3d)
    time : str
        Time column (s) of text and Parquet files; C3D files give their own rate.
    """

    format: str
    legs: Mapping = field(default_factory=dict)
    time: str = "time (s)"

    def __post_init__(self):
        if self.format not in FORMATS:
            raise ValueError(f"recordings format {self.format!r} is not one of {list(FORMATS)}")
        kind = C3DLeg if self.format == "c3d" else LegColumns
        bad = [k for k, v in self.legs.items() if not isinstance(v, kind)]
        if not self.legs or bad:
            raise ValueError(f"recordings legs: each leg needs a {kind.__name__} for format {self.format!r}")


def _legs(*names: str) -> dict:
    return {n: LegColumns(f"{n} Fap (N)", f"{n} Fvert (N)", f"{n} CPap (m)") for n in names}


#: Column map of the post-stroke files (Bartloff et al. 2024): paretic and non-paretic leg.
POSTSTROKE_LEGS = _legs("paretic", "non-paretic")
#: Column map of the control files (dos Santos et al. 2017): dominant and non-dominant leg.
CONTROLS_LEGS = _legs("dominant", "non-dominant")


@dataclass(frozen=True)
class RecordEntry:
    """One record of a group: its file, subject, trial and the subject's height (m)."""

    path: str
    subject: str
    trial: str
    height_m: float


@dataclass(frozen=True)
class Record:
    """One read and checked record.

    Attributes
    ----------
    entry : RecordEntry
    fs : float
        Sampling rate (Hz).
    legs : dict
        Leg name -> ``(fap, fvert, cop)`` float64 arrays (N, N, m).
    """

    entry: RecordEntry
    fs: float
    legs: dict


def _text_delimiter(path: Path) -> str:
    try:
        with open(path, newline="") as f:
            head = f.readline()
    except (OSError, UnicodeDecodeError) as e:
        raise RecordingError(f"recording {path}: cannot be read: {e}") from None
    return "\t" if "\t" in head else ","


def read_columns(path, fmt: str, names: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """All (or ``names``) columns of a text or Parquet recording as float64 arrays, in file order.

    Text: one header line, tab- or comma-separated (the header decides), numbers parsed with
    correct rounding (pyarrow), so a float64 Parquet copy is bit-identical to the parsed text.
    """
    path = Path(path)
    try:
        if fmt == "text":
            opts = pacsv.ParseOptions(delimiter=_text_delimiter(path))
            table = pacsv.read_csv(path, parse_options=opts)
        else:
            table = pq.read_table(path)
    except (OSError, pa.ArrowException) as e:
        raise RecordingError(f"recording {path}: cannot be read as {fmt}: {e}") from None
    found = [c.strip() for c in table.column_names]
    table = table.rename_columns(found)
    want = list(found if names is None else names)
    missing = [c for c in want if c not in found]
    if missing:
        raise RecordingError(f"recording {path}: no column {missing}; columns found: {found}")
    out = {}
    for c in want:
        col = table.column(c)
        if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type)):
            raise RecordingError(f"recording {path}: column {c!r} is {col.type}, not numbers")
        out[c] = col.to_numpy(zero_copy_only=False).astype(np.float64)
    return out


#: The C3D header's last-frame word when the file has more frames than 16 bits count (kept elsewhere then).
_C3D_LONG = 0xFFFF


def _c3d_header_frames(path: Path) -> int | None:
    """The number of frames a C3D file's own header announces (words 4 and 5: first and last frame, in the
    byte order of the processor type its parameter section names: 86 = MIPS, big-endian; else little-endian),
    or None where the header cannot say (a count beyond 16 bits)."""
    with open(path, "rb") as f:
        head = f.read(512)
        f.seek(512 * (head[0] - 1) + 3)
        processor = f.read(1)
    order = ">" if processor == b"\x56" else "<"
    first, last = struct.unpack(order + "2H", head[6:10])
    return None if last == _C3D_LONG else last - first + 1


def _c3d_read(path: Path):
    """``(ezc3d.c3d, rate)``; a file ezc3d cannot parse, or one that holds fewer frames than its header
    announces (ezc3d reads a truncated file's frames silently), is a :class:`RecordingError` naming it."""
    try:
        c = ezc3d.c3d(str(path), extract_forceplat_data=True)
        fs = float(c["parameters"]["ANALOG"]["RATE"]["value"][0])
        announced = _c3d_header_frames(path)
    except (RuntimeError, ValueError, KeyError, IndexError, OSError, struct.error) as e:
        raise RecordingError(f"recording {path}: unreadable C3D file: {e}") from None
    h = c["header"]["points"]
    held = int(h["last_frame"]) - int(h["first_frame"]) + 1
    if announced is not None and held < announced:
        raise RecordingError(
            f"recording {path}: unreadable C3D file: truncated: its header announces {announced} frames, "
            f"the file holds {held}"
        )
    return c, fs


def _c3d_legs(path: Path, legs: Mapping) -> tuple[float, dict]:
    c, fs = _c3d_read(path)
    platforms = c["data"]["platform"]
    out = {}
    for name, leg in legs.items():
        if not 1 <= leg.platform <= len(platforms):
            raise RecordingError(
                f"recording {path}: leg {name!r} names force platform {leg.platform}; the file has {len(platforms)}"
            )
        p = platforms[leg.platform - 1]
        scale = {"mm": 1e-3, "m": 1.0}.get(str(p["unit_position"]).strip())
        if scale is None:
            raise RecordingError(f"recording {path}: platform position unit {p['unit_position']!r}; allowed: mm, m")
        ax = "xyz".index(leg.ap_axis)
        # ezc3d gives the force on the plate; the ground reaction force on the foot is its negative
        out[name] = (-leg.ap_sign * p["force"][ax], -p["force"][2], leg.ap_sign * p["center_of_pressure"][ax] * scale)
    return fs, out


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _check_time(path: Path, t: np.ndarray) -> float:
    """The rate of a strictly increasing, uniform time column (s); rows count from 1 after the header."""
    if len(t) < 2:
        raise RecordingError(f"recording {path}: {len(t)} sample(s); a record needs a time series")
    dt = np.diff(t)
    if np.any(~np.isfinite(t)):
        i = _first(~np.isfinite(t))
        raise RecordingError(f"recording {path}: time is {float(t[i])} in row {i + 1}; finite times required")
    if np.any(dt <= 0):
        i = _first(dt <= 0) + 1
        raise RecordingError(
            f"recording {path}: time does not increase at row {i + 1} ({t[i - 1]:g} s then {t[i]:g} s)"
        )
    step = (t[-1] - t[0]) / (len(t) - 1)
    off = np.abs(dt - step) > 1e-3 * step
    if np.any(off):
        i = _first(off) + 1
        raise RecordingError(
            f"recording {path}: non-uniform time at row {i + 1} (t = {t[i]:g} s: step {dt[i - 1]:g} s, "
            f"the record's mean step {step:g} s); resample it first"
        )
    return float(np.round(1.0 / step, 6))


def _check_legs(path: Path, t, legs: Mapping, columns: Mapping) -> None:
    for name, (fap, fvert, cop) in legs.items():
        for label, x in zip(columns[name], (fap, fvert, cop)):
            if len(x) != len(t):
                raise RecordingError(f"recording {path}: {label} has {len(x)} samples, time has {len(t)}")
            if not np.all(np.isfinite(x)):
                i = _first(~np.isfinite(x))
                raise RecordingError(f"recording {path}: {label} is {float(x[i])} in row {i + 1} (t = {t[i]:g} s)")
        if np.any(fvert <= 0):
            i = _first(fvert <= 0)
            raise RecordingError(
                f"recording {path}: leg {name!r} vertical force {fvert[i]:g} N <= 0 in row {i + 1} "
                f"(t = {t[i]:g} s): the foot is off its plate; a leg's Fvert must stay > 0"
            )


def read_record(entry: RecordEntry, source: RecordingSource) -> Record:
    """Read and check one record (:class:`Record`); every problem is one :class:`RecordingError`."""
    path = Path(entry.path)
    if not (np.isfinite(entry.height_m) and entry.height_m > 0):
        raise RecordingError(f"recording {path}: subject {entry.subject!r} has height {entry.height_m!r}; need > 0 m")
    if source.format == "c3d":
        fs, legs = _c3d_legs(path, source.legs)
        t = np.arange(len(next(iter(legs.values()))[0])) / fs
        labels = {n: (f"{n} Fap", f"{n} Fvert", f"{n} CPap") for n in legs}
    else:
        labels = {n: (c.fap, c.fvert, c.cop) for n, c in source.legs.items()}
        cols = read_columns(path, source.format, [source.time, *[c for v in labels.values() for c in v]])
        t = cols[source.time]
        fs = _check_time(path, t)
        legs = {n: tuple(cols[c] for c in v) for n, v in labels.items()}
    if source.format == "c3d":
        _check_time(path, t)
    _check_legs(path, t, legs, labels)
    return Record(entry=entry, fs=fs, legs=legs)


def check_rates(group: str, records: Iterable[Record]) -> float:
    """The one sampling rate of a group's records; mixed rates are an error naming them."""
    rates: dict[float, list[str]] = {}
    for r in records:
        rates.setdefault(r.fs, []).append(Path(r.entry.path).name)
    if len(rates) > 1:
        listed = "; ".join(
            f"{fs:g} Hz: {', '.join(names[:3])}{' ...' if len(names) > 3 else ''}" for fs, names in rates.items()
        )
        raise RecordingError(f"recordings group {group!r}: mixed sampling rates ({listed}); resample to one rate")
    return next(iter(rates))


def read_manifest(path) -> list[RecordEntry]:
    """A manifest CSV with columns ``subject, trial, path, height_m`` (paths relative to the manifest)."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(line for line in f if not line.lstrip().startswith("#")))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise RecordingError(f"manifest {path}: cannot be read as CSV: {e}") from None
    need = ["subject", "trial", "path", "height_m"]
    found = list(rows[0].keys()) if rows else []
    if not rows or not set(need) <= set(found):
        raise RecordingError(f"manifest {path}: columns {found}; required: {need} and one row per record")
    out = []
    for i, r in enumerate(rows, start=2):
        try:
            h = float(r["height_m"])
        except (TypeError, ValueError):
            h = float("nan")
        if not (np.isfinite(h) and h > 0):
            raise RecordingError(
                f"manifest {path}: row {i} (subject {r['subject']!r}) has height_m {r['height_m']!r}; "
                "a height > 0 m is required"
            )
        out.append(RecordEntry(str(path.parent / r["path"]), r["subject"].strip(), r["trial"].strip(), h))
    return out


def read_heights(path) -> dict[str, float]:
    """Subject heights from a two-column text file (``label<TAB>height_m`` per line; a label may repeat,
    once per record, with the same height)."""
    path = Path(path)
    out: dict[str, float] = {}
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise RecordingError(f"heights {path}: cannot be read: {e}") from None
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        label, _, value = line.rpartition("\t")
        try:
            h = float(value)
        except ValueError:
            raise RecordingError(f"heights {path}: line {i} {line!r} is not 'label<TAB>height_m'") from None
        if out.get(label.strip(), h) != h:
            raise RecordingError(f"heights {path}: line {i}: {label!r} has heights {out[label.strip()]} and {h}")
        out[label.strip()] = h
    return out


def entries_from_pattern(
    paths: Iterable, pattern: str, heights: Mapping[str, float], subject_label: str = "{subject}"
) -> list[RecordEntry]:
    """Records named by a file-name pattern: ``pattern`` a regular expression with the groups
    ``subject`` and (optionally) ``trial`` matched against each file name; the height is
    ``heights[subject_label.format(subject=...)]``."""
    rx = re.compile(pattern)
    out = []
    for p in sorted(map(Path, paths), key=lambda p: _natural(p.name)):
        m = rx.fullmatch(p.name)
        if m is None:
            raise RecordingError(f"recording {p}: file name does not match the pattern {pattern!r}")
        subject = m["subject"]
        trial = m.groupdict().get("trial") or "0"
        label = subject_label.format(subject=subject)
        if label not in heights:
            raise RecordingError(f"recording {p}: subject {label!r} has no height (heights given for {len(heights)})")
        out.append(RecordEntry(str(p), label, trial, float(heights[label])))
    return out


def _natural(name: str) -> list:
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", name)]


def glob_files(folder, glob: str) -> list[Path]:
    """Files of ``folder`` matching ``glob`` (shell pattern), in natural order."""
    return sorted((p for p in Path(folder).iterdir() if fnmatch.fnmatch(p.name, glob)), key=lambda p: _natural(p.name))


def write_record_parquet(path, columns: Mapping[str, np.ndarray], metadata: Mapping) -> None:
    """A recording's columns as float64 Parquet (zstd level 19, BYTE_STREAM_SPLIT), bit-identical on reading
    back, with ``metadata`` (the source) as JSON under the key ``dipbalance``."""
    arrays = {k: pa.array(np.asarray(v, dtype=np.float64)) for k, v in columns.items()}
    table = pa.table(arrays).replace_schema_metadata({META_KEY: json.dumps(json_safe(metadata), sort_keys=True)})
    with atomic_path(path) as tmp:
        pq.write_table(
            table, tmp, compression="zstd", compression_level=19, use_dictionary=False, use_byte_stream_split=True
        )


def convert_text_to_parquet(src, dst, metadata: Mapping) -> dict[str, np.ndarray]:
    """A text recording as float64 Parquet (:func:`write_record_parquet`), checked to read back
    bit-identical to the parsed text; returns the columns."""
    cols = read_columns(src, "text")
    write_record_parquet(dst, cols, {**metadata, "converted_from": Path(src).name})
    back = read_columns(dst, "parquet")
    if list(back) != list(cols) or not all(np.array_equal(back[k], cols[k]) for k in cols):
        raise RecordingError(f"recording {dst}: does not read back equal to {src}")
    return cols


def column_names(path, fmt: str) -> list[str]:
    """The column names of a text (its header line) or Parquet (its schema) recording, without reading
    the data: the config check's look at every file before any job runs."""
    path = Path(path)
    try:
        if fmt == "parquet":
            return [c.strip() for c in pq.read_schema(path).names]
        with open(path, newline="") as f:
            head = f.readline()
    except (OSError, UnicodeDecodeError, pa.ArrowException) as e:
        raise RecordingError(f"recording {path}: cannot be read as {fmt}: {e}") from None
    return [c.strip() for c in head.rstrip("\r\n").split(_text_delimiter(path))]


def source_from_config(fmt: str, columns: Mapping, time: str) -> RecordingSource:
    """A :class:`RecordingSource` from a config group's ``format``, ``columns`` (leg -> ``{fap, fvert,
    cop}`` for text and Parquet, ``{platform, ap_axis, ap_sign}`` for C3D) and ``time`` column."""
    kind = C3DLeg if fmt == "c3d" else LegColumns
    names = [f.name for f in fields(kind)]
    return RecordingSource(
        fmt, {leg: kind(**{k: spec[k] for k in names if k in spec}) for leg, spec in columns.items()}, time
    )


def entries_from_config(files: Mapping, base_dir=".") -> list[RecordEntry]:
    """The records of a config group's ``files``: ``{manifest}`` (a CSV, :func:`read_manifest`) or
    ``{glob, pattern, heights, subject_label}`` (files matched by ``glob``, named by ``pattern``,
    heights from the ``heights`` file: :func:`entries_from_pattern`); paths relative to ``base_dir``."""
    base = Path(base_dir)
    if "manifest" in files:
        return read_manifest(base / files["manifest"])
    folder, _, glob = str(base / files["glob"]).rpartition("/")
    paths = glob_files(folder, glob)
    if not paths:
        raise RecordingError(f"recordings glob {files['glob']!r}: no file matches in {folder}")
    return entries_from_pattern(paths, files["pattern"], read_heights(base / files["heights"]), files["subject_label"])
