"""Rule scripts in processes forked from a warm server, instead of a new interpreter per job.

Snakemake's ``script:`` directive starts a new Python for every job, which then imports
numpy, scipy, pandas, matplotlib and this library again: 1.2-2 s per job on our 2-core machine
(``python -X importtime``, ``docs/speed.md``), paid ~20 times in the paper's study. A rule written

.. code-block:: python

    run:
        warm_script("fig4.py", input, output, params, wildcards, threads, log)

(``workflow/rules/common.smk``) runs the same script with :func:`run_script` instead: the
standard library's ``forkserver`` (:mod:`multiprocessing`) is started once per workflow run with
:data:`PRELOAD` imported, and each job is a process forked from it. The job still has a process
of its own (a crash, a stray global or the process-wide matplotlib state cannot reach another
job or Snakemake), gets a ``snakemake`` object with the attributes the scripts use
(:class:`RuleJob`), and its script runs unchanged, as under ``script:``.

The forkserver is not single-threaded as multiprocessing assumes: pyarrow's allocator
(jemalloc) keeps a background thread in it. jemalloc registers its own fork handlers, and no hang
has been seen; a preloaded library that held a lock in another thread at fork time could hang a
job.

multiprocessing requires that the main module of the process that starts the jobs can be
imported without side effects (its "safe importing of the main module"): Snakemake's
``snakemake`` command guards its ``main()``, and ``python -m snakemake`` is skipped by
multiprocessing; a launcher script of one's own must guard its entry point in the same way.
"""

from __future__ import annotations

import functools
import multiprocessing
import multiprocessing.connection
import os
import runpy
import select
import signal
import sys
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["PRELOAD", "Named", "RuleJob", "RuleScriptError", "run_script"]

#: The environment of the forkserver and so of every rule script: one BLAS/OpenMP thread (set by
#: :mod:`._preload` before numpy loads). Snakemake gives a ``script:`` job as many as its
#: ``threads``; one for every job keeps the numbers independent of ``--cores``, and the one rule with
#: more threads (``estimator_bias``) spends them on its own pool of workers.
SCRIPT_ENV = {
    name: "1"
    for name in (
        "OMP_NUM_THREADS",
        "GOTO_NUM_THREADS",
        "OPENBLAS_NUM_THREADS",
        "MKL_NUM_THREADS",
        "VECLIB_MAXIMUM_THREADS",
        "NUMEXPR_NUM_THREADS",
    )
}

#: What the forkserver imports (through :mod:`._preload`, after the thread settings) before forking
#: any job: every module the rule scripts import (``tests/test_runner.py`` checks that the list
#: covers workflow/scripts/), then Snakemake's command line, which multiprocessing would otherwise
#: import in every job when Snakemake was started as the ``snakemake`` command.
PRELOAD = (
    "dipbalance.io",
    "dipbalance.pipeline.analysis",
    "dipbalance.pipeline.appendix1",
    "dipbalance.pipeline.closed_form",
    "dipbalance.pipeline.delay",
    "dipbalance.pipeline.figures",
    "dipbalance.pipeline.fit",
    "dipbalance.pipeline.groups",
    "dipbalance.pipeline.poststroke",
    "dipbalance.pipeline.recordings",
    "dipbalance.pipeline.report",
    "snakemake.cli",
)


class RuleScriptError(RuntimeError):
    """A rule script exited with a non-zero status, or its process was lost (the message or
    traceback of a script run under :func:`dipbalance.io.rule_log` is in the job's log and on stderr)."""


class Named(list):
    """A list whose named items are also attributes, like Snakemake's ``input``, ``output``,
    ``params``, ``log`` and ``wildcards`` (paths as plain ``str``)."""

    def __init__(self, items: Iterable = (), names: Mapping | None = None):
        super().__init__(items)
        self.__dict__.update(names or {})

    @classmethod
    def of(cls, namedlist) -> Named:
        """A plain copy of a Snakemake ``Namedlist`` (anything with ``items()`` of its names)."""
        return cls([_plain(v) for v in namedlist], {k: _plain(v) for k, v in namedlist.items()})

    def get(self, name: str, default=None):
        """The item called ``name``, or ``default`` (as ``Namedlist.get``)."""
        return self.__dict__.get(name, default)


