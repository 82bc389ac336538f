"""Artifacts: atomic writes, JSON, Parquet (pyarrow) and human data.

Every writer goes through a temporary file in the target directory followed by
``os.replace``, so an interrupted job never leaves a file that looks complete, and a
full file system is one line naming the file (:func:`atomic_path`).
Trial time series are stored as float32 (7 significant digits; ``t`` as
float64) with BYTE_STREAM_SPLIT encoding and zstd compression, about 2.2 MB for
a 50-s, 1-kHz trial; every Parquet file carries its metadata as JSON under the
key ``dipbalance`` and opens in pyarrow, pandas, polars and DuckDB.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .core.errors import ArtifactError, ConfigError, writing_artifact

__all__ = [
    "META_KEY",
    "atomic_path",
    "write_json",
    "read_json",
    "json_safe",
    "write_trial",
    "read_trial_columns",
    "read_trial_metadata",
    "read_metadata",
    "write_table",
    "read_table",
    "read_human_curve",
    "read_human_subjects",
    "read_csv_rows",
    "corrupt_message",
]

META_KEY = b"dipbalance"


def _process_umask() -> int:
    """The process's umask. Reading it means setting it, which is not safe while other threads
    create files (a job's own threads may), so it is read once, when the module is imported."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _process_umask()


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it to ``path``.

    On any failure the temporary file is removed and ``path`` is left as it was; a full file system (while
    the body writes, or when the temporary file is created) is one-line
    :class:`~dipbalance.core.errors.ArtifactError` naming ``path``
    (:func:`~dipbalance.core.errors.writing_artifact`) instead of the writer's ``OSError``.
    """
    path = Path(path)
    tmp = None
    try:
        with writing_artifact(path):
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            os.close(fd)
            yield Path(tmp)
            os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp creates 0600; give the file the usual permissions
            os.replace(tmp, path)
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def json_safe(obj):
    """NaN / inf -> None (JSON has neither), numpy scalars and arrays -> Python."""
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON (:func:`json_safe`), atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(json_safe(obj), indent=2, sort_keys=True) + "\n")


def corrupt_message(path, err) -> str:
    """The one-line message for an artifact that cannot be read."""
    return (
        f"cannot read artifact {path}: {err}. It is truncated or corrupted; "
        f"delete it and rerun the workflow to recreate it."
    )


def read_json(path) -> dict:
    """Read a JSON artifact; a truncated file raises :class:`ArtifactError`."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise ArtifactError(corrupt_message(path, e)) from None


def _with_metadata(table: pa.Table, metadata: Mapping | None) -> pa.Table:
    if not metadata:
        return table
    return table.replace_schema_metadata(
        {**(table.schema.metadata or {}), META_KEY: json.dumps(json_safe(metadata), sort_keys=True).encode()}
    )


def write_trial(path, columns: Mapping, metadata: Mapping) -> None:
    """Write one trial's time series (one row per sample; ``t`` as float64, the
    other columns as float32; BYTE_STREAM_SPLIT + zstd) with ``metadata``, atomically."""
    arrays = {k: pa.array(np.asarray(v, dtype=np.float64 if k == "t" else np.float32)) for k, v in columns.items()}
    table = _with_metadata(pa.table(arrays), metadata)
    with atomic_path(path) as tmp:
        pq.write_table(
            table, tmp, compression="zstd", use_dictionary=False, write_statistics=False, use_byte_stream_split=True
        )


def read_metadata(path) -> dict:
    """The ``dipbalance`` metadata of a parquet artifact (``{}`` if absent)."""
    try:
        meta = pq.read_schema(path).metadata or {}
        return json.loads(meta[META_KEY]) if META_KEY in meta else {}
    except (OSError, ValueError) as e:  # pyarrow raises ArrowInvalid (a ValueError) on bad files
        raise ArtifactError(corrupt_message(path, e)) from None


def read_trial_metadata(paths, pset: str, base_seed: int) -> list[dict]:
    """The metadata of a set's trial files, ``paths[k]`` being trial ``k`` of the set ``pset`` simulated under
    ``base_seed``, as a job that reads a set's trials lists them.

    Every trial file records its set, trial and base seed (``dipbalance.pipeline.trials.trial_metadata``). A
    file that records another set, trial or base seed (copied or moved from another set's directory, from
    another run or study) is complete Parquet, so nothing else would notice that its data are not the set's:
    :class:`~dipbalance.core.errors.ArtifactError` naming the file, what it records and what the job expects.
    """
    metas = [read_metadata(p) for p in paths]
    for k, (path, meta) in enumerate(zip(paths, metas)):
        want = {"pset": pset, "trial": k, "base_seed": int(base_seed)}
        got = {key: meta.get(key) for key in want}
        if got != want:
            recorded = _trial_origin(got) if any(v is not None for v in got.values()) else "no set, trial or seed"
            raise ArtifactError(
                f"trial file {path} records {recorded}, but this job reads {_trial_origin(want)} there: it was "
                f"copied or moved from elsewhere. Delete it and rerun this job, which simulates it again."
            )
    return metas


def _trial_origin(o: Mapping) -> str:
    return f"trial {o['trial']} of set {o['pset']} (base seed {o['base_seed']})"


def read_trial_columns(path, names) -> dict[str, np.ndarray]:
    """Read some columns of a trial file as float64 arrays."""
    try:
        table = pq.read_table(path, columns=list(names))
    except (OSError, ValueError) as e:
        raise ArtifactError(corrupt_message(path, e)) from None
    except KeyError as e:
        raise ArtifactError(f"artifact {path} has no column {e}; columns needed: {list(names)}") from None
    return {n: table.column(n).to_numpy().astype(np.float64) for n in names}


def write_table(df, path, metadata: Mapping | None = None) -> None:
    """Write a pandas DataFrame as parquet (zstd), or as CSV if ``path`` ends in .csv, atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if path.suffix == ".csv":
            df.to_csv(tmp, index=False)
        else:
            pq.write_table(
                _with_metadata(pa.Table.from_pandas(df, preserve_index=False), metadata), tmp, compression="zstd"
            )


def read_table(path):
    """Read a parquet or CSV table into pandas; corrupt files raise :class:`ArtifactError`."""
    import pandas as pd  # noqa: PLC0415 - a slow import that trial jobs never need

    try:
        return pd.read_csv(path, comment="#") if str(path).endswith(".csv") else pd.read_parquet(path)
    except (OSError, ValueError) as e:
        raise ArtifactError(corrupt_message(path, e)) from None


FREQ_COLUMNS = ("f_center_hz", "f_hz")


def read_csv_rows(path, key) -> tuple[list[str], list[list[str]], list[int]]:
    """Header, data rows and each data row's line in the file (1-based, as an editor numbers them;
    ``#`` comment lines and blank lines are skipped but counted)."""
    try:
        with open(path, newline="") as f:
            reader = csv.reader("\n" if line.lstrip().startswith("#") else line for line in f)
            numbered = [(reader.line_num, r) for r in reader if r]
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ConfigError(f"{key}: cannot be read as CSV: {e}") from None
    if not numbered:
        return [], [], []
    lines, rows = zip(*numbered)
    return [h.strip() for h in rows[0]], list(rows[1:]), list(lines[1:])


def _columns(header, key, need) -> list[int]:
    freq = [c for c in FREQ_COLUMNS if c in header]
    if not freq or not set(need) <= set(header):
        raise ConfigError(
            f"{key}: columns {header}; required columns: {', '.join(need)} and f_center_hz "
            f"(band centres) or f_hz (spectral bins)"
        )
    return [header.index(c) for c in (*need, freq[0])]


def _numbers(body, cols, key, lines, header, allow_nan=()) -> np.ndarray:
    def number(r, c) -> float:
        try:
            return float(r[c])
        except (ValueError, IndexError):
            return math.nan

    out = np.array([[number(r, c) for c in cols] for r in body], dtype=float).reshape(len(body), len(cols))
    bad = ~np.isfinite(out)
    bad[:, list(allow_nan)] = False
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])  # the first in file order
        r, c = body[i], cols[j]
        cells = ", ".join(f"{header[k]} {r[k] if k < len(r) else ''!r}" for k in sorted(cols))
        raise ConfigError(
            f"{key}: line {lines[i]} ({cells}): {header[c]} is not a finite number; finite numbers required"
            + ("" if not allow_nan else f" (NaN is allowed only in {header[cols[allow_nan[0]]]})")
        )
    return out


