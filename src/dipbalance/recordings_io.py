"""Force-plate recordings in: text (tab or comma, one header line), Parquet and C3D files, a manifest
or a file-name pattern naming each record's subject, trial and height, and one clear error per bad
input (the io layer, beside :mod:`dipbalance.io`).

A record is one file holding, for each leg, the anterior-posterior shear ``Fap`` (N), the vertical
force ``Fvert`` (N) and the anterior-posterior centre of pressure ``CPap`` (m) at a uniform rate.
Where the columns are is a :class:`RecordingSource`: a column name per quantity and leg (text and
Parquet), or a force platform per leg (C3D, read with ``ezc3d``, which computes the centre of
pressure from the platform's forces, moments and origin). Every problem raises
:class:`~dipbalance.core.errors.RecordingError` naming the file, the sample (in a text file the line an
editor shows, the header being line 1; in Parquet the row, in C3D the frame) with its time, the value and
what is allowed: an empty file or a header without data, a missing column (with the columns found), text
where a number belongs, a NaN or infinite sample, a time that does not increase or is not uniform (against
the record's median step), a leg's ``Fvert <= 0`` (a foot off its plate), mixed rates in a group, a subject
without a height or with one that is not a height in metres (:func:`implausible`), an unreadable file.

The config check looks at every record before any job runs (:func:`check_record`); a
:class:`RecordCheckCache` keeps what each file's check found, keyed by the file's size and modification time,
so that a start reads only the files that changed. A group's files are :func:`group_files`: its records,
and the files its glob matches that are not records (a name the pattern does not match, the heights file);
a config group of recordings, its records and how to read them, is a :class:`RecordingGroup`.
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import math
import re
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from functools import cached_property
from pathlib import Path

import ezc3d
import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from .core.errors import ConfigError, RecordingError
from .io import META_KEY, atomic_path, json_safe, read_csv_rows, write_json

__all__ = [
    "FORMATS",
    "LegColumns",
    "C3DLeg",
    "RecordingSource",
    "RecordEntry",
    "Record",
    "RecordSummary",
    "Heights",
    "GroupFiles",
    "RecordingGroup",
    "RecordCheckCache",
    "POSTSTROKE_LEGS",
    "CONTROLS_LEGS",
    "PLAUSIBLE",
    "implausible",
    "COP_LIMITS",
    "cop_not_in_metres",
    "check_signals",
    "read_legs",
    "read_columns",
    "read_record",
    "check_record",
    "read_manifest",
    "read_heights",
    "entries_from_pattern",
    "check_rates",
    "glob_files",
    "natural_key",
    "group_files",
    "on_bad_record",
    "write_record_parquet",
    "convert_text_to_parquet",
    "column_names",
    "check_columns",
    "leg_kind",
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
    """One record of a group: its file, subject, trial and the subject's height (m), and where the height
    was read (``height_from``: the manifest or heights file and its line; for messages)."""

    path: str
    subject: str
    trial: str
    height_m: float
    height_from: str = ""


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


@dataclass(frozen=True)
class RecordSummary:
    """What the check of one record found (:func:`check_record`): its entry, its samples and rate (Hz)."""

    entry: RecordEntry
    n: int
    fs: float


#: Plausible values of a person's height and mass: what the value must be, its range and unit, and the units
#: (with their factor to the right one) that a value outside the range may have been given in.
PLAUSIBLE = {
    "height": ("a height in metres", (0.5, 2.5), "m", (("cm", 0.01), ("mm", 0.001), ("feet", 0.3048))),
    "mass": ("a mass in kg", (10.0, 250.0), "kg", (("g", 0.001), ("lb", 0.45359237))),
    "CoM height": ("a CoM height in metres", (0.25, 1.5), "m", (("cm", 0.01), ("mm", 0.001))),
}


def implausible(kind: str, value: float) -> str | None:
    """Why ``value`` is not a person's height (m) or mass (kg) (``kind``: :data:`PLAUSIBLE`), naming the unit
    it may be in; None if it is one. ``implausible("height", 162)`` is ``"is not a height in metres
    (0.5-2.5 m): a height in cm?"``."""
    what, (lo, hi), unit, others = PLAUSIBLE[kind]
    x = float(value)
    if math.isfinite(x) and lo <= x <= hi:
        return None
    guess = next((u for u, factor in others if lo <= x * factor <= hi), None)
    return f"is not {what} ({lo:g}-{hi:g} {unit})" + (f": a {kind} in {guess}?" if guess else "")


