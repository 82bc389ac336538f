"""Faults injected into the warm workers of a test run of the workflow (tests/test_faults.py).

Loaded by the workers' forkserver (``--warm-preload dipbalance_faults``, with this directory on ``PYTHONPATH``),
it wraps pyarrow's Parquet writer, where a full disk or a kill hits a trial job, for the files whose temporary
path (``results/sim/<set>/.trial_NN.parquet.<token>.tmp``) matches a regular expression:

- ``DIPBALANCE_FAULT_ENOSPC=<regex>``: the write stops half-way with ENOSPC, as on a full file system (the
  first half of the file is on disk, then the error);
- ``DIPBALANCE_FAULT_HOLD=<regex>``: before it writes, the worker writes its process id to
  ``$DIPBALANCE_FAULT_DIR/held.pid`` and waits until ``$DIPBALANCE_FAULT_DIR/release`` exists (or it is killed,
  or 300 s have passed): a job held in the middle, for the test to kill its worker or to start another run.
  With ``DIPBALANCE_FAULT_ARM=<file>`` only one write is held, the first to match once that file exists (the
  worker that renames it away).

Without these variables it changes nothing.
"""

from __future__ import annotations

import errno
import os
import re
import time
from pathlib import Path

import pyarrow.parquet as pq

_ENOSPC = os.environ.get("DIPBALANCE_FAULT_ENOSPC")
_HOLD = os.environ.get("DIPBALANCE_FAULT_HOLD")
_DIR = Path(os.environ.get("DIPBALANCE_FAULT_DIR", "."))
_ARM = os.environ.get("DIPBALANCE_FAULT_ARM")
_write_table = pq.write_table


def _armed() -> bool:
    if not _ARM:
        return True
    try:
        os.rename(_ARM, f"{_ARM}.taken")  # one worker only wins
    except FileNotFoundError:
        return False
    return True


def _hold() -> None:
    pid = _DIR / "held.pid"
    tmp = _DIR / f".held.pid.{os.getpid()}"
    tmp.write_text(str(os.getpid()))
    os.replace(tmp, pid)  # the test reads a whole pid or none
    t_end = time.monotonic() + 300
    while not (_DIR / "release").exists() and time.monotonic() < t_end:
        time.sleep(0.02)


def write_table(table, where, *args, **kwargs):
    """pyarrow.parquet.write_table, with the faults of the module docstring."""
    path = str(where)
    if _HOLD and re.search(_HOLD, path) and _armed():
        _hold()
    _write_table(table, where, *args, **kwargs)
    if _ENOSPC and re.search(_ENOSPC, path):
        size = os.path.getsize(path)
        os.truncate(path, size // 2)
        raise OSError(errno.ENOSPC, f"Error writing bytes to file. Detail: [errno 28] {os.strerror(errno.ENOSPC)}")


if _ENOSPC or _HOLD:
    pq.write_table = write_table
