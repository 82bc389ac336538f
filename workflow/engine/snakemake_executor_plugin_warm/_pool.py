"""Long-lived worker processes, forked from one warm forkserver, that run one Python script at a time.

A worker is a process of its own (a crash, a stray global or a signal reaches no other job and not
Snakemake); it stays alive between jobs, so that a job pays neither a new interpreter nor the import of
its libraries, which the forkserver has done once (:mod:`._preload`). When a worker dies while it runs a
job (killed, out of memory), only that job fails, and the next job gets a new worker. A worker acknowledges
each job before it runs it: a job whose worker ended before that (an idle worker that died just as the job
was sent to it) never ran, and is given to another worker instead of failing.

The forkserver and every worker end with the Snakemake process that started them: the forkserver when its
connection to that process closes (the standard library's behaviour), a worker when a thread of its own sees
that process end (:func:`_exit_with`).
"""

from __future__ import annotations

import atexit
import collections
import contextlib
import multiprocessing
import multiprocessing.connection
import os
import runpy
import select
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass

#: The variable that tells :mod:`._preload` which modules to import.
PRELOAD_ENV = "SNAKEMAKE_WARM_PRELOAD"
#: What a worker sends when it has received a job, before it runs it.
STARTED = "started"
#: How many workers a job may be given that all end before they acknowledge it; then it is lost.
ATTEMPTS = 3


@dataclass(frozen=True)
class Outcome:
    """How a job ended: ``ok``; else ``error`` (the first line of the failure, and its traceback, empty for a
    script that exited with a status of its own) or ``lost`` (the worker process ended during the job, or
    :data:`ATTEMPTS` workers ended before they started it)."""

    status: str
    message: str = ""
    traceback: str = ""
    cpu_s: float = 0.0