def _plain(value):
    """Snakemake's path objects (str subclasses) and lists of them as ``str`` and ``list``."""
    if isinstance(value, str):
        return str(value)
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


@dataclass(frozen=True)
class RuleJob:
    """The ``snakemake`` object a rule script sees: the attributes our scripts use."""

    input: Named = field(default_factory=Named)
    output: Named = field(default_factory=Named)
    params: Named = field(default_factory=Named)
    wildcards: Named = field(default_factory=Named)
    threads: int = 1
    log: Named = field(default_factory=Named)

    @classmethod
    def of(cls, input, output, params, wildcards, threads, log) -> RuleJob:
        """From the names a Snakemake ``run:`` block has."""
        named = [Named.of(x) for x in (input, output, params, wildcards)]
        return cls(*named, threads=int(threads), log=Named.of(log))


# multiprocessing reads a child's exit status from a pipe, and Process.start() polls the other
# children too; jobs start and end on several of Snakemake's threads, so both happen under this lock
# (else two threads could both read one child's status, and the second would see 255).
_LOCK = threading.Lock()


@functools.cache
def _context():
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["dipbalance.pipeline._preload"])
    return ctx


def _exec_script(path: str, job: RuleJob) -> None:
    sys.argv = [path]  # as under ``script:``, not Snakemake's command line
    runpy.run_path(path, init_globals={"snakemake": job}, run_name="__main__")


#: The exit status multiprocessing gives a process whose forkserver died before reporting it.
_LOST = 255


def _pidfd(pid: int) -> int | None:
    """A descriptor of the job's process (Linux's pidfd: it names that process even after its pid
    is reused), or None if the process has already ended or the system has no pidfds (macOS: a
    lost server's scripts are then not stopped, though their jobs still fail)."""
    if not hasattr(os, "pidfd_open"):
        return None
    try:
        return os.pidfd_open(pid)
    except ProcessLookupError:
        return None


def _stop(fd: int) -> bool:
    """Kill the process of ``fd`` and wait until it has ended; False if it had ended already."""
    if select.select([fd], [], [], 0)[0]:
        return False
    try:
        signal.pidfd_send_signal(fd, signal.SIGKILL)
    except ProcessLookupError:
        return False
    select.select([fd], [], [], 10.0)  # readable once the process has ended
    return True


def run_script(path, job: RuleJob) -> None:
    """Run the rule script ``path`` with ``snakemake = job`` in a process forked from the warm
    server, and wait for it.

    Raises
    ------
    RuleScriptError
        If the script's process exits with a non-zero status (an exception, ``SystemExit(1)`` from
        :func:`dipbalance.io.rule_log`, or a signal), or if the forkserver ends while the script
        runs (killed, say): the script's process is then stopped (on Linux), so that it cannot
        write outputs after its job has failed. The next job starts a new forkserver.
    """
    path = Path(path).resolve()
    ctx = _context()
    with _LOCK:
        proc = ctx.Process(target=_exec_script, args=(str(path), job), name=f"rule script {path.name}")
        proc.start()
        pid, fd = proc.pid, _pidfd(proc.pid)
    try:
        multiprocessing.connection.wait([proc.sentinel])  # without the lock: other jobs start meanwhile
        with _LOCK:
            proc.join()
            status = proc.exitcode
            proc.close()
        if status == _LOST and fd is not None and _stop(fd):  # the status was lost with the server
            raise RuleScriptError(
                f"rule script {path.name}: the server that runs rule scripts (a multiprocessing"
                f" forkserver) ended while the script ran; its process {pid} was stopped"
            )
    finally:
        if fd is not None:
            os.close(fd)
    if status != 0:
        where = f"; see {job.log[0]}" if job.log else ""
        raise RuleScriptError(f"rule script {path.name} failed with exit status {status}{where}")
