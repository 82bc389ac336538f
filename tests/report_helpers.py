"""A guard for the report package's text functions: which files a call opens or lists (audit events)."""

from __future__ import annotations

import sys
from contextlib import contextmanager

#: Audit events of file access (open also covers io.open and os.open).
FILE_EVENTS = frozenset({"open", "os.listdir", "os.scandir", "os.remove", "os.rename", "os.mkdir", "os.rmdir"})
_STATE = {"on": False, "seen": []}


def _hook(event, args):
    if _STATE["on"] and event in FILE_EVENTS:
        _STATE["seen"].append((event, args[0] if args else None))


sys.addaudithook(_hook)  # once per process; inert outside file_access()


@contextmanager
def file_access():
    """Collect the file accesses of the block: ``with file_access() as seen: ...; assert not seen``."""
    seen: list = []
    _STATE["seen"], _STATE["on"] = seen, True
    try:
        yield seen
    finally:
        _STATE["on"] = False
