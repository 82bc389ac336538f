"""The workflow's workarounds of Snakemake, each switchable and each tied to the release it was written for.

``docs/speed.md`` gives each one's reason, its measured gain (``make bench`` runs the study with and without
each), and its minimal reproducer in ``bench/``. Every workaround can be switched off for a side-by-side
measurement (``DIPBALANCE_WITHOUT=name[,name...]``); the workflow runs, and its tests pass, with all of them
off. A patch of Snakemake's internals runs only on the release it was written for (:data:`WRITTEN_FOR`): on
any other it switches itself off with one warning line, and the study runs as Snakemake ships.

- ``gc``: the garbage collector of Snakemake's process leaves long-lived objects alone (``gc.freeze``) and
  collects its young generation less often. Public interface of :mod:`gc` only: no version check.
- ``sigterm`` (patch): Snakemake's SIGTERM handler (``JobScheduler.exit_gracefully``) takes the scheduler's
  lock on the main thread; when the signal lands while the main thread holds that lock (it selects and
  records jobs under it), the process waits on itself for ever (``bench/repro_sigterm.py``). The patch runs
  the same handler on a thread of its own.
- ``reevaluation`` (patch): with the job rate limiter that Snakemake's command line always sets
  (``--max-jobs-per-timespan``, 100/1s by default) every scheduling round starts a timer for another round,
  and every finished job starts such a chain of its own (``bench/repro_reevaluation.py``). The patch keeps
  at most one timer pending; the rate limiter still gets its re-check, and a finished job still triggers a
  round of its own.
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import threading

__all__ = ["ENV", "GC_THRESHOLD", "WORKAROUNDS", "WRITTEN_FOR", "enabled", "settle_gc", "install"]

ENV = "DIPBALANCE_WITHOUT"
#: The Snakemake release the patches of its internals were written and measured against (environment.lock).
WRITTEN_FOR = "9.27.1"
#: name -> what it does (the names DIPBALANCE_WITHOUT accepts).
WORKAROUNDS = {
    "gc": "Snakemake's process: long-lived objects frozen out of the garbage collector, a larger young generation",
    "sigterm": "patch: Snakemake's SIGTERM handler run on a thread of its own (a deadlock otherwise)",
    "reevaluation": "patch: at most one pending scheduler re-evaluation timer",
}
#: workaround -> the scheduler's attributes it relies on (a patch of Snakemake's internals)
NEEDS = {"sigterm": ("exit_gracefully",), "reevaluation": ("_schedule_reevalutation", "_open_jobs")}
#: the collector's young-generation threshold in Snakemake's process (Python's default is 700)
GC_THRESHOLD = 50_000


def _without() -> set[str]:
    raw = os.environ.get(ENV, "")
    return {n.strip() for n in raw.split(",") if n.strip()}


def enabled(name: str) -> bool:
    """Whether workaround ``name`` runs (not listed in ``DIPBALANCE_WITHOUT``)."""
    if name not in WORKAROUNDS:
        raise KeyError(name)
    return name not in _without()


def unknown_names() -> list[str]:
    """Names in ``DIPBALANCE_WITHOUT`` that are no workaround (a typo would silently leave one on)."""
    return sorted(_without() - set(WORKAROUNDS))


def settle_gc() -> bool:
    """Freeze the objects that exist now out of the cyclic garbage collector (:func:`gc.freeze`) and raise its
    young-generation threshold to :data:`GC_THRESHOLD`; returns whether it did (``gc`` enabled).

    Called after the workflow is parsed and again when the DAG is built: the imported modules, the validated
    config and the DAG's jobs live until Snakemake exits, and with Python's default threshold every young
    collection of the DAG's build and of each scheduling round walks them again. Frozen objects are never
    collected, which costs nothing for objects that live to the end; the larger threshold lets at most that
    many objects of cyclic garbage wait for a collection."""
    if not enabled("gc"):
        return False
    gc.freeze()
    gc.set_threshold(GC_THRESHOLD, *gc.get_threshold()[1:])
    return True


def graceful_sigterm(scheduler) -> None:
    """On SIGTERM, call ``scheduler.exit_gracefully`` from a new daemon thread."""
    signal.signal(signal.SIGTERM, lambda *_: threading.Thread(target=scheduler.exit_gracefully, daemon=True).start())


def one_pending_reevaluation(scheduler) -> None:
    """Replace ``scheduler._schedule_reevalutation`` (sic) by one that keeps at most one timer pending; the
    replacement releases ``scheduler._open_jobs`` once when its timer fires, as the original does."""
    lock = threading.Lock()
    pending = [False]

    def fire():
        with lock:
            pending[0] = False  # before the release, so that no wake-up is lost
        scheduler._open_jobs.release()

    def reevaluate_once(delay: float) -> None:
        with lock:
            if pending[0]:
                return
            pending[0] = True
        timer = threading.Timer(delay, fire)
        timer.daemon = True
        timer.start()

    scheduler._schedule_reevalutation = reevaluate_once


_PATCHES = {"sigterm": graceful_sigterm, "reevaluation": one_pending_reevaluation}


def install(scheduler, version: str, warn=None) -> list[str]:
    """The enabled patches on a running Snakemake ``JobScheduler`` of Snakemake ``version``; returns their names.

    On a release other than :data:`WRITTEN_FOR`, or on a scheduler that lacks a name a patch replaces, no patch
    is installed and ``warn`` (default: stderr) gets one line saying so: the study runs as Snakemake ships."""
    warn = warn or (lambda msg: print(msg, file=sys.stderr))
    active = [n for n in _PATCHES if enabled(n)]
    if not active:
        return []
    missing = sorted({a for n in active for a in NEEDS[n] if not hasattr(scheduler, a)})
    if version != WRITTEN_FOR or missing:
        why = f"Snakemake {version} is installed" if version != WRITTEN_FOR else f"the scheduler has no {missing}"
        warn(
            f"dipbalance: {why}; the workarounds {', '.join(active)} were written for Snakemake {WRITTEN_FOR}"
            " and are off (docs/speed.md)"
        )
        return []
    for name in active:
        _PATCHES[name](scheduler)
    return active
