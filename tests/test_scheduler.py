"""Tests of dipbalance.pipeline.scheduler: the workaround for Snakemake's multiplying
reevaluation timers, on a stand-in scheduler and against the installed Snakemake's own
method (the SIGTERM workaround is tested on real runs in test_robustness.py)."""

from __future__ import annotations

import inspect
import signal
import threading
import time
import types

import pytest
from snakemake import __version__ as SNAKEMAKE_VERSION
from snakemake.scheduling.job_scheduler import JobScheduler

from dipbalance.core.errors import ConfigError
from dipbalance.pipeline.scheduler import graceful_sigterm, install, one_pending_reevaluation
from dipbalance.pipeline.workarounds import GC_THRESHOLD, WRITTEN_FOR, check_snakemake


def test_the_lock_installs_the_snakemake_the_patches_were_written_for():
    assert SNAKEMAKE_VERSION == WRITTEN_FOR


DELAY = 0.05


def _stand_in():
    """An object with the two attributes the workaround uses, and Snakemake's own method."""
    s = types.SimpleNamespace(_open_jobs=threading.Semaphore(0))
    s._schedule_reevalutation = types.MethodType(JobScheduler._schedule_reevalutation, s)
    return s


def _releases(sem: threading.Semaphore) -> int:
    n = 0
    while sem.acquire(blocking=False):
        n += 1
    return n


def test_snakemake_starts_one_timer_per_round():
    """The behaviour the workaround replaces: the installed Snakemake's method starts a timer
    on every call, so n rounds in quick succession cause n more rounds."""
    s = _stand_in()
    for _ in range(5):
        s._schedule_reevalutation(DELAY)
    time.sleep(6 * DELAY)
    assert _releases(s._open_jobs) == 5


def test_one_pending_timer_at_a_time():
    s = _stand_in()
    one_pending_reevaluation(s)
    for _ in range(50):
        s._schedule_reevalutation(DELAY)
    timers = [t for t in threading.enumerate() if isinstance(t, threading.Timer)]
    assert len(timers) == 1 and timers[0].daemon
    time.sleep(6 * DELAY)
    assert _releases(s._open_jobs) == 1
    # once it has fired, the next round gets its re-check again
    s._schedule_reevalutation(DELAY)
    time.sleep(6 * DELAY)
    assert _releases(s._open_jobs) == 1


def test_concurrent_rounds_never_lose_the_wake_up():
    """Calls from many threads: every burst of calls (shorter than the timer's delay) is
    followed by exactly one release, also right after the previous timer has fired."""
    s = _stand_in()
    one_pending_reevaluation(s)
    for _ in range(5):
        threads = [threading.Thread(target=s._schedule_reevalutation, args=(0.25,)) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        time.sleep(0.4)
        assert _releases(s._open_jobs) == 1


def test_workarounds_need_the_installed_snakemakes_names():
    """The installed Snakemake has the names the workarounds replace; a scheduler without them
    stops the workflow with the workaround's name instead of leaving a silent no-op."""
    assert callable(JobScheduler._schedule_reevalutation) and callable(JobScheduler.exit_gracefully)
    assert "self._open_jobs = threading.Semaphore(0)" in inspect.getsource(JobScheduler.__init__)
    bare = types.SimpleNamespace()
    with pytest.raises(ConfigError, match="workaround sigterm: .*exit_gracefully.*9.27.1"):
        install(bare)
    assert vars(bare) == {}


def test_switched_off_workarounds_are_not_installed(monkeypatch):
    """DIPBALANCE_WITHOUT leaves a workaround out (make bench's side-by-side runs); an unknown name is an
    error naming the variable, the value and the allowed names."""
    monkeypatch.setenv("DIPBALANCE_WITHOUT", "sigterm,reevaluation")
    bare = types.SimpleNamespace()
    assert install(bare) == []
    monkeypatch.setenv("DIPBALANCE_WITHOUT", "sigterm")
    s = _stand_in()
    old = signal.getsignal(signal.SIGTERM)
    try:
        assert install(s) == ["reevaluation"]
        assert signal.getsignal(signal.SIGTERM) is old
    finally:
        signal.signal(signal.SIGTERM, old)
    monkeypatch.setenv("DIPBALANCE_WITHOUT", "reevalution")
    with pytest.raises(ConfigError, match="DIPBALANCE_WITHOUT='reevalution'.*allowed: reevaluation, sigterm"):
        install(s)


def test_other_snakemake_versions_are_refused(monkeypatch):
    """The patches stop the workflow on a Snakemake they were not written for, unless switched off."""
    check_snakemake(WRITTEN_FOR)
    with pytest.raises(ConfigError, match=r"Snakemake 9\.28\.0 is installed.*9\.27\.1.*DIPBALANCE_WITHOUT="):
        check_snakemake("9.28.0")
    monkeypatch.setenv("DIPBALANCE_WITHOUT", "reevaluation,sigterm")
    check_snakemake("9.28.0")


def test_sigterm_handler_stops_from_another_thread():
    called = threading.Event()
    s = types.SimpleNamespace(exit_gracefully=lambda: called.set() if threading.current_thread().daemon else None)
    old = signal.getsignal(signal.SIGTERM)
    try:
        graceful_sigterm(s)
        signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)
        assert called.wait(2.0)
    finally:
        signal.signal(signal.SIGTERM, old)


_GC_PROBE = """
import gc, json, sys
from dipbalance.pipeline.workarounds import settle_gc
class Node:  # an object the collector tracks
    pass
alive = [Node() for _ in range(1000)]
before = (gc.get_threshold()[0], gc.get_freeze_count())
done = settle_gc()
young = Node()
print(json.dumps({"done": done, "before": before, "threshold": gc.get_threshold()[0],
                  "frozen": gc.get_freeze_count(),
                  "old_in_generations": any(o is alive[0] for g in range(3) for o in gc.get_objects(g)),
                  "young_in_generations": any(o is young for g in range(3) for o in gc.get_objects(g))}))
"""


@pytest.mark.parametrize("without", ["", "gc"])
def test_settle_gc_freezes_what_exists_and_raises_the_threshold(without):
    """In a fresh interpreter (the test process's collector is left alone): settle_gc moves every
    object that exists to the permanent generation, where the collector no longer walks it
    (gc.get_objects of the three generations misses it), leaves later objects to the collector,
    and sets the young threshold; DIPBALANCE_WITHOUT=gc leaves Python's collector as it is."""
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, DIPBALANCE_WITHOUT=without)
    out = json.loads(
        subprocess.run([sys.executable, "-c", _GC_PROBE], env=env, capture_output=True, text=True, check=True).stdout
    )
    assert out["before"] == [700, 0]  # Python's defaults, independent of the code under test
    if without:
        assert out == {**out, "done": False, "threshold": 700, "frozen": 0, "old_in_generations": True}
    else:
        assert out["done"] and out["threshold"] == GC_THRESHOLD
        assert out["frozen"] >= 1000  # at least the Node objects made before the call
        assert out["young_in_generations"] and not out["old_in_generations"]