def _hz(values) -> str:
    shown = ", ".join(f"{v:g}" for v in values[:6])
    return f"{shown}, ... ({len(values)} in all) Hz" if len(values) > 6 else f"{shown} Hz"


def _missing_and_extra(f, freqs) -> str:
    """What a file's frequencies ``f`` lack of ``freqs`` and have beyond them (1e-6 Hz apart)."""
    freqs = np.asarray(freqs, dtype=float)
    near = np.abs(np.asarray(f, dtype=float)[:, None] - freqs[None, :]) <= 1e-6
    missing, extra = freqs[~near.any(axis=0)], np.asarray(f, dtype=float)[~near.any(axis=1)]
    parts = ([f"missing: {_hz(missing)}"] if missing.size else []) + (
        [f"not in the analysis: {_hz(extra)}"] if extra.size else []
    )
    return "; ".join(parts)


def _check_axis(f, freqs, key, lines) -> None:
    off = np.flatnonzero(np.abs(f - np.asarray(freqs)) > 1e-6)
    if off.size:
        i, sets = int(off[0]), _missing_and_extra(f, freqs)
        raise ConfigError(
            f"{key}: frequency {f[i]:g} Hz on line {lines[i]} does not match the analysis "
            f"frequency {freqs[i]:g} Hz; the file must list the analysis frequencies in order"
            + (f" ({sets})" if sets else "")
        )


