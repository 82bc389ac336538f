"""Artifacts: parquet time series with metadata, JSON, atomic writes.

Every writer goes through a temporary file in the target directory followed by
``os.replace``, so an interrupted job never leaves a file that looks complete.
Trial time series are stored as float32 (7 significant digits; ``t`` as
float64), which keeps a 50-s, 1-kHz trial under 3 MB; they are written by
:mod:`dipbalance._parquet` and read with pyarrow. This module imports numpy,
pandas and pyarrow only inside the functions that need them, because the
trial job imports it.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator, Mapping

from .errors import ArtifactError

__all__ = ["ArtifactError", "atomic_path", "rule_log", "write_json", "read_json", "write_trial", "read_trial_columns",
           "read_metadata", "write_table", "read_table", "META_KEY"]

META_KEY = b"dipbalance"


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual permissions
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")


def read_json(path) -> dict:
    """Read a JSON artifact; a truncated file raises :class:`ArtifactError`."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise ArtifactError(_corrupt_msg(path, e)) from None


def _corrupt_msg(path, err) -> str:
    return (f"cannot read artifact {path}: {err}. It is truncated or corrupted; "
            f"delete it and rerun the workflow to recreate it.")


def write_trial(path, columns: Mapping, metadata: Mapping) -> None:
    """Write one trial's time series (one row per sample; ``t`` as float64, the
    other columns as float32) with ``metadata`` stored as JSON under the parquet
    key ``dipbalance``, atomically."""
    from .trial import encode_columns, write_trial_file  # noqa: PLC0415

    write_trial_file(path, *encode_columns(columns), metadata)


def read_metadata(path) -> dict:
    """The ``dipbalance`` metadata of a parquet artifact (``{}`` if absent)."""
    import pyarrow.parquet as pq  # noqa: PLC0415

    try:
        meta = pq.read_schema(path).metadata or {}
        return json.loads(meta[META_KEY]) if META_KEY in meta else {}
    except (OSError, ValueError) as e:  # pyarrow raises ArrowInvalid (a ValueError) on bad files
        raise ArtifactError(_corrupt_msg(path, e)) from None


def read_trial_columns(path, names) -> dict[str, np.ndarray]:
    """Read some columns of a trial file as float64 arrays."""
    import numpy as np  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    try:
        table = pq.read_table(path, columns=list(names))
    except (OSError, ValueError, KeyError) as e:
        raise ArtifactError(_corrupt_msg(path, e)) from None
    return {n: table.column(n).to_numpy().astype(np.float64) for n in names}


def write_table(df, path, metadata: Mapping | None = None) -> None:
    """Write a pandas DataFrame as parquet (or CSV if ``path`` ends in .csv), atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if path.suffix == ".csv":
            df.to_csv(tmp, index=False)
        else:
            import pyarrow as pa  # noqa: PLC0415
            import pyarrow.parquet as pq  # noqa: PLC0415

            table = pa.Table.from_pandas(df, preserve_index=False)
            if metadata:
                table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                                       META_KEY: json.dumps(metadata, sort_keys=True).encode()})
            pq.write_table(table, tmp, compression="zstd")


def read_table(path):
    """Read a parquet or CSV table into pandas; corrupt files raise :class:`ArtifactError`."""
    import pandas as pd  # noqa: PLC0415

    try:
        return pd.read_csv(path, comment="#") if str(path).endswith(".csv") else pd.read_parquet(path)
    except (OSError, ValueError) as e:
        raise ArtifactError(_corrupt_msg(path, e)) from None


@contextlib.contextmanager
def rule_log(log_path):
    """Run a rule script's body with stderr going to the rule's log.

    Expected failures (a corrupted artifact, a bad config value, a diverged
    simulation) are written as one line to the log and to the terminal, and
    the job exits with status 1 instead of printing a stack trace.
    """
    import sys  # noqa: PLC0415

    from .errors import SimulationError  # noqa: PLC0415
    from .study import ConfigError  # noqa: PLC0415

    terminal = sys.stderr
    Path(log_path).parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "w") as log:
        sys.stderr = log
        try:
            yield
        except (ArtifactError, ConfigError, SimulationError) as e:
            msg = f"error: {e}"
            print(msg, file=log)
            print(msg, file=terminal)
            raise SystemExit(1) from None
        finally:
            sys.stderr = terminal