#: A CoP in metres in a plate's frame: every sample within ``max_abs`` of the plate's origin, and a travel
#: (peak to peak) of at most ``max_span``, a foot's length, since the CoP under the feet cannot leave them.
COP_LIMITS = {"max_abs": 2.0, "max_span": 0.4}


def cop_not_in_metres(cop) -> str | None:
    """Why the CoP samples ``cop`` are not a CoP in metres (:data:`COP_LIMITS`), naming the unit they may be in;
    None if they can be one. ``cop_not_in_metres([21.0, 23.5])`` is ``"spans 2.5 (|CoP| up to 23.5), not a CoP in
    metres (|CoP| <= 2 m, travel <= 0.4 m): a CoP in cm?"``."""
    x = np.asarray(cop, dtype=float)
    span, top = float(np.ptp(x)), float(np.max(np.abs(x)))
    lo, hi = COP_LIMITS["max_span"], COP_LIMITS["max_abs"]
    if span <= lo and top <= hi:
        return None
    guess = next((u for u, k in (("cm", 0.01), ("mm", 0.001)) if span * k <= lo and top * k <= hi), None)
    return f"spans {span:g} (|CoP| up to {top:g}), not a CoP in metres (|CoP| <= {hi:g} m, travel <= {lo:g} m)" + (
        f": a CoP in {guess}?" if guess else ""
    )


def _text_delimiter(path: Path) -> str:
    try:
        with open(path, newline="") as f:
            head = f.readline()
    except (OSError, UnicodeDecodeError) as e:
        raise RecordingError(f"recording {path}: cannot be read: {e}") from None
    return "\t" if "\t" in head else ","


@dataclass(frozen=True)
class _Where:
    """How one record's messages name a sample: in a text file the line an editor shows (the header is line 1,
    blank lines count; pyarrow skips them) and the cell as written there; in Parquet the row, in C3D the frame;
    with the sample's time where it is known. Only messages use it, so reading the lines again costs nothing
    for a good record."""

    path: Path
    fmt: str
    t: np.ndarray | None = None
    time: str | None = None

    @cached_property
    def _lines(self) -> list[tuple[int, str]]:
        with open(self.path, newline="") as f:
            numbered = [(k, line.rstrip("\r\n")) for k, line in enumerate(f, start=1)]
        return [(k, line) for k, line in numbered[1:] if line]

    def at(self, i: int, time: bool = True) -> str:
        """``"line 1502 (t = 15.01 s)"`` for data row ``i`` (0-based); without the time if ``time`` is false."""
        if self.fmt == "array":
            place = f"sample {i}"
        elif self.fmt == "text":
            place = f"line {self._lines[i][0]}"
        else:
            place = f"{'frame' if self.fmt == 'c3d' else 'row'} {i + 1}"
        if not time or self.t is None or not np.isfinite(self.t[i]):
            return place
        return f"{place} (t = {self.t[i]:g} s)"

    def value(self, i: int, column: str, x) -> str:
        """Sample ``x`` of column ``column`` in data row ``i``: as written in a text file, else the number."""
        if self.fmt != "text":
            return f"{x:g}" if isinstance(x, float) else repr(x)
        cells = self._lines[i][1].split(_text_delimiter(self.path))
        k = column_names(self.path, "text").index(column)
        return repr(cells[k].strip()) if k < len(cells) else "missing"


def _is_empty(path: Path) -> bool:
    """Whether a text file holds nothing but white space (the first kilobyte decides: a header is shorter)."""
    with open(path, "rb") as f:
        return not f.read(1024).strip()


def _empty(path: Path) -> RecordingError:
    return RecordingError(f"recording {path}: the file is empty; a record needs a header line and one line per sample")


