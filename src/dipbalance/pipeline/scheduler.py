"""A workaround for Snakemake 9's SIGTERM handler, installed by the ``Snakefile``'s ``onstart``.

:func:`graceful_sigterm`: Snakemake 9.27's SIGTERM handler (``JobScheduler.exit_gracefully``) takes
the scheduler's lock. When the signal lands while the main thread holds that lock (it does whenever
it records a finished job), the process hangs until SIGKILL: the handler runs on the main thread,
which waits for a lock it holds itself. Taking the lock from another thread does the same graceful
stop without the deadlock (``tests/test_robustness.py``; minimal reproducer in ``docs/speed.md``).
It is a fix of a hang, not of speed: ``make bench`` measures the study with and without it (no
difference in wall time), and it is kept for correctness.

It patches the running ``JobScheduler`` instance (``workflow.scheduler``), not the class, and
touches nothing else. It was written for Snakemake 9.27.1 (:data:`.workarounds.WRITTEN_FOR`): the
workflow stops on any other version (:func:`.workarounds.check_snakemake`), and :func:`install`
raises if the scheduler lacks the method it replaces, so a renamed method cannot leave a silent
no-op. ``DIPBALANCE_WITHOUT=sigterm`` switches it off.
"""

from __future__ import annotations

import signal
import threading

from ..core.errors import ConfigError
from .workarounds import WRITTEN_FOR, enabled

__all__ = ["graceful_sigterm", "install"]


def graceful_sigterm(scheduler) -> None:
    """On SIGTERM, call ``scheduler.exit_gracefully`` from a new daemon thread."""
    signal.signal(signal.SIGTERM, lambda *_: threading.Thread(target=scheduler.exit_gracefully, daemon=True).start())


def install(scheduler) -> list[str]:
    """The enabled workarounds on a running Snakemake ``JobScheduler``; returns their names.

    Raises
    ------
    ConfigError
        If the scheduler lacks ``exit_gracefully`` (not Snakemake :data:`.workarounds.WRITTEN_FOR`'s).
    """
    if not enabled("sigterm"):
        return []
    if not hasattr(scheduler, "exit_gracefully"):
        raise ConfigError(
            f"workaround sigterm: Snakemake's scheduler has no exit_gracefully; it was written for"
            f" Snakemake {WRITTEN_FOR} (docs/speed.md)"
        )
    graceful_sigterm(scheduler)
    return ["sigterm"]
