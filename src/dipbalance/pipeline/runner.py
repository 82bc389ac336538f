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

import concurrent.futures
import concurrent.futures.process
import functools
import multiprocessing
import multiprocessing.connection
import os
import pickle
import runpy
import select
import signal
import subprocess
import sys
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from .workarounds import enabled

__all__ = [
    "POOL_JOBS_PER_CORE",
    "PRELOAD",
    "Named",
    "RuleJob",
    "RuleScriptError",
    "in_pool",
    "run_script",
    "run_script_fresh",
    "set_pool_size",
]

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
    "dipbalance.core.model",
    "dipbalance.fit.delay",
    "dipbalance.fit.grid",
    "dipbalance.fit.groups",
    "dipbalance.fit.model",
    "dipbalance.fit.recordings",
    "dipbalance.fit.sensitivity",
    "dipbalance.io",
    "dipbalance.pipeline.analysis",
    "dipbalance.pipeline.appendix1",
    "dipbalance.pipeline.closed_form",
    "dipbalance.pipeline.delay",
    "dipbalance.pipeline.figures",
    "dipbalance.pipeline.fit",
    "dipbalance.pipeline.gains",
    "dipbalance.pipeline.groups",
    "dipbalance.pipeline.poststroke",
    "dipbalance.pipeline.recordings",
    "dipbalance.pipeline.report",
    "dipbalance.pipeline.spectral",
    "dipbalance.pipeline.trials",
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
    """The forkserver with :data:`PRELOAD` imported; with ``DIPBALANCE_WITHOUT=forkserver``, ``spawn``
    (each worker of the pool a new interpreter, started once)."""
    if not enabled("forkserver"):
        return multiprocessing.get_context("spawn")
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


#: A new interpreter that runs a rule script with the pickled job on its stdin (as ``script:`` would).
_FRESH = (
    "import pickle, sys; from dipbalance.pipeline.runner import _exec_script;"
    " _exec_script(sys.argv[1], pickle.load(sys.stdin.buffer))"
)


def _check_status(path: Path, job: RuleJob, status) -> None:
    if status != 0:
        where = f"; see {job.log[0]}" if job.log else ""
        raise RuleScriptError(f"rule script {path.name} failed with exit status {status}{where}")


def run_script_fresh(path, job: RuleJob) -> None:
    """Run the rule script ``path`` in a new interpreter with the environment of :data:`SCRIPT_ENV`,
    as Snakemake's ``script:`` does: what :func:`run_script` does with ``DIPBALANCE_WITHOUT=forkserver``."""
    path = Path(path).resolve()
    env = {**os.environ, **SCRIPT_ENV}
    done = subprocess.run([sys.executable, "-c", _FRESH, str(path)], input=pickle.dumps(job), env=env, check=False)
    _check_status(path, job, done.returncode)


def run_script(path, job: RuleJob) -> None:
    """Run the rule script ``path`` with ``snakemake = job`` in a process forked from the warm
    server, and wait for it (with ``DIPBALANCE_WITHOUT=forkserver``: :func:`run_script_fresh`).

    Raises
    ------
    RuleScriptError
        If the script's process exits with a non-zero status (an exception, ``SystemExit(1)`` from
        :func:`dipbalance.io.rule_log`, or a signal), or if the forkserver ends while the script
        runs (killed, say): the script's process is then stopped (on Linux), so that it cannot
        write outputs after its job has failed. The next job starts a new forkserver.
    """
    if not enabled("forkserver"):
        return run_script_fresh(path, job)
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
    _check_status(path, job, status)


# ============================================================================ the trial path's worker pool
# Rules gains, simulate, ip and spectral are thousands of short jobs (a trial: ~15 ms of work). Run on
# Snakemake's own threads they share its GIL with the scheduler, which spends ~10-30 ms of Python per job;
# forked one process per job they would pay a fork each. They run instead in a pool of long-lived worker
# processes forked from the warm forkserver: the job's thread hands its call to a worker and waits,
# releasing the GIL to the scheduler (docs/speed.md).
_POOL_LOCK = threading.Lock()
#: Pooled jobs Snakemake runs at once per core (resource ``pool_jobs``, rules/common.smk): the pool's
#: workers then have the next job queued while Snakemake records the last one (issue 20, docs/speed.md).
POOL_JOBS_PER_CORE = 2
_POOL: list = [None, 1]  # the executor (created on first use) and its number of workers


def set_pool_size(workers: int) -> None:
    """The number of worker processes of the pool (Snakemake's ``--cores``); before its first use."""
    with _POOL_LOCK:
        if _POOL[0] is not None and _POOL[1] != int(workers):
            raise RuntimeError(f"the worker pool already runs {_POOL[1]} workers, asked for {workers}")
        _POOL[1] = max(1, int(workers))


def _exit_with(pid: int) -> None:
    """Wait until process ``pid`` (the Snakemake that started this worker) has ended, then end this
    worker at once: a worker must not outlive its workflow (killed, say) and write outputs that nobody
    records. Linux: the process's pidfd; elsewhere, a check every second."""
    fd = _pidfd(pid)
    if fd is not None:
        select.select([fd], [], [])
    else:
        while True:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            threading.Event().wait(1.0)
    os._exit(1)


def _worker_start(parent: int, env: dict) -> None:
    """Initializer of a pool worker: ``env`` (:data:`SCRIPT_ENV`, which a worker forked from the
    forkserver has already; a spawned one, ``DIPBALANCE_WITHOUT=forkserver``, gets it here, before
    it imports numpy), and a daemon thread that ends it with its Snakemake (:func:`_exit_with`)."""
    os.environ.update(env)
    threading.Thread(target=_exit_with, args=(parent,), daemon=True, name="exit with snakemake").start()


def _pool() -> concurrent.futures.ProcessPoolExecutor:
    with _POOL_LOCK:
        if _POOL[0] is None:
            _POOL[0] = concurrent.futures.ProcessPoolExecutor(
                max_workers=_POOL[1],
                mp_context=_context(),
                initializer=_worker_start,
                initargs=(os.getpid(), SCRIPT_ENV),
            )
        return _POOL[0]


def _discard(pool) -> None:
    """Drop a broken pool, so that the next job starts a new one."""
    with _POOL_LOCK:
        if _POOL[0] is pool:
            _POOL[0] = None
    pool.shutdown(wait=False, cancel_futures=True)


def in_pool(func, *args, **kwargs):
    """``func(*args, **kwargs)`` in a worker process of the pool, and its result (or its exception, raised here).

    ``func`` and ``args`` must pickle (module-level functions, plain values; Snakemake's path objects
    are passed as ``str``). A worker that dies (killed, say) fails the jobs it and the pool's other
    workers were running with :class:`RuleScriptError`; the next job starts a new pool.
    """
    pool = _pool()
    future = pool.submit(func, *(_plain(a) for a in args), **{k: _plain(v) for k, v in kwargs.items()})
    try:
        return future.result()
    except concurrent.futures.process.BrokenProcessPool as e:
        _discard(pool)
        raise RuleScriptError(f"{getattr(func, '__name__', func)}: a worker process of the pool ended: {e}") from None