def check_columns(path, fmt: str, want: Sequence[str], found: Sequence[str]) -> None:
    """The error naming the columns of ``want`` that a recording does not have (``found``: its columns)."""
    missing = [c for c in want if c not in found]
    if missing:
        where = " in its header (line 1)" if fmt == "text" else ""
        raise RecordingError(f"recording {path}: no column {missing}{where}; columns found: {list(found)}")


def _read_table(path: Path, fmt: str, as_text: bool = False) -> pa.Table:
    """The file as an Arrow table (text: every column as strings if ``as_text``)."""
    try:
        if fmt != "text":
            return pq.read_table(path)
        if _is_empty(path):
            raise _empty(path)
        delimiter = _text_delimiter(path)
        convert = pacsv.ConvertOptions()
        if as_text:
            names = column_names(path, fmt)
            convert = pacsv.ConvertOptions(column_types={n: pa.string() for n in names}, strings_can_be_null=True)
        return pacsv.read_csv(path, parse_options=pacsv.ParseOptions(delimiter=delimiter), convert_options=convert)
    except pa.ArrowInvalid as e:
        if "conversion error" in str(e) and not as_text:  # text where pyarrow's first block had numbers
            return _read_table(path, fmt, as_text=True)
        raise RecordingError(f"recording {path}: cannot be read as {fmt}: {e}") from None
    except (OSError, pa.ArrowException) as e:
        raise RecordingError(f"recording {path}: cannot be read as {fmt}: {e}") from None


def _numbers(values: list) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64)


def _is_number(v) -> bool:
    try:
        float(v)
    except (TypeError, ValueError):
        return False
    return True


def _as_numbers(path: Path, fmt: str, table: pa.Table, column: str, time: str | None) -> np.ndarray:
    """A column as float64; one that does not hold numbers is an error naming its first cell that is not one (in
    an empty column its first cell), with the line and the time of column ``time``."""
    col = table.column(column)
    if pa.types.is_floating(col.type) or pa.types.is_integer(col.type):
        return col.to_numpy(zero_copy_only=False).astype(np.float64)
    values = col.to_pylist()
    bad = next((k for k, v in enumerate(values) if v is not None and not _is_number(v)), None)
    if bad is None and not pa.types.is_null(col.type):  # numbers read as text, because another column holds text
        return _numbers(values)
    i = bad or 0
    t = None
    if time and time != column and time in table.column_names:
        tv = table.column(time).to_pylist()
        t = _numbers([v if _is_number(v) else None for v in tv])
    where = _Where(path, fmt, t)
    raise RecordingError(
        f"recording {path}: {where.at(i)}: {column} is {where.value(i, column, values[i])}, not a number; "
        "numbers required"
    )


def read_columns(path, fmt: str, names: Sequence[str] | None = None, time: str | None = None) -> dict[str, np.ndarray]:
    """All (or ``names``) columns of a text or Parquet recording as float64 arrays, in file order.

    Text: one header line, tab- or comma-separated (the header decides), numbers parsed with
    correct rounding (pyarrow), so a float64 Parquet copy is bit-identical to the parsed text. An empty file,
    a header without data, a missing column or a cell that is not a number is a :class:`RecordingError`
    naming the file (and the line, with the time of the column ``time`` where it is read).
    """
    path = Path(path)
    table = _read_table(path, fmt)
    found = [c.strip() for c in table.column_names]
    table = table.rename_columns(found)
    if table.num_rows == 0:
        what = "line 1 is its header and no data line follows" if fmt == "text" else "it has 0 rows"
        raise RecordingError(
            f"recording {path}: {what}; a record needs one {'line' if fmt == 'text' else 'row'} per sample"
        )
    want = list(found if names is None else names)
    check_columns(path, fmt, want, found)
    return {c: _as_numbers(path, fmt, table, c, time) for c in want}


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


