"""Tests of dipbalance_workflow.workarounds: the patches of Snakemake's scheduler on a stand-in scheduler and
against the installed Snakemake's own methods, their switching off (by name, on another Snakemake release, on
a scheduler without the names they replace) and the garbage-collector setting; and the onstart of
workflow/rules/workarounds.smk in real Snakemake runs. (The SIGTERM patch is tested on real runs of the study
in test_robustness.py.)"""

from __future__ import annotations

import inspect
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import pytest
from dipbalance_workflow.workarounds import (
    ENV,
    GC_THRESHOLD,
    NEEDS,
    WORKAROUNDS,
    WRITTEN_FOR,
    enabled,
    graceful_sigterm,
    install,
    one_pending_reevaluation,
    unknown_names,
)
from snakemake import __version__ as SNAKEMAKE_VERSION
from snakemake.scheduling.job_scheduler import JobScheduler
from workflow_helpers import snakemake

ROOT = Path(__file__).resolve().parents[1]
DELAY = 0.05


@pytest.fixture(autouse=True)
def _all_enabled(monkeypatch):
    """Every workaround on unless a test says otherwise, whatever the environment of the test run."""
    monkeypatch.delenv(ENV, raising=False)


@pytest.fixture
def sigterm():
    """The process's SIGTERM handler, restored after the test: returns the handler the test started with."""
    old = signal.getsignal(signal.SIGTERM)
    yield old
    signal.signal(signal.SIGTERM, old)


def _stand_in():
    """An object with the attributes the patches use, and Snakemake's own method."""
    s = types.SimpleNamespace(_open_jobs=threading.Semaphore(0), exit_gracefully=lambda *a: None)
    s._schedule_reevalutation = types.MethodType(JobScheduler._schedule_reevalutation, s)
    return s


def _releases(sem: threading.Semaphore) -> int:
    n = 0
    while sem.acquire(blocking=False):
        n += 1
    return n


def test_the_lock_installs_the_snakemake_the_patches_were_written_for():
    lock = (ROOT / "environment.lock").read_text()
    pinned = re.findall(r"^snakemake==([^\s\\;]+)", lock, flags=re.MULTILINE)
    assert pinned == [WRITTEN_FOR] and SNAKEMAKE_VERSION == WRITTEN_FOR


def test_the_installed_scheduler_has_every_name_a_patch_replaces():
    assert set(NEEDS) == {"sigterm", "reevaluation"} and set(NEEDS) < set(WORKAROUNDS)
    assert callable(JobScheduler._schedule_reevalutation) and callable(JobScheduler.exit_gracefully)
    assert "self._open_jobs = threading.Semaphore(0)" in inspect.getsource(JobScheduler.__init__)


def test_snakemake_starts_one_timer_per_round():
    """The behaviour the patch replaces: the installed Snakemake's method starts a timer on every call, so n
    rounds in quick succession cause n more rounds."""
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
    """Calls from many threads: every burst of calls (shorter than the timer's delay) is followed by exactly
    one release, also right after the previous timer has fired."""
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


def test_sigterm_handler_stops_from_another_thread(sigterm):
    called = threading.Event()
    s = types.SimpleNamespace(exit_gracefully=lambda: called.set() if threading.current_thread().daemon else None)
    graceful_sigterm(s)
    handler = signal.getsignal(signal.SIGTERM)
    assert handler is not sigterm
    handler(signal.SIGTERM, None)
    assert called.wait(2.0)


def test_install_patches_a_scheduler_of_the_release_written_for(sigterm):
    s = _stand_in()
    warnings = []
    assert install(s, WRITTEN_FOR, warnings.append) == ["sigterm", "reevaluation"]
    assert warnings == []
    assert signal.getsignal(signal.SIGTERM) is not sigterm
    assert not isinstance(s._schedule_reevalutation, types.MethodType)  # replaced by the one-timer version
    for _ in range(20):
        s._schedule_reevalutation(DELAY)
    time.sleep(6 * DELAY)
    assert _releases(s._open_jobs) == 1


def _one_warning(lines: list[str], *words: str) -> None:
    assert len(lines) == 1 and "\n" not in lines[0].rstrip("\n"), lines
    for w in words:
        assert w in lines[0], (w, lines[0])


@pytest.mark.parametrize("version", ["9.28.0", "9.27.0", "10.0.0"])
def test_another_snakemake_release_installs_nothing_with_one_warning(sigterm, version):
    """On a release other than the one they were written for the patches switch themselves off: no
    exception, nothing changed on the scheduler or the signal handler, one line saying so."""
    s = _stand_in()
    before = dict(vars(s))
    warnings = []
    assert install(s, version, warnings.append) == []
    _one_warning(warnings, f"Snakemake {version} is installed", WRITTEN_FOR, "sigterm", "reevaluation")
    assert vars(s) == before and signal.getsignal(signal.SIGTERM) is sigterm


def test_the_warning_goes_to_stderr_by_default(sigterm, capsys):
    assert install(_stand_in(), "9.28.0") == []
    captured = capsys.readouterr()
    assert captured.out == ""
    _one_warning(captured.err.splitlines(), "Snakemake 9.28.0 is installed")