def _file_key(path, key: str | None, default: str) -> str:
    return f"config key {key} (file {path})" if key else f"{default} ({path})"


def read_human_curve(path, freqs, what: str = "bands", key: str | None = None) -> np.ndarray:
    """Read a human IP/CoM curve (CSV: ``f_center_hz`` or ``f_hz``, ``ip_ratio``; ``#`` comments).

    ``freqs`` are the frequencies the curve must list, in order (the analysis band centres for a
    filter-method curve, the spectral bins for a co-spectral one). Raises
    :class:`~dipbalance.core.errors.ConfigError` naming the file (and the config ``key`` that names
    it, e.g. ``human_data.boehm2019_young.curve``, if given), the line and the problem if they do not
    match (naming the frequencies missing and those not in the analysis) or a value is not a finite, positive
    number; ``what`` names the frequencies in messages (``"bands"``, ``"spectral bins"``). Uses only
    the csv module and numpy: the workflow checks the file before any job runs.
    """
    key = _file_key(path, key, "human_data")
    header, body, lines = read_csv_rows(path, key)
    cols = _columns(header, key, ["ip_ratio"])
    v, f = _numbers(body, cols, key, lines, header).T
    if len(body) != len(freqs):
        sets = _missing_and_extra(f, freqs) or "some are listed twice"
        raise ConfigError(
            f"{key}: {len(body)} rows; the analysis has {len(freqs)} {what} "
            f"({freqs[0]:g} ... {freqs[-1]:g} Hz), one row each is required: {sets}"
        )
    _check_axis(f, freqs, key, lines)
    if np.any(v <= 0):
        i = int(np.flatnonzero(v <= 0)[0])
        raise ConfigError(f"{key}: ip_ratio {v[i]:g} on line {lines[i]} is not > 0; heights must be positive")
    return v


def _check_subject_trials(a, freqs, key, lines) -> None:
    """Each (subject, trial) of a subjects file lists ``freqs`` in order, in one block of rows."""
    starts = np.flatnonzero(np.r_[True, np.any(np.diff(a[:, :2], axis=0) != 0, axis=1)])
    for s, e in zip(starts, np.r_[starts[1:], len(a)]):
        f = a[s:e, 3]
        where = f"subject {a[s, 0]:g} trial {a[s, 1]:g} (lines {lines[s]}-{lines[e - 1]})"
        if e - s != len(freqs):
            sets = _missing_and_extra(f, freqs) or "some are listed twice"
            raise ConfigError(
                f"{key}: {where} has {e - s} rows; each subject's trial needs one row per analysis "
                f"frequency ({len(freqs)}: {freqs[0]:g} ... {freqs[-1]:g} Hz): {sets}"
            )
        _check_axis(f, freqs, f"{key}: {where}", lines[s:e])


def read_human_subjects(path, freqs, as_frame: bool = True, key: str | None = None):
    """Read per-subject, per-trial human IP/CoM values (CSV: ``subject, trial, f_hz`` or ``f_center_hz``,
    ``ip_ratio``; NaN allowed in ``ip_ratio`` where the source has none; single-trial values may be
    <= 0, as the source's are in a few noisy bins).

    Returns a DataFrame with columns ``subject, trial, f_hz, ip_ratio`` (``as_frame=False``: the same
    columns as a dict of arrays, without importing pandas, for the config check before any job runs);
    each (subject, trial) must list ``freqs`` in order, in consecutive rows. Errors name the file (and
    the config ``key``, if given), the subject, trial and lines, and the frequencies missing or not
    analysed.
    """
    key = _file_key(path, key, "human_data subjects")
    header, body, lines = read_csv_rows(path, key)
    cols = _columns(header, key, ["subject", "trial", "ip_ratio"])
    a = _numbers(body, cols, key, lines, header, allow_nan=(2,))
    if len(a) == 0:
        raise ConfigError(f"{key}: no rows; each subject's trial needs one row per analysis frequency")
    _check_subject_trials(a, freqs, key, lines)
    cols = {"subject": a[:, 0].astype(int), "trial": a[:, 1].astype(int), "f_hz": a[:, 3], "ip_ratio": a[:, 2]}
    if not as_frame:
        return cols
    import pandas as pd  # noqa: PLC0415 - a slow import that each Snakemake start (as_frame=False) skips

    return pd.DataFrame(cols)