def _check_time(where: _Where, t: np.ndarray) -> float:
    """The rate (Hz) of a strictly increasing, uniform time column (s): every step within 0.1 % of the median
    step (the mean would be pulled by a gap); the rate is that of the mean step, exact for a uniform record."""
    path = where.path
    if len(t) < 2:
        raise RecordingError(f"recording {path}: {len(t)} sample(s); a record needs a time series")
    if np.any(~np.isfinite(t)):
        i = _first(~np.isfinite(t))
        shown = where.value(i, where.time, t[i]) if where.fmt == "text" and where.time else f"{t[i]:g}"
        raise RecordingError(f"recording {path}: {where.at(i, time=False)}: time is {shown}; finite times required")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = _first(dt <= 0) + 1
        raise RecordingError(
            f"recording {path}: {where.at(i, time=False)}: time does not increase ({t[i - 1]:g} s then {t[i]:g} s); "
            "times must increase strictly"
        )
    median = float(np.median(dt))
    off = np.abs(dt - median) > 1e-3 * median
    if np.any(off):
        i = _first(off) + 1
        raise RecordingError(
            f"recording {path}: {where.at(i)}: time step {dt[i - 1]:g} s (from {t[i - 1]:g} s), the record's "
            f"median step {median:g} s: non-uniform time; resample it first"
        )
    return float(np.round((len(t) - 1) / (t[-1] - t[0]), 6))


def _check_legs(where: _Where, legs: Mapping, columns: Mapping) -> None:
    """Every sample of every leg finite, each leg's ``Fvert > 0`` and its CoP in metres (:func:`cop_not_in_metres`)."""
    path = where.path
    for name, (fap, fvert, cop) in legs.items():
        for label, x in zip(columns[name], (fap, fvert, cop)):
            if not np.all(np.isfinite(x)):
                i = _first(~np.isfinite(x))
                shown = where.value(i, label, x[i])
                raise RecordingError(f"recording {path}: {where.at(i)}: {label} is {shown}; finite numbers required")
        if np.any(fvert <= 0):
            i = _first(fvert <= 0)
            raise RecordingError(
                f"recording {path}: {where.at(i)}: leg {name!r} vertical force {fvert[i]:g} N <= 0: the foot is off "
                "its plate; a leg's Fvert must stay > 0"
            )
        why = cop_not_in_metres(cop)
        if why:
            raise RecordingError(f"recording {path}: leg {name!r} CoP {columns[name][2]} {why}")


def check_signals(name: str, legs: Mapping) -> None:
    """The checks of a record's signals (:func:`read_record`: finite samples, ``Fvert > 0``, a CoP in metres) of
    arrays given in memory, ``legs`` ``{leg: (fap, fvert, cop)}``, named ``name`` in the message; the arrays of a
    leg must have one length. Raises :class:`RecordingError`."""
    for leg, signals in legs.items():
        sizes = [np.shape(x) for x in signals]
        if len(set(sizes)) > 1 or len(sizes[0]) != 1:
            raise RecordingError(
                f"recording {name}: leg {leg!r} signals of shapes {sizes}; fap, fvert and cop must be 1-D of one length"
            )
    _check_legs(_Where(Path(name), "array"), legs, {n: ("fap", "fvert", "cop") for n in legs})


def read_legs(path, source: RecordingSource) -> tuple[float, dict]:
    """``(rate, {leg: (fap, fvert, cop)})`` of a record, checked (time, finite samples, ``Fvert > 0``, CoP in
    metres), without a subject or height (:func:`read_record` adds them)."""
    path = Path(path)
    if source.format == "c3d":
        fs, legs = _c3d_legs(path, source.legs)
        labels = {n: (f"{n} Fap", f"{n} Fvert", f"{n} CPap") for n in legs}
        t = np.arange(len(next(iter(legs.values()))[0])) / fs
        where = _Where(path, "c3d", t)
        _check_time(where, t)
    else:
        labels = {n: (c.fap, c.fvert, c.cop) for n, c in source.legs.items()}
        names = [source.time, *[c for v in labels.values() for c in v]]
        cols = read_columns(path, source.format, names, time=source.time)
        where = _Where(path, source.format, cols[source.time], source.time)
        fs = _check_time(where, cols[source.time])
        legs = {n: tuple(cols[c] for c in v) for n, v in labels.items()}
    _check_legs(where, legs, labels)
    return fs, legs


def _check_height(entry: RecordEntry) -> None:
    why = implausible("height", entry.height_m)
    if why:
        where = f" ({entry.height_from})" if entry.height_from else ""
        raise RecordingError(
            f"recording {entry.path}: subject {entry.subject!r} has height {entry.height_m:g}{where}, which {why}"
        )