def _exit_with(pid: int) -> None:
    """End this worker at once when process ``pid`` (its Snakemake) has ended: a worker must not outlive its
    workflow and write outputs that nobody records. Linux: the process's pidfd; elsewhere a check per second."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):
        fd = None
    if fd is not None:
        select.select([fd], [], [])
    else:
        while os.getppid() != 1:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(1.0)
    os._exit(1)


def _run(path: str, smk) -> Outcome:
    """Run the script ``path`` with ``snakemake = smk``, as Snakemake's ``script:`` would (its directory on the
    module path, ``sys.argv`` its own name)."""
    sys.argv = [path]
    scriptdir = os.path.dirname(path)
    if scriptdir not in sys.path:
        sys.path.append(scriptdir)
    t0 = time.process_time()
    try:
        runpy.run_path(path, init_globals={"snakemake": smk}, run_name="__main__")
    except SystemExit as e:
        if e.code not in (None, 0):
            return Outcome("error", f"the script exited with status {e.code}")
    except BaseException as e:  # noqa: BLE001 - reported to Snakemake, which fails the job
        return _error(e)
    return Outcome("ok", cpu_s=time.process_time() - t0)


def _error(e: BaseException) -> Outcome:
    """The ``error`` outcome of exception ``e`` (being handled): its type and first line, and its traceback."""
    first = str(e).splitlines()[0] if str(e) else ""
    return Outcome("error", f"{type(e).__name__}: {first}".rstrip(": "), traceback.format_exc())


def _serve(conn, parent: int) -> None:
    """A worker's life: acknowledge each script it is sent (:data:`STARTED`), run it, answer with its
    :class:`Outcome`, until it gets ``None``."""
    threading.Thread(target=_exit_with, args=(parent,), daemon=True, name="exit with snakemake").start()
    while True:
        task = conn.recv()
        if task is None:
            return
        conn.send(STARTED)
        conn.send(_run(*task))


@dataclass
class _Job:
    """A submitted job: what the worker is sent, whom to tell how it ended, how many workers it was given."""

    task: tuple
    done: Callable[[Outcome], None]
    attempts: int = 0
    started: bool = False


class _Worker:
    def __init__(self, ctx, parent: int):
        self.conn, child = ctx.Pipe()
        # not daemonic: a script may start processes of its own (a daemonic process may not)
        self.process = ctx.Process(target=_serve, args=(child, parent), name="warm worker")
        self.process.start()
        child.close()
        self.job: _Job | None = None


class Pool:
    """``size`` workers (started when the first jobs need them) that run queued scripts one at a time each.

    Parameters
    ----------
    size : int
        Workers at most.
    preload : sequence of str
        Modules the forkserver imports before it forks the first worker (:mod:`._preload`).
    """

    def __init__(self, size: int, preload: Sequence[str] = ()):
        self.size = max(1, int(size))
        self._preload = ",".join(preload)
        self._ctx = multiprocessing.get_context("forkserver")
        self._ctx.set_forkserver_preload([f"{__package__}._preload"])
        self._queue: collections.deque = collections.deque()
        self._idle: list[_Worker] = []
        self._busy: list[_Worker] = []
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._closed = False
        self._thread: threading.Thread | None = None
        atexit.register(self.shutdown, kill=True)  # before multiprocessing's own exit handler, which would wait

    def submit(self, path: str, smk, done: Callable[[Outcome], None]) -> None:
        """Queue the script ``path`` with ``snakemake = smk``; ``done(outcome)`` is called (on the pool's own
        thread) when it has ended."""
        with self._lock:
            if self._closed:
                raise RuntimeError("the pool is shut down")
            self._queue.append(_Job((path, smk), done))
            if self._thread is None:
                self._thread = threading.Thread(target=self._dispatch, daemon=True, name="warm pool")
                self._thread.start()
        self._wake_w.send(None)

    def _start_worker(self) -> _Worker:
        # the forkserver starts with the first worker and inherits this process's environment then: this pool's
        # list, also in place of one this process inherited from a process that ran a pool of its own (a shell
        # job's nested Snakemake would otherwise preload its parent's modules instead of its own)
        os.environ[PRELOAD_ENV] = self._preload
        return _Worker(self._ctx, os.getpid())

    def _assign(self) -> None:
        while True:
            with self._lock:
                if not self._queue or (not self._idle and len(self._busy) >= self.size):
                    return
                job = self._queue.popleft()
            while self._idle and not self._idle[-1].process.is_alive():  # ended while idle
                self._idle.pop().conn.close()
            # An error here fails this job only: raised, it would end the pool's thread, and every job of the
            # workflow would wait for ever (a forkserver that died at its preload, a failed fork; a job whose
            # ``snakemake`` object cannot be pickled, which Snakemake's own executor fails too).
            try:
                worker = self._idle.pop() if self._idle else self._start_worker()
            except Exception as e:  # noqa: BLE001 - no worker could start
                job.done(_error(e))
                continue
            worker.job = job
            job.attempts += 1
            self._busy.append(worker)
            try:
                worker.conn.send(job.task)
            except (BrokenPipeError, OSError):  # it has ended since the check above
                self._finish(worker, None)
            except Exception as e:  # noqa: BLE001 - not picklable: nothing was sent, the worker stays usable
                self._finish(worker, _error(e))

    def _finish(self, worker: _Worker, outcome: Outcome | None) -> None:
        self._busy.remove(worker)
        job, worker.job = worker.job, None
        if outcome is None:  # the worker has ended, or its forkserver has (which reports that end)
            how = self._ended(worker)
            if not job.started and job.attempts < ATTEMPTS and not self._closed:
                with self._lock:  # it never ran: first in line for the next worker
                    self._queue.appendleft(job)
                return
            before = "" if job.started else f" before it started the job ({job.attempts} workers in turn)"
            outcome = Outcome("lost", f"its worker process {worker.process.pid} ended ({how}){before}")
        else:
            self._idle.append(worker)
        job.done(outcome)

    @staticmethod
    def _ended(worker: _Worker) -> str:
        """How a worker that has ended did (its connection closed here): ``signal 9``, ``exit status 7``."""
        worker.process.join(1.0)
        code = worker.process.exitcode
        how = f"signal {-code}" if code is not None and code < 0 else f"exit status {code}"
        if code == 255:
            # also what multiprocessing reports when the forkserver has died: the worker may still run its
            # script, which must not write outputs after its job has failed; stopped here
            with contextlib.suppress(ProcessLookupError):
                os.kill(worker.process.pid, signal.SIGKILL)
            how += ", or its forkserver ended"
        worker.conn.close()
        return how

    def _receive(self, worker: _Worker) -> None:
        """Read what a busy worker has sent: its acknowledgement, its job's outcome, or that it has ended."""
        try:
            while worker.conn.poll():
                message = worker.conn.recv()
                if message == STARTED:
                    worker.job.started = True
                    continue
                self._finish(worker, message)
                return
        except (EOFError, OSError):
            pass
        else:
            if worker.process.is_alive():  # only the acknowledgement so far
                return
        self._finish(worker, None)

    def _dispatch(self) -> None:
        while not self._closed:
            self._assign()
            waits = {w.conn: w for w in self._busy}
            waits.update({w.process.sentinel: w for w in self._busy})
            for ready in multiprocessing.connection.wait([self._wake_r, *waits]):
                if ready is self._wake_r:
                    self._wake_r.recv()
                    continue
                worker = waits[ready]
                if worker not in self._busy:
                    continue  # both its connection and its sentinel were ready
                self._receive(worker)

    def shutdown(self, kill: bool = False) -> None:
        """Stop the workers: ask idle ones to end (``kill``: end every one at once)."""
        with self._lock:
            self._closed = True
            self._queue.clear()
        if self._thread is not None:
            self._wake_w.send(None)
        for w in [*self._idle, *self._busy]:
            if kill or w.job is not None:
                w.process.kill()
            else:
                try:
                    w.conn.send(None)
                except (BrokenPipeError, OSError):
                    pass
        for w in [*self._idle, *self._busy]:
            w.process.join(5.0)
