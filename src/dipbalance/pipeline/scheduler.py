"""Two workarounds for Snakemake 9's job scheduler, installed by the ``Snakefile``'s ``onstart``.

Both patch the running ``JobScheduler`` instance (``workflow.scheduler``), not the class, and
touch nothing else. They were written for Snakemake 9.27.1 (:data:`.workarounds.WRITTEN_FOR`): the
workflow stops on any other version (:func:`.workarounds.check_snakemake`), and :func:`install`
raises if the scheduler lacks a name it replaces, so a renamed method cannot leave a silent no-op.
Each can be switched off (``DIPBALANCE_WITHOUT=reevaluation`` or ``sigterm``) for the side-by-side
measurement of ``make bench`` (``docs/speed.md``).

1. :func:`graceful_sigterm`. Snakemake 9.27's SIGTERM handler (``JobScheduler.exit_gracefully``)
   takes the scheduler's lock. When the signal lands while the main thread holds that lock (it
   does while it records a finished job, which with in-process jobs is most of the time) the
   process hangs until SIGKILL. Taking the lock from another thread does the same graceful stop
   without the deadlock (``tests/test_robustness.py``).
2. :func:`one_pending_reevaluation`. With the default ``--max-jobs-per-timespan`` (100/1s) every
   scheduling round starts a timer that triggers another round after the timespan, and that
   round starts another timer; every finished job starts such a chain (no upstream report we could
   confirm; the closest is snakemake/snakemake#2967, docs/speed.md). In the paper's study this
   made 25,749 rounds for 1,993 jobs, each re-examining the ~1,800 ready trials (cProfile of
   Snakemake's main thread, ``docs/speed.md``).
   With one pending timer at a time the rate limiter still gets its re-check, and a finished
   job still triggers a round of its own. The timer is a daemon thread, so it never delays the
   exit.
"""

from __future__ import annotations

import signal
import threading

from ..core.errors import ConfigError
from .workarounds import WRITTEN_FOR, enabled

__all__ = ["graceful_sigterm", "one_pending_reevaluation", "install", "NEEDS"]

#: workaround -> the scheduler's attributes it relies on
NEEDS = {"sigterm": ("exit_gracefully",), "reevaluation": ("_schedule_reevalutation", "_open_jobs")}


def graceful_sigterm(scheduler) -> None:
    """On SIGTERM, call ``scheduler.exit_gracefully`` from a new daemon thread (workaround 1)."""
    signal.signal(signal.SIGTERM, lambda *_: threading.Thread(target=scheduler.exit_gracefully, daemon=True).start())


def one_pending_reevaluation(scheduler) -> None:
    """Replace ``scheduler._schedule_reevalutation`` (sic) by one that keeps at most one timer
    pending (workaround 2). The replacement releases ``scheduler._open_jobs`` once when its
    timer fires, as the original does."""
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


def install(scheduler) -> list[str]:
    """The enabled workarounds on a running Snakemake ``JobScheduler``; returns their names.

    Raises
    ------
    ConfigError
        If the scheduler lacks an attribute an enabled workaround replaces (not Snakemake's
        ``JobScheduler`` of version :data:`.workarounds.WRITTEN_FOR`).
    """
    done = []
    for name, patch in (("sigterm", graceful_sigterm), ("reevaluation", one_pending_reevaluation)):
        if not enabled(name):
            continue
        missing = [a for a in NEEDS[name] if not hasattr(scheduler, a)]
        if missing:
            raise ConfigError(
                f"workaround {name}: Snakemake's scheduler has no {', '.join(missing)}; it was written for"
                f" Snakemake {WRITTEN_FOR} (docs/speed.md)"
            )
        patch(scheduler)
        done.append(name)
    return done