def read_record(entry: RecordEntry, source: RecordingSource) -> Record:
    """Read and check one record (:class:`Record`); every problem is one :class:`RecordingError`."""
    _check_height(entry)
    fs, legs = read_legs(Path(entry.path), source)
    return Record(entry=entry, fs=fs, legs=legs)


class RecordCheckCache:
    """What the check of each record's file found (its samples and rate, or its problem), kept between runs in
    the JSON file ``path`` (none: in memory), keyed by the file's path, size and modification time and by the
    columns read: a start reads only the files that changed. :meth:`save` writes the entries used since the
    file was loaded (so it never keeps a stale one)."""

    def __init__(self, path=None):
        self.path, self.used, self.loaded = (Path(path) if path else None), {}, {}
        if self.path is not None:
            try:
                loaded = json.loads(self.path.read_text())
                self.loaded = loaded if isinstance(loaded, dict) else {}
            except (OSError, ValueError):
                pass  # none yet, or unreadable: every record is read

    @staticmethod
    def _key(path: Path, source: RecordingSource) -> str:
        st = path.stat()
        what = [str(path), st.st_size, st.st_mtime_ns, source.format, source.time]
        what.append({k: asdict(v) for k, v in source.legs.items()})
        return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()

    def summary(self, path, source: RecordingSource) -> tuple[int, float]:
        """``(samples, rate)`` of the record ``path`` read with ``source`` (:func:`read_record`'s checks of the
        file); its problem, if it has one, as the :class:`RecordingError` its check raised."""
        path = Path(path)
        try:
            key = self._key(path, source)
        except OSError:
            key = None  # not there: the check says so
        hit = self.used.get(key) or self.loaded.get(key)
        if not isinstance(hit, dict) or not ({"n", "fs"} <= set(hit) or "problem" in hit):
            try:
                fs, legs = read_legs(path, source)
                hit = {"n": len(next(iter(legs.values()))[0]), "fs": fs}
            except RecordingError as e:
                hit = {"problem": str(e)}
        if key is not None:
            self.used[key] = hit
        if "problem" in hit:
            raise RecordingError(hit["problem"])
        return int(hit["n"]), float(hit["fs"])

    def save(self) -> None:
        if self.path is None or self.used == self.loaded:
            return
        try:
            write_json(self.path, self.used)
        except OSError:
            pass  # a read-only project: the next start reads the records again


def check_record(entry: RecordEntry, source: RecordingSource, cache: RecordCheckCache | None = None) -> RecordSummary:
    """The checks of :func:`read_record` (height, columns, samples, time, ``Fvert``) of one record, without keeping
    its data, through ``cache`` (a :class:`RecordCheckCache`) if given: its samples and rate, or the
    :class:`RecordingError` that :func:`read_record` would raise."""
    _check_height(entry)
    n, fs = (cache or RecordCheckCache()).summary(entry.path, source)
    return RecordSummary(entry, n, fs)


def check_rates(group: str, records: Iterable) -> float:
    """The one sampling rate of a group's records (:class:`Record` or :class:`RecordSummary`); mixed rates are an
    error naming them."""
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
    """A manifest CSV with columns ``subject, trial, path, height_m`` (paths relative to the manifest; ``#`` lines
    are comments); a height that is not a number is an error naming the manifest's line."""
    path = Path(path)
    try:
        header, rows, lines = read_csv_rows(path, f"manifest {path}")
    except ConfigError as e:
        raise RecordingError(str(e)) from None
    need = ["subject", "trial", "path", "height_m"]
    if not rows or not set(need) <= set(header):
        raise RecordingError(f"manifest {path}: columns {header}; required: {need} and one row per record")
    out = []
    for line, cells in zip(lines, rows):
        r = dict(zip(header, cells))
        try:
            h = float(r.get("height_m", ""))
        except ValueError:
            h = float("nan")
        if not math.isfinite(h):
            raise RecordingError(
                f"manifest {path}: line {line} (subject {r.get('subject', '')!r}) has height_m "
                f"{r.get('height_m', '')!r}; a height in metres is required"
            )
        where = f"manifest {path}, line {line}"
        out.append(
            RecordEntry(str(path.parent / r["path"].strip()), r["subject"].strip(), r["trial"].strip(), h, where)
        )
    return out


