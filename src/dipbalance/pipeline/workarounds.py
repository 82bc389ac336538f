"""Which of the workflow's workarounds of Snakemake run, and the Snakemake version they were written for.

The workflow changes Snakemake's behaviour in a few places (docs/speed.md, each with its reason and
its measured gain). Each is named here, can be switched off for a side-by-side measurement
(``DIPBALANCE_WITHOUT=name[,name...]``: ``make bench`` runs the study with and without each), and
the patches of Snakemake's internals stop the workflow with a clear message on any Snakemake
but the one they were written for, instead of turning into silent no-ops.
"""

from __future__ import annotations

import gc
import os

from ..core.errors import ConfigError

__all__ = ["GC_THRESHOLD", "WORKAROUNDS", "WRITTEN_FOR", "check_snakemake", "enabled", "settle_gc"]

#: The Snakemake release the patches of its internals were written and measured against (environment.lock).
WRITTEN_FOR = "9.27.1"

#: name -> what it does (the names DIPBALANCE_WITHOUT accepts).
WORKAROUNDS = {
    "reevaluation": "patch: at most one pending scheduler re-evaluation timer (docs/speed.md)",
    "sigterm": "patch: Snakemake's SIGTERM handler run on a thread of its own (a deadlock otherwise)",
    "forkserver": "rule scripts and the worker pool forked from a warm forkserver (else each a new interpreter)",
    "gc": "Snakemake's process: long-lived objects frozen out of the garbage collector, a larger young generation",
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


#: the collector's young-generation threshold in Snakemake's process (Python's default is 700)
GC_THRESHOLD = 50_000


def settle_gc() -> bool:
    """Freeze the objects that exist now out of the cyclic garbage collector (:func:`gc.freeze`) and
    raise its young-generation threshold to :data:`GC_THRESHOLD`; returns whether it did (``gc``
    not in ``DIPBALANCE_WITHOUT``).

    Called by the ``Snakefile`` before its includes, at its end and in ``onstart`` (after the DAG):
    the imported modules, the validated config and the DAG's jobs live until Snakemake exits, and
    with Python's default threshold (700 allocations) every young collection of the DAG's build and
    of each scheduling round also walked them. In a no-op of the default study that was 1.6 s of
    5.6 s (``gc.callbacks``; a trivial Snakefile of the same size: 0.7 of 2.9 s; ``docs/speed.md``).
    Frozen objects are never collected, which costs nothing for objects that live to the end; the
    larger threshold lets at most that many objects of cyclic garbage wait for a collection.
    Uses only :mod:`gc`'s public interface: no Snakemake internals, so no version check.
    """
    if not enabled("gc"):
        return False
    gc.freeze()
    gc.set_threshold(GC_THRESHOLD, *gc.get_threshold()[1:])
    return True