@pytest.mark.parametrize("names", [(), ("exit_gracefully",), ("exit_gracefully", "_schedule_reevalutation")])
def test_a_scheduler_lacking_a_replaced_name_installs_nothing_with_one_warning(sigterm, names):
    """A scheduler without a name a patch replaces (Snakemake renamed it): none of the patches, one line
    naming what is missing, nothing changed."""
    s = types.SimpleNamespace(**{n: (lambda *a: None) for n in names})
    before = dict(vars(s))
    warnings = []
    assert install(s, WRITTEN_FOR, warnings.append) == []
    missing = sorted({a for needs in NEEDS.values() for a in needs} - set(names))
    _one_warning(warnings, "the scheduler has no", *missing)
    assert vars(s) == before and signal.getsignal(signal.SIGTERM) is sigterm


def test_only_the_names_of_enabled_patches_are_needed(sigterm, monkeypatch):
    """With the reevaluation patch switched off, a scheduler that only has exit_gracefully gets the other."""
    monkeypatch.setenv(ENV, "reevaluation")
    s = types.SimpleNamespace(exit_gracefully=lambda *a: None)
    warnings = []
    assert install(s, WRITTEN_FOR, warnings.append) == ["sigterm"] and warnings == []
    assert signal.getsignal(signal.SIGTERM) is not sigterm


def test_switched_off_workarounds_are_not_installed(sigterm, monkeypatch):
    """DIPBALANCE_WITHOUT leaves a workaround out (make bench's side-by-side runs); with every patch off there
    is nothing to install or to warn about, whatever the release."""
    monkeypatch.setenv(ENV, "sigterm,reevaluation")
    bare = types.SimpleNamespace()
    warnings = []
    assert install(bare, WRITTEN_FOR, warnings.append) == [] and install(bare, "9.28.0", warnings.append) == []
    assert warnings == [] and vars(bare) == {}
    monkeypatch.setenv(ENV, "sigterm")
    s = _stand_in()
    assert install(s, WRITTEN_FOR, warnings.append) == ["reevaluation"] and warnings == []
    assert signal.getsignal(signal.SIGTERM) is sigterm


def test_unknown_names_are_reported(monkeypatch):
    """A typo would silently leave a workaround on: unknown_names names it (workarounds.smk stops on it)."""
    assert unknown_names() == []
    monkeypatch.setenv(ENV, " reevalution, gc,,sigterm ,zz")
    assert unknown_names() == ["reevalution", "zz"]
    assert not enabled("gc") and not enabled("sigterm") and enabled("reevaluation")
    with pytest.raises(KeyError):
        enabled("reevalution")


_GC_PROBE = """
import gc, json, sys
from dipbalance_workflow.workarounds import settle_gc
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
    """In a fresh interpreter (the test process's collector is left alone): settle_gc moves every object that
    exists to the permanent generation, where the collector no longer walks it (gc.get_objects of the three
    generations misses it), leaves later objects to the collector, and sets the young threshold;
    DIPBALANCE_WITHOUT=gc leaves Python's collector as it is."""
    env = dict(os.environ, **{ENV: without})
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


# ---------------------------------------------------------------- workarounds.smk in real Snakemake runs
SNAKEFILE = f"""
import json, signal
import dipbalance_workflow.workarounds as wa

wa.WRITTEN_FOR = config.get("written_for", wa.WRITTEN_FOR)  # a test's stand-in for another release


include: {str(ROOT / "workflow" / "rules" / "workarounds.smk")!r}


rule all:
    input:
        "out.txt",


rule one:
    output:
        "out.txt",
    shell:
        "echo ok > {{output}}"


onsuccess:
    handler = signal.getsignal(signal.SIGTERM)
    patched = {{
        "reevaluation": "_schedule_reevalutation" in vars(workflow.scheduler),
        "sigterm": getattr(handler, "__module__", None) == wa.__name__,
    }}
    print("PATCHED " + json.dumps(patched))
"""


def _run(tmp_path: Path, *args: str):
    (tmp_path / "Snakefile").write_text(SNAKEFILE)
    r = snakemake(tmp_path, "--executor", "local", "--cores", "1", *args, check=False, timeout=300)
    out = r.stdout + r.stderr
    m = re.search(r"^PATCHED (.*)$", out, flags=re.MULTILINE)
    return r.returncode, out, json.loads(m[1]) if m else None


@pytest.mark.workflow
def test_the_onstart_patches_the_running_scheduler_of_the_release_written_for(tmp_path):
    rc, out, patched = _run(tmp_path)
    assert rc == 0 and patched == {"reevaluation": True, "sigterm": True}, out[-3000:]
    assert "dipbalance:" not in out


@pytest.mark.workflow
def test_on_another_release_the_study_runs_unpatched_after_one_warning(tmp_path):
    rc, out, patched = _run(tmp_path, "--config", "written_for=0.0.0")
    assert rc == 0 and (tmp_path / "out.txt").read_text() == "ok\n", out[-3000:]
    assert patched == {"reevaluation": False, "sigterm": False}
    _one_warning(
        [ln for ln in out.splitlines() if ln.startswith("dipbalance:")], f"Snakemake {SNAKEMAKE_VERSION} is installed"
    )


@pytest.mark.workflow
def test_an_unknown_name_stops_the_workflow_naming_it(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV, "reevalution")
    rc, out, patched = _run(tmp_path)
    assert rc != 0 and patched is None and not (tmp_path / "out.txt").exists()
    assert f"environment variable {ENV}: unknown workaround(s) reevalution; allowed: {', '.join(WORKAROUNDS)}" in out