class Heights(dict):
    """Subject heights (m) by label, as read from a heights file (:func:`read_heights`), with the file
    (``path``) and the line of each label (``lines``)."""

    def __init__(self, values: Mapping, path: str = "", lines: Mapping | None = None):
        super().__init__(values)
        self.path, self.lines = path, dict(lines or {})

    def source(self, label: str) -> str:
        """Where the height of ``label`` was read, for messages."""
        return f"heights {self.path}, line {self.lines[label]}" if label in self.lines else ""


def read_heights(path) -> Heights:
    """Subject heights from a two-column text file (``label<TAB>height_m`` per line; a label may repeat,
    once per record, with the same height)."""
    path = Path(path)
    out: dict[str, float] = {}
    lines: dict[str, int] = {}
    try:
        text = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise RecordingError(f"heights {path}: cannot be read: {e}") from None
    for i, line in enumerate(text, start=1):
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
        lines.setdefault(label.strip(), i)
    return Heights(out, str(path), lines)


@dataclass(frozen=True)
class GroupFiles:
    """A group's records (``entries``), and the files its glob matched that are not records (``ignored``:
    ``(file, why)``, e.g. a name the pattern does not match, the heights file)."""

    entries: tuple = ()
    ignored: tuple = ()


def entries_from_pattern(
    paths: Iterable, pattern: str, heights: Mapping[str, float], subject_label: str = "{subject}"
) -> GroupFiles:
    """Records named by a file-name pattern: ``pattern`` a regular expression with the groups
    ``subject`` and (optionally) ``trial`` matched against each file name; the height is
    ``heights[subject_label.format(subject=...)]``. A name the pattern does not match is not a record
    (:attr:`GroupFiles.ignored`); none matching, or a subject without a height, is an error."""
    rx = re.compile(pattern)
    out, ignored = [], []
    paths = sorted(map(Path, paths), key=lambda p: natural_key(p.name))
    for p in paths:
        m = rx.fullmatch(p.name)
        if m is None:
            ignored.append((str(p), f"name does not match the pattern '{pattern}'"))
            continue
        trial = m.groupdict().get("trial") or "0"
        label = subject_label.format(subject=m["subject"])
        if label not in heights:
            raise RecordingError(f"recording {p}: subject {label!r} has no height (heights given for {len(heights)})")
        where = heights.source(label) if isinstance(heights, Heights) else ""
        out.append(RecordEntry(str(p), label, trial, float(heights[label]), where))
    if not out:
        names = ", ".join(p.name for p in paths[:3]) + (" ..." if len(paths) > 3 else "")
        raise RecordingError(f"recording files {names}: no file name matches the pattern '{pattern}'")
    return GroupFiles(tuple(out), tuple(ignored))


def natural_key(name: str) -> list:
    """Sort key of a file name in natural order (``trial 2`` before ``trial 10``)."""
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", name)]


def glob_files(folder, glob: str) -> list[Path]:
    """Files of ``folder`` matching ``glob`` (shell pattern), in natural order."""
    return sorted(
        (p for p in Path(folder).iterdir() if fnmatch.fnmatch(p.name, glob)), key=lambda p: natural_key(p.name)
    )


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
        if _is_empty(path):
            raise _empty(path)
        with open(path, newline="") as f:
            head = f.readline()
    except (OSError, UnicodeDecodeError, pa.ArrowException) as e:
        raise RecordingError(f"recording {path}: cannot be read as {fmt}: {e}") from None
    return [c.strip() for c in head.rstrip("\r\n").split(_text_delimiter(path))]


def leg_kind(fmt: str) -> type:
    """What one leg's ``columns`` entry of a group of format ``fmt`` is: :class:`C3DLeg` for C3D, else
    :class:`LegColumns`."""
    return C3DLeg if fmt == "c3d" else LegColumns


def source_from_config(fmt: str, columns: Mapping, time: str) -> RecordingSource:
    """A :class:`RecordingSource` from a config group's ``format``, ``columns`` (leg -> ``{fap, fvert,
    cop}`` for text and Parquet, ``{platform, ap_axis, ap_sign}`` for C3D) and ``time`` column."""
    kind = leg_kind(fmt)
    names = [f.name for f in fields(kind)]
    return RecordingSource(
        fmt, {leg: kind(**{k: spec[k] for k in names if k in spec}) for leg, spec in columns.items()}, time
    )


