"""Which of the workflow's workarounds of Snakemake run, and the Snakemake version they were written for.

The workflow changes Snakemake's behaviour in a few places (docs/speed.md, each with its reason and
its measured gain). Each is named here, can be switched off for a side-by-side measurement
(``DIPBALANCE_WITHOUT=name[,name...]``: ``make bench`` runs the study with and without each), and
the patches of Snakemake's internals stop the workflow with a clear message on any Snakemake
but the one they were written for, instead of turning into silent no-ops.
"""

from __future__ import annotations

import os

from ..core.errors import ConfigError

__all__ = ["WORKAROUNDS", "WRITTEN_FOR", "check_snakemake", "enabled"]

#: The Snakemake release the patches of its internals were written and measured against (environment.lock).
WRITTEN_FOR = "9.27.1"

#: name -> what it does (the names DIPBALANCE_WITHOUT accepts).
WORKAROUNDS = {
    "reevaluation": "patch: at most one pending scheduler re-evaluation timer (snakemake/snakemake#3744)",
    "sigterm": "patch: Snakemake's SIGTERM handler run on a thread of its own (a deadlock otherwise)",
    "forkserver": "rule scripts and the worker pool forked from a warm forkserver (else each a new interpreter)",
}
#: the ones that patch Snakemake's internals and so depend on its version. One more was measured and
#: removed (docs/speed.md): params serialised without importing pandas (0.7 s of a 7-s no-op, 9 %;
#: nothing of the study's wall time).
PATCHES = ("reevaluation", "sigterm")
ENV = "DIPBALANCE_WITHOUT"


def _without() -> frozenset:
    raw = os.environ.get(ENV, "")
    names = frozenset(n.strip() for n in raw.split(",") if n.strip())
    unknown = sorted(names - set(WORKAROUNDS))
    if unknown:
        raise ConfigError(
            f"environment variable {ENV}={raw!r}: unknown workaround(s) {', '.join(unknown)};"
            f" allowed: {', '.join(WORKAROUNDS)}"
        )
    return names


def enabled(name: str) -> bool:
    """Whether workaround ``name`` runs (not listed in ``DIPBALANCE_WITHOUT``)."""
    if name not in WORKAROUNDS:
        raise KeyError(name)
    return name not in _without()


def check_snakemake(version: str) -> None:
    """Stop unless the installed Snakemake (``version``) is the one the enabled patches were written for.

    Raises
    ------
    ConfigError
        Naming the installed and the expected version, the patches, and how to run without them.
    """
    active = [n for n in PATCHES if enabled(n)]
    if active and version != WRITTEN_FOR:
        raise ConfigError(
            f"Snakemake {version} is installed; this workflow patches internals of Snakemake {WRITTEN_FOR}"
            f" ({', '.join(active)}: docs/speed.md). Install the pinned environment (make, environment.lock),"
            f" or run without the patches: {ENV}={','.join(active)}"
        )