def _same_file(a, b) -> bool:
    """Whether two paths name one file (compared by name first: resolving every path would cost more)."""
    if Path(a).name != Path(b).name:
        return False
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False


def group_files(files: Mapping, base_dir=".") -> GroupFiles:
    """The files of a config group's ``files``: ``{manifest}`` (a CSV, :func:`read_manifest`) or
    ``{glob, pattern, heights, subject_label}`` (files matched by ``glob``, named by ``pattern``, heights from the
    ``heights`` file: :func:`entries_from_pattern`); paths relative to ``base_dir``. The heights or manifest file
    itself, where the glob or the manifest names it, is not a record (:attr:`GroupFiles.ignored`)."""
    base = Path(base_dir)
    if "manifest" in files:
        own = base / files["manifest"]
        entries = read_manifest(own)
        itself = tuple((e.path, "the manifest") for e in entries if _same_file(e.path, own))
        return GroupFiles(tuple(e for e in entries if not _same_file(e.path, own)), itself)
    own = base / files["heights"]
    folder, _, glob = str(base / files["glob"]).rpartition("/")
    paths = glob_files(folder, glob)
    records = [p for p in paths if not _same_file(p, own)]
    if not records:
        only = f" but the heights file {own}" if paths else ""
        raise RecordingError(f"recordings glob {files['glob']!r}: no file matches in {folder}{only}")
    found = entries_from_pattern(records, files["pattern"], read_heights(own), files["subject_label"])
    heights = tuple((str(p), "the heights file") for p in paths if p not in records)
    return GroupFiles(found.entries, heights + found.ignored)


def on_bad_record(spec: Mapping, section: str) -> str:
    """A recordings group's ``on_bad_record``: its own, else the section's (``recordings.on_bad_record``)."""
    return spec.get("on_bad_record", section)


def entries_from_config(files: Mapping, base_dir=".") -> list[RecordEntry]:
    """The records of a config group's ``files`` (:func:`group_files`)."""
    return list(group_files(files, base_dir).entries)


@dataclass(frozen=True)
class RecordingGroup:
    """One analysis group of recordings.

    Attributes
    ----------
    name : str
        Group name (``paretic``, ``nonparetic``, ``controls``).
    manifest : str
        Manifest CSV (``subject, trial, path, height_m``).
    source : RecordingSource
        Format and column map of the files.
    legs : tuple of str
        The legs of each record that belong to the group (the controls pool both legs); with
        ``RecordingSettings.legs = "sum"`` they are summed into one foot force, leg ``"sum"``.
    on_bad_record : {"error", "skip"}
        A record that cannot be analysed stops the group (``error``) or is left out and listed (``skip``).
    entries : tuple of RecordEntry
        The records, when not read from ``manifest`` (a config's glob and file-name pattern).
    """

    name: str
    manifest: str
    source: RecordingSource
    legs: tuple
    on_bad_record: str
    entries: tuple = ()

    @classmethod
    def from_config(cls, name: str, spec: Mapping, section: Mapping, base_dir=".") -> RecordingGroup:
        """A validated ``recordings.groups.<name>`` mapping: its files, format, time column, the legs of its
        column map and its ``on_bad_record`` (else that of ``section``, the ``recordings`` section); paths
        relative to ``base_dir``."""
        files = spec["files"]
        entries = () if "manifest" in files else tuple(entries_from_config(files, base_dir))
        manifest = str(Path(base_dir) / files["manifest"]) if "manifest" in files else ""
        source = source_from_config(spec["format"], spec["columns"], spec["time"])
        policy = on_bad_record(spec, section["on_bad_record"])
        return cls(name, manifest, source, tuple(spec["columns"]), policy, entries)

    def records(self) -> list[RecordEntry]:
        """The group's records: ``entries``, or those of ``manifest`` (as the config check reads them)."""
        return list(self.entries) if self.entries else entries_from_config({"manifest": self.manifest})
