"""Tests of the workflow's execution machinery (workflow/engine): the warm executor plugin
(``snakemake_executor_plugin_warm``: its worker pool, and real Snakemake runs under ``--executor warm`` beside
``--executor local``) and what every rule script runs under (``dipbalance_workflow.script.job_log``).

The expectations are Snakemake's own behaviour (the same Snakefile under its local executor), the operating
system's (process ids, parents, signals, pidfds) and what a script was written to do."""

from __future__ import annotations

import io
import json
import os
import queue
import re
import select
import signal
import subprocess
import sys
import textwrap
import threading
import time
import types
from pathlib import Path

import pandas as pd
import pytest
from dipbalance_workflow.script import ERRORS_ENV, job_log, job_name, job_of, logged_error, run_stage
from snakemake.iocontainers import InputFiles, Log, OutputFiles, Params, Wildcards
from snakemake_executor_plugin_warm import rule_script, script_imports
from snakemake_executor_plugin_warm._env import ENV
from snakemake_executor_plugin_warm._pool import PRELOAD_ENV, Pool
from workflow_helpers import env, snakemake

from dipbalance.core.errors import ArtifactError, ConfigError, RecordingError, SimulationError

TIMEOUT = 30.0  # seconds a job of these tests may take at most (each takes milliseconds)


# ---------------------------------------------------------------- helpers
def _script(directory: Path, text: str, name: str = "script.py") -> Path:
    path = directory / name
    path.write_text(textwrap.dedent(text))
    return path


def _smk(out: Path, **kw) -> types.SimpleNamespace:
    """What the pool passes to a script as ``snakemake``: any picklable object (the executor's is Snakemake's)."""
    return types.SimpleNamespace(output=[str(out)], **kw)


def _submit(pool: Pool, path: Path, smk) -> queue.Queue:
    """Submit one job; the queue gets its Outcome."""
    q: queue.Queue = queue.Queue()
    pool.submit(str(path), smk, q.put)
    return q


def _outcome(pool: Pool, path: Path, smk):
    return _submit(pool, path, smk).get(timeout=TIMEOUT)


def _wait_for(path: Path, timeout: float = TIMEOUT) -> str:
    """The text of ``path`` once a job has written it."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if path.exists() and path.read_text():
            return path.read_text()
        time.sleep(0.01)
    raise AssertionError(f"{path} was not written within {timeout} s")


def _cmdline(pid: int) -> str:
    return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and has not ended (a zombie has)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def _ends_within(pid: int, seconds: float) -> bool:
    """Whether process ``pid`` (not a child of this one) ends within ``seconds``: its pidfd becomes readable."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True
    try:
        return bool(select.select([fd], [], [], seconds)[0])
    finally:
        os.close(fd)


@pytest.fixture(scope="module")
def pool():
    """Two workers, as ``--cores 2``; started in this process, as Snakemake starts its own."""
    p = Pool(2)
    yield p
    p.shutdown()


# A script that reports where it runs: its process, the process that forked it, and when asked, waits.
WHERE = """
import os, time
open(snakemake.output[0], "w").write(f"{os.getpid()} {os.getppid()}")
time.sleep(getattr(snakemake, "sleep", 0.0))
"""


def _where(out: Path) -> tuple[int, int]:
    pid, parent = map(int, out.read_text().split())
    return pid, parent


# ---------------------------------------------------------------- the pool, in this process
def test_scripts_run_in_long_lived_workers_forked_from_the_forkserver(pool, tmp_path):
    """One worker serves job after job (no process per job); jobs submitted at once share at most ``size``
    workers, each forked from the standard library's forkserver, none of them this process."""
    script = _script(tmp_path, WHERE)
    for k in range(5):
        assert _outcome(pool, script, _smk(tmp_path / f"seq{k}")).status == "ok"
    sequential = {_where(tmp_path / f"seq{k}") for k in range(5)}
    assert len(sequential) == 1
    queues = [_submit(pool, script, _smk(tmp_path / f"par{k}", sleep=0.2)) for k in range(8)]
    assert [q.get(timeout=TIMEOUT).status for q in queues] == ["ok"] * 8
    concurrent = {_where(tmp_path / f"par{k}") for k in range(8)}
    assert len({pid for pid, _ in concurrent}) == 2  # both workers, never more
    for pid, parent in sequential | concurrent:
        assert pid != os.getpid() and parent != os.getpid()
        assert "multiprocessing.forkserver" in _cmdline(parent)


def test_a_scripts_globals_do_not_reach_the_next_job(pool, tmp_path):
    """Each job runs its script in a namespace of its own (as ``script:`` does, a new ``__main__``), with
    ``snakemake`` given and ``sys.argv`` its own path, though the worker is the same."""
    script = _script(
        tmp_path,
        """
        import json, os, sys
        seen = {"left": "left_by_a_job" in globals(), "name": __name__, "file": __file__, "argv": sys.argv,
                "snakemake": snakemake.output, "pid": os.getpid()}
        open(snakemake.output[0], "w").write(json.dumps(seen))
        left_by_a_job = 1
        """,
    )
    runs = []
    for k in range(2):
        assert _outcome(pool, script, _smk(tmp_path / f"out{k}")).status == "ok"
        runs.append(json.loads((tmp_path / f"out{k}").read_text()))
    assert runs[0]["pid"] == runs[1]["pid"]
    for k, seen in enumerate(runs):
        assert seen == {**seen, "left": False, "name": "__main__", "file": str(script), "argv": [str(script)]}
        assert seen["snakemake"] == [str(tmp_path / f"out{k}")]


def test_an_exception_is_an_error_with_its_first_line_and_traceback(pool, tmp_path):
    script = _script(
        tmp_path,
        """
        x = 1
        raise ValueError("first line\\nsecond line")
        """,
    )
    got = _outcome(pool, script, _smk(tmp_path / "out"))
    assert (got.status, got.message) == ("error", "ValueError: first line")
    assert got.traceback.startswith("Traceback (most recent call last)")
    assert f'File "{script}", line 3, in <module>' in got.traceback
    assert got.traceback.endswith("ValueError: first line\nsecond line\n")
    bare = _outcome(pool, _script(tmp_path, "raise RuntimeError\n", "bare.py"), _smk(tmp_path / "out"))
    assert (bare.status, bare.message) == ("error", "RuntimeError")


@pytest.mark.parametrize(
    "code, status, message",
    [
        ("raise SystemExit(3)", "error", "the script exited with status 3"),
        ("import sys; sys.exit('bad input')", "error", "the script exited with status bad input"),
        ("raise SystemExit(0)", "ok", ""),
        ("raise SystemExit", "ok", ""),
    ],
)
def test_system_exit_is_the_scripts_status(pool, tmp_path, code, status, message):
    """A script's own exit status: non-zero fails the job (without a traceback), zero or none is success;
    either way the worker lives on."""
    script = _script(tmp_path, f"import os\nopen(snakemake.output[0], 'w').write(str(os.getpid()))\n{code}\n")
    got = _outcome(pool, script, _smk(tmp_path / "out"))
    assert (got.status, got.message, got.traceback) == (status, message, "")
    assert _running(int((tmp_path / "out").read_text()))


def test_concurrent_jobs_each_get_their_own_outcome(pool, tmp_path):
    """Jobs submitted from many threads at once (as Snakemake's scheduler and the pool's own thread do): every
    failing job gets its own status, every other succeeds and wrote its output."""
    ok = _script(tmp_path, "open(snakemake.output[0], 'w').write('ok')\n", "ok.py")
    bad = _script(tmp_path, "raise SystemExit(3)\n", "bad.py")
    results = {}

    def one(t):
        for k in range(t * 10, t * 10 + 10):
            got = _outcome(pool, bad if k % 2 else ok, _smk(tmp_path / f"out{k}"))
            results[k] = (got.status, got.message)

    threads = [threading.Thread(target=one, args=(t,)) for t in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wrong = {
        k: r
        for k, r in results.items()
        if r != (("error", "the script exited with status 3") if k % 2 else ("ok", ""))
        or (not k % 2 and (tmp_path / f"out{k}").read_text() != "ok")
    }
    assert len(results) == 160 and not wrong, wrong


VICTIM = """
import os, time
from pathlib import Path
out = Path(snakemake.output[0])
Path(f"{out}.pid").write_text(str(os.getpid()))
while not Path(f"{out}.exit").exists():
    time.sleep(0.01)
os._exit(7)
"""
SURVIVOR = """
import os, time
from pathlib import Path
out = Path(snakemake.output[0])
Path(f"{out}.pid").write_text(str(os.getpid()))
while not Path(f"{out}.go").exists():
    time.sleep(0.01)
out.write_text("done")
"""


@pytest.mark.parametrize("how", ["SIGKILL", "SIGTERM", "exit 7"])
def test_a_worker_that_dies_fails_only_its_job_and_the_next_job_gets_a_new_worker(pool, tmp_path, how):
    """A worker killed (or ending by itself) during its job: that job is ``lost``, naming the worker and how
    it ended; a job running at the same time on the other worker goes on and succeeds; later jobs get a new
    worker in its place (still two at most)."""
    victim = _script(tmp_path, VICTIM, "victim.py")
    survivor = _script(tmp_path, SURVIVOR, "survivor.py")
    v_out, s_out = tmp_path / "victim", tmp_path / "survivor"
    v_q, s_q = _submit(pool, victim, _smk(v_out)), _submit(pool, survivor, _smk(s_out))
    v_pid, s_pid = int(_wait_for(Path(f"{v_out}.pid"))), int(_wait_for(Path(f"{s_out}.pid")))
    assert v_pid != s_pid
    if how == "exit 7":
        Path(f"{v_out}.exit").write_text("")
        expected = "exit status 7"
    else:
        os.kill(v_pid, getattr(signal, how))
        expected = f"signal {getattr(signal, how).value}"
    lost = v_q.get(timeout=TIMEOUT)
    assert (lost.status, lost.message) == ("lost", f"its worker process {v_pid} ended ({expected})")
    assert s_q.empty() and _running(s_pid)  # the other job still runs
    Path(f"{s_out}.go").write_text("")
    assert s_q.get(timeout=TIMEOUT).status == "ok" and s_out.read_text() == "done"
    where = _script(tmp_path, WHERE, "where.py")  # written once: a worker may be reading it already
    queues = [_submit(pool, where, _smk(tmp_path / f"next{k}", sleep=0.2)) for k in (0, 1)]
    assert [q.get(timeout=TIMEOUT).status for q in queues] == ["ok", "ok"]
    pids = {_where(tmp_path / f"next{k}")[0] for k in (0, 1)}
    assert len(pids) == 2 and v_pid not in pids


def test_a_killed_forkserver_stops_the_scripts_it_forked_and_the_next_job_runs(pool, tmp_path):
    """The forkserver killed while a script runs: its job fails saying so, the script is stopped (it must not
    write its output after its job has failed), and the next job runs (a new forkserver, a new worker)."""
    script = _script(tmp_path, SURVIVOR)
    out = tmp_path / "out"
    q = _submit(pool, script, _smk(out))
    pid = int(_wait_for(Path(f"{out}.pid")))
    forkserver = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    assert "multiprocessing.forkserver" in _cmdline(forkserver)
    os.kill(forkserver, signal.SIGKILL)
    lost = q.get(timeout=TIMEOUT)
    assert lost.status == "lost" and f"its worker process {pid} ended" in lost.message
    assert "forkserver" in lost.message
    Path(f"{out}.go").write_text("")
    time.sleep(0.3)
    assert not out.exists() and not _running(pid)
    got = _outcome(pool, _script(tmp_path, WHERE, "where.py"), _smk(tmp_path / "next"))
    assert got.status == "ok"
    new_pid, new_forkserver = _where(tmp_path / "next")
    assert new_pid != pid and new_forkserver != forkserver


def test_a_job_whose_snakemake_object_cannot_be_sent_fails_alone(pool, tmp_path):
    """An object that cannot be pickled (Snakemake's own executor fails such a job too) fails its job with
    the error, and the pool goes on: the next job runs."""
    script = _script(tmp_path, WHERE)
    got = _outcome(pool, script, _smk(tmp_path / "out", lock=threading.Lock()))
    assert (got.status, got.message) == ("error", "TypeError: cannot pickle '_thread.lock' object")
    assert "Traceback (most recent call last)" in got.traceback and not (tmp_path / "out").exists()
    assert _outcome(pool, script, _smk(tmp_path / "next")).status == "ok"


def test_a_job_sent_to_an_idle_worker_that_dies_before_reading_it_runs_on_another(tmp_path):
    """The race of a job submitted just as an idle worker died: the pool saw the worker alive and sent it the
    job, and the worker ended before it read it. The job never ran, so it is not lost: another worker runs
    it. Made deterministic: the idle worker is stopped (SIGSTOP, it cannot read), the job is sent to it, and
    then it is killed."""
    p = Pool(1)
    try:
        where = _script(tmp_path, WHERE)
        assert _outcome(p, where, _smk(tmp_path / "first")).status == "ok"
        idle = _where(tmp_path / "first")[0]
        (worker,) = p._idle
        sent, send = threading.Event(), worker.conn.send
        worker.conn.send = lambda task: (send(task), sent.set())
        os.kill(idle, signal.SIGSTOP)
        q = _submit(p, where, _smk(tmp_path / "second"))
        assert sent.wait(TIMEOUT)
        os.kill(idle, signal.SIGKILL)
        got = q.get(timeout=TIMEOUT)
        assert (got.status, got.message) == ("ok", "")
        assert _where(tmp_path / "second")[0] not in (idle, os.getpid())
    finally:
        p.shutdown(kill=True)


class _ExitsWhenUnpickled:
    """Part of a job that ends the worker as it receives the job (unpickled there), before it can start it."""

    def __reduce__(self):
        return (os._exit, (3,))


def test_a_job_that_no_worker_lives_to_start_is_lost_after_three_workers(tmp_path):
    """A job whose worker ends before it acknowledges the job is given to another worker, but not for ever:
    after three workers in turn it fails, saying so; the next job runs."""
    p = Pool(1)
    try:
        where = _script(tmp_path, WHERE)
        got = _outcome(p, where, _smk(tmp_path / "never", poison=_ExitsWhenUnpickled()))
        assert got.status == "lost" and not (tmp_path / "never").exists()
        assert re.fullmatch(
            r"its worker process \d+ ended \(exit status 3\) before it started the job \(3 workers in turn\)",
            got.message,
        ), got.message
        assert _outcome(p, where, _smk(tmp_path / "next")).status == "ok"
    finally:
        p.shutdown(kill=True)


def test_shutdown_ends_the_workers_and_refuses_new_jobs(tmp_path):
    """As at the end of a Snakemake run: an idle worker is asked to end, and ends; a later job is an error."""
    p = Pool(1)
    assert _outcome(p, _script(tmp_path, WHERE), _smk(tmp_path / "out")).status == "ok"
    pid = _where(tmp_path / "out")[0]
    p.shutdown()
    assert _ends_within(pid, 5.0)
    with pytest.raises(RuntimeError, match="shut down"):
        p.submit(str(tmp_path / "script.py"), _smk(tmp_path / "out"), lambda _: None)


# ---------------------------------------------------------------- the pool in a process of its own
# the head of every program below (a worker imports the program again, as multiprocessing's __mp_main__)
DRIVER = """
import json, os, queue, subprocess, sys, time, types
from snakemake_executor_plugin_warm._pool import PRELOAD_ENV, Pool

def run_all(pool, paths, tag="out"):
    q = queue.Queue()
    for i, path in enumerate(paths):
        pool.submit(path, types.SimpleNamespace(output=[f"{path}.{tag}"]), lambda o, i=i: q.put((i, o)))
    got = dict(q.get(timeout=60) for _ in paths)
    return [vars(got[i]) for i in range(len(paths))]
"""


def _pythonpath(directory: Path) -> dict:
    """The environment entry that puts ``directory`` first on the module path of a new interpreter."""
    return {"PYTHONPATH": os.pathsep.join(filter(None, [str(directory), os.environ.get("PYTHONPATH")]))}


def _program(tmp_path: Path, main: str, *args: str, extra_env: dict | None = None, drop=()) -> tuple[str, str]:
    """Run ``DRIVER`` + ``main`` (under ``if __name__ == "__main__"``) in a new interpreter; (stdout, stderr)."""
    prog = tmp_path / "program.py"
    prog.write_text(DRIVER + 'if __name__ == "__main__":\n' + textwrap.indent(textwrap.dedent(main), "    "))
    e = {k: v for k, v in env().items() if k not in drop}
    e.update(extra_env or {})
    r = subprocess.run([sys.executable, str(prog), *args], env=e, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-4000:]
    return r.stdout, r.stderr


BLAS_PROBE = """
import ctypes, json, os
def blas_threads():
    \"\"\"{library: its thread count}, asked of every OpenBLAS that numpy and scipy have loaded.\"\"\"
    out = {}
    for path in {line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line}:
        lib = ctypes.CDLL(path)
        for name in ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads"):
            if hasattr(lib, name):
                out[os.path.basename(path)] = getattr(lib, name)()
                break
    return out
"""


def test_a_worker_has_one_blas_thread_and_the_preloaded_modules(tmp_path):
    """In a process without any thread setting: the modules asked for are imported before the first job
    (the script finds them loaded), the job's environment asks for one thread, and the BLAS pools themselves
    have one (a new interpreter on this machine has one per core)."""
    script = _script(
        tmp_path,
        "import sys\nPRELOADED = [m for m in ('numpy', 'scipy.linalg') if m in sys.modules]\n"
        + BLAS_PROBE
        + "import numpy, scipy.linalg\n"
        + f"KEYS = {sorted(ENV)!r}\n"
        + "json.dump({'preloaded': PRELOADED, 'env': {k: os.environ.get(k) for k in KEYS}, 'blas': blas_threads()},"
        " open(snakemake.output[0], 'w'))\n",
    )
    stdout, _ = _program(
        tmp_path,
        "print(json.dumps(run_all(Pool(1, ['numpy', 'scipy.linalg']), [sys.argv[1]])))\n",
        str(script),
        drop=ENV,
    )
    assert [o["status"] for o in json.loads(stdout)] == ["ok"]
    got = json.loads(Path(f"{script}.out").read_text())
    assert got["preloaded"] == ["numpy", "scipy.linalg"]
    assert got["env"] == ENV and set(ENV.values()) == {"1"}
    assert got["blas"] and set(got["blas"].values()) == {1}, got["blas"]
    plain = subprocess.run(
        [sys.executable, "-c", BLAS_PROBE + "import numpy, scipy.linalg\nprint(json.dumps(blas_threads()))"],
        env={k: v for k, v in env().items() if k not in ENV},
        capture_output=True,
        text=True,
        check=True,
    )
    if (os.cpu_count() or 1) > 1:  # the control: without the worker's setting, more than one
        assert max(json.loads(plain.stdout).values()) > 1


def test_a_module_that_fails_to_preload_fails_only_the_jobs_that_import_it(tmp_path):
    """A module that raises (or exits) at import: the forkserver survives and names it once on stderr; a
    job that imports it fails with the module's own error, the other jobs run, on the same worker."""
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "broken_at_import.py").write_text("raise ValueError('a bug in the module')\n")
    (mods / "exits_at_import.py").write_text("raise SystemExit('no display')\n")
    light = _script(tmp_path, "import json, os\nopen(snakemake.output[0], 'w').write(str(os.getpid()))\n", "light.py")
    needs_broken = _script(tmp_path, "import broken_at_import\n", "needs_broken.py")
    needs_exiting = _script(tmp_path, "import exits_at_import\n", "needs_exiting.py")
    main = """
    pool = Pool(1, ["broken_at_import", "exits_at_import", "json"])
    got = run_all(pool, sys.argv[1:2]) + run_all(pool, sys.argv[2:4]) + run_all(pool, sys.argv[4:], "again")
    print(json.dumps(got))
    """
    paths = [str(p) for p in (light, needs_broken, needs_exiting, light)]
    stdout, stderr = _program(tmp_path, main, *paths, extra_env=_pythonpath(mods))
    got = json.loads(stdout)
    assert [(o["status"], o["message"]) for o in got] == [
        ("ok", ""),
        ("error", "ValueError: a bug in the module"),
        ("error", "the script exited with status no display"),
        ("ok", ""),
    ]
    assert f'File "{mods / "broken_at_import.py"}", line 1' in got[1]["traceback"]
    assert Path(f"{light}.out").read_text() == Path(f"{light}.again").read_text()  # the same worker
    assert stderr.count("could not preload broken_at_import (ValueError: a bug in the module)") == 1
    assert stderr.count("could not preload exits_at_import (SystemExit: no display)") == 1


def test_a_pool_preloads_its_own_list_not_one_it_inherited(tmp_path):
    """A process that runs a pool starts others that run their own (a nested Snakemake of a shell job): each
    forkserver has imported its own pool's modules, none of its parent's (also when its own list is empty)."""
    mods = tmp_path / "mods"
    mods.mkdir()
    for name in ("mod_outer", "mod_inner"):
        (mods / f"{name}.py").write_text("")
    which = _script(
        tmp_path,
        """
        import sys
        loaded = [m for m in ("mod_outer", "mod_inner") if m in sys.modules]
        open(snakemake.output[0], "w").write(" ".join(loaded))
        """,
    )
    main = """
    if sys.argv[2] == "outer":
        run_all(Pool(1, ["mod_outer"]), [sys.argv[1]], "outer")
        for inner in ("inner", "empty"):
            subprocess.run([sys.executable, __file__, sys.argv[1], inner], check=True)
    else:
        run_all(Pool(1, ["mod_inner"] if sys.argv[2] == "inner" else []), [sys.argv[1]], sys.argv[2])
    """
    _program(tmp_path, main, str(which), "outer", extra_env=_pythonpath(mods), drop=[PRELOAD_ENV])
    loaded = {tag: Path(f"{which}.{tag}").read_text() for tag in ("outer", "inner", "empty")}
    assert loaded == {"outer": "mod_outer", "inner": "mod_inner", "empty": ""}


@pytest.mark.parametrize("pidfd", [True, False], ids=["pidfd", "no-pidfd"])
def test_workers_and_forkserver_end_when_their_process_is_killed(tmp_path, pidfd):
    """SIGKILL of the process that started the pool (Snakemake: the OOM killer, a node failure) must not leave
    workers that go on writing outputs nobody records: a busy and an idle worker and the forkserver end
    within seconds. Also where the system has no pidfds (macOS), where a worker checks once a second."""
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "no_pidfd.py").write_text("import os\ndel os.pidfd_open\n")
    busy = _script(
        tmp_path,
        """
        import os, time
        from pathlib import Path
        out = Path(snakemake.output[0])
        Path(f"{out}.pid").write_text(f"{os.getpid()} {os.getppid()} {hasattr(os, 'pidfd_open')}")
        while not Path(f"{out}.go").exists():
            time.sleep(0.01)
        out.write_text("written after its Snakemake had ended")
        """,
        "busy.py",
    )
    idle = _script(tmp_path, "import os\nopen(snakemake.output[0] + '.pid', 'w').write(str(os.getpid()))\n", "idle.py")
    prog = tmp_path / "program.py"
    preload = [] if pidfd else ["no_pidfd"]
    prog.write_text(
        DRIVER
        + textwrap.dedent(f"""
        if __name__ == "__main__":
            pool = Pool(2, {preload!r})
            for path in sys.argv[1:]:
                pool.submit(path, types.SimpleNamespace(output=[path + ".out"]), lambda o: None)
            time.sleep(120)
        """)
    )
    parent = subprocess.Popen([sys.executable, str(prog), str(busy), str(idle)], env={**env(), **_pythonpath(mods)})
    try:
        b_pid, forkserver, has_pidfd = _wait_for(Path(f"{busy}.out.pid")).split()
        i_pid = int(_wait_for(Path(f"{idle}.out.pid")))
    finally:
        parent.kill()
        parent.wait()
    assert has_pidfd == str(pidfd)
    for pid in (int(b_pid), i_pid, int(forkserver)):
        assert _ends_within(pid, 5.0), f"process {pid} outlived the pool's process by 5 s"
    Path(f"{busy}.out.go").write_text("")
    time.sleep(0.2)
    assert not Path(f"{busy}.out").exists()


# ---------------------------------------------------------------- which jobs run warm, and what they preload
def test_script_imports_are_the_modules_a_script_imports_at_its_top_level(tmp_path):
    script = _script(
        tmp_path,
        """
        import os, xml.dom.minidom as md
        from email.mime import text
        from . import sibling
        try:
            import not_at_top
        except ImportError:
            pass

        def f():
            import inside_a_function
        """,
    )
    assert script_imports(script) == ["os", "xml.dom.minidom", "email.mime"]
    assert script_imports(_script(tmp_path, "def (:\n", "broken.py")) == []
    assert script_imports(tmp_path / "absent.py") == []


def test_rule_script_is_the_python_script_snakemake_would_run(tmp_path):
    """Relative to the file that defines the rule; not a script of another language, nor one whose path
    has wildcards, nor a rule without ``script:``."""
    basedir = types.SimpleNamespace(get_path_or_uri=lambda secret_free: str(tmp_path / "rules"))

    def rule(script):
        return types.SimpleNamespace(script=script, basedir=basedir)

    assert rule_script(rule("../scripts/a.py")) == (tmp_path / "scripts" / "a.py").resolve()
    assert rule_script(rule(str(tmp_path / "b.py"))) == (tmp_path / "b.py").resolve()
    for other in ("../scripts/a.R", "../scripts/{name}.py", None):
        assert rule_script(rule(other)) is None


# ---------------------------------------------------------------- run_stage: the script of every rule
def _files(cls, named: dict, unnamed=()):
    """Snakemake's list of a job's files as it builds it: a named file, a named range of files, unnamed ones."""
    out = cls()
    for name, value in named.items():
        start = len(out)
        out.extend(value if isinstance(value, list) else [value])
        out._set_name(name, start, end=len(out) if isinstance(value, list) else None)
    out.extend(unnamed)
    return out


def _stage_job(tmp_path: Path, output: dict, unnamed=()) -> types.SimpleNamespace:
    parts = [tmp_path / f"s{k}.parquet" for k in range(2)]
    for k, path in enumerate(parts):
        pd.DataFrame({"pset": [f"set{k}"], "f_hz": [1.0 + k]}).to_parquet(path)
    stage = {"function": "dipbalance.pipeline.spectral.build_spectral_table", "code": "0" * 16}
    return types.SimpleNamespace(
        rule="spectral_tables",
        input=_files(InputFiles, {"summaries": [str(p) for p in parts]}),
        output=_files(OutputFiles, output, unnamed),
        params=Params(fromdict={"stage": stage, "analysis": {"f_min": 0.5}}),
        wildcards=Wildcards(fromdict={}),
        log=Log(toclone=[str(tmp_path / "logs" / "job.log")]),
        threads=3,
    )


def test_job_of_gives_the_named_files_params_and_wildcards_as_plain_values(tmp_path):
    smk = _stage_job(tmp_path, {"csv": str(tmp_path / "a.csv"), "parquet": str(tmp_path / "a.parquet")})
    smk.wildcards = Wildcards(fromdict={"pset": "table1/alpha=1e6"})
    job = job_of(smk)
    assert job.input == {"summaries": [str(tmp_path / "s0.parquet"), str(tmp_path / "s1.parquet")]}
    assert type(job.input.summaries) is list and job.output.csv == str(tmp_path / "a.csv")
    assert job.params == {"analysis": {"f_min": 0.5}}  # the stage param is the runner's, not the stage's
    assert job.wildcards.pset == "table1/alpha=1e6" and job.threads == 3
    with pytest.raises(AttributeError, match=r"no 'tsv' among \['csv', 'parquet'\]"):
        _ = job.output.tsv


def test_run_stage_runs_the_named_stage_function_on_the_job(tmp_path):
    """rule spectral_tables's stage through the stage script's runner: the two summaries concatenated, in order."""
    out = {"csv": str(tmp_path / "t.csv"), "parquet": str(tmp_path / "t.parquet")}
    run_stage(_stage_job(tmp_path, out))
    got = pd.read_parquet(out["parquet"])
    assert list(got["pset"]) == ["set0", "set1"] and list(pd.read_csv(out["csv"])["f_hz"]) == [1.0, 2.0]
    assert (tmp_path / "logs/job.log").read_text().startswith("cpu_s: ")


def test_an_unnamed_output_is_one_line_naming_the_rule(tmp_path):
    smk = _stage_job(tmp_path, {"csv": str(tmp_path / "t.csv")}, unnamed=[str(tmp_path / "t.parquet")])
    with pytest.raises(ValueError, match=r"^rule spectral_tables: every output must be named \(1 of 2 are\)$"):
        job_of(smk)


# ---------------------------------------------------------------- job_log, in this process
def _job(tmp_path: Path, rule: str = "simulate", **wildcards) -> types.SimpleNamespace:
    """The parts of a ``snakemake`` object that job_log reads; the log in a directory that does not exist yet."""
    return types.SimpleNamespace(
        rule=rule, wildcards=Wildcards(fromdict=wildcards), log=Log(toclone=[str(tmp_path / "logs" / "job.log")])
    )


def test_job_name_names_the_rule_and_its_wildcards(tmp_path):
    assert job_name(_job(tmp_path, pset="table1/alpha=1e6", trial="03")) == (
        "rule simulate (pset=table1/alpha=1e6, trial=03)"
    )
    assert job_name(_job(tmp_path, "report")) == "rule report"


@pytest.mark.parametrize("error", [ArtifactError, ConfigError, RecordingError, SimulationError])
@pytest.mark.parametrize("by_logger", [False, True], ids=["terminal", "logger"])
def test_an_expected_error_is_one_line_and_exit_status_1(tmp_path, capsys, monkeypatch, error, by_logger):
    """The terminal gets one line (unless a logger plugin prints it from the log: ERRORS_ENV), the log the
    traceback and then the same message as its last line, which logged_error reads back."""
    if by_logger:
        monkeypatch.setenv(ERRORS_ENV, "logger")
    else:
        monkeypatch.delenv(ERRORS_ENV, raising=False)
    job = _job(tmp_path, pset="table1/alpha=1e6", trial="03")
    stderr = sys.stderr
    with pytest.raises(SystemExit) as e:
        with job_log(job):
            raise error("key 'x': value 3\nis not allowed")
    assert e.value.code == 1 and e.value.__suppress_context__  # no traceback of the error
    assert sys.stderr is stderr
    line = "rule simulate (pset=table1/alpha=1e6, trial=03): key 'x': value 3 is not allowed\n"
    assert capsys.readouterr().err == ("" if by_logger else line)
    log = (tmp_path / "logs" / "job.log").read_text()
    assert log.startswith("Traceback (most recent call last)") and f"{error.__name__}: key 'x': value 3\n" in log
    assert log.endswith("\nerror: key 'x': value 3 is not allowed\n")
    assert logged_error([tmp_path / "logs" / "job.log"]) == "key 'x': value 3 is not allowed"


class _Writes(io.RawIOBase):
    """A raw stream that records each write, as the system calls on Snakemake's stderr pipe."""

    def __init__(self):
        self.calls: list[bytes] = []

    def writable(self):
        return True

    def write(self, b):
        self.calls.append(bytes(b))
        return len(b)


def test_an_expected_errors_line_is_one_write_to_an_unbuffered_stderr(tmp_path, monkeypatch):
    """Jobs in warm workers share Snakemake's stderr; under PYTHONUNBUFFERED every write is a system call of its
    own, so a line written in two pieces runs into another job's line written at the same time: one write."""
    raw = _Writes()
    monkeypatch.setattr(sys, "stderr", io.TextIOWrapper(raw, write_through=True))  # as python -u makes it
    with pytest.raises(SystemExit):
        with job_log(_job(tmp_path, pset="a", trial="05")):
            raise ArtifactError("cannot write artifact x: no space left on device")
    assert raw.calls == [b"rule simulate (pset=a, trial=05): cannot write artifact x: no space left on device\n"]


def test_an_unexpected_exception_is_raised_again_with_its_traceback_in_the_log(tmp_path, capsys):
    job = _job(tmp_path, pset="a")
    stderr = sys.stderr
    boom = KeyError("boom")
    with pytest.raises(KeyError) as e:
        with job_log(job):
            raise boom
    assert e.value is boom and sys.stderr is stderr
    assert capsys.readouterr().err == ""  # Snakemake (or the pool) reports it, with the traceback
    log = (tmp_path / "logs" / "job.log").read_text()
    assert log.startswith("Traceback (most recent call last)") and log.endswith("KeyError: 'boom'\n")
    assert "cpu_s" not in log


def test_a_successful_job_has_its_messages_and_its_cpu_time_in_the_log(tmp_path, capsys):
    """The job's stderr goes to its log (the terminal gets nothing); the last line is the CPU time of the
    body, which here is a busy loop of a measured length."""
    stderr = sys.stderr
    with job_log(_job(tmp_path, pset="a")) as log:
        print("a message of the job", file=sys.stderr)
        assert log is sys.stderr
        t0 = time.process_time()
        while time.process_time() - t0 < 0.2:
            pass
        busy = time.process_time() - t0
    assert sys.stderr is stderr and capsys.readouterr().err == ""
    lines = (tmp_path / "logs" / "job.log").read_text().splitlines()
    assert lines[0] == "a message of the job" and len(lines) == 2
    m = re.fullmatch(r"cpu_s: (\d+\.\d{4})", lines[1])
    assert m, lines[1]
    # at least the loop (less the rounding to 4 decimals), and the print and the bookkeeping take < 50 ms
    assert busy - 5e-5 <= float(m[1]) <= busy + 0.05


# ---------------------------------------------------------------- real Snakemake runs, warm and local
SNAKEFILE = """
configfile: "config.yaml"


rule all:
    input:
        expand("out/echo_{name}.json", name=["a", "b"]),
        expand("out/where_{k}.txt", k=range(3)),
        "out/benchmarked.txt",
        "out/shadowed.txt",
        "out/shell.txt",
        "out/run.txt",


rule echo:
    input:
        human="in/h.csv",
        trials=["in/t0.parquet", "in/t1.parquet"],
    output:
        table="out/echo_{name}.json",
    log:
        main="logs/echo_{name}.log",
    params:
        analysis={"fmin": 0.5, "bands": [1, 2]},
        label=lambda w: f"set-{w.name}",
    threads: 2
    resources:
        mem_mb=100,
    script:
        "scripts/echo.py"


rule where:
    output:
        "out/where_{k}.txt",
    script:
        "scripts/where.py"


rule benchmarked:
    output:
        "out/benchmarked.txt",
    benchmark:
        "bench/benchmarked.tsv"
    script:
        "scripts/where.py"


rule shadowed:
    output:
        "out/shadowed.txt",
    shadow:
        "minimal"
    script:
        "scripts/where.py"


rule shell_job:
    output:
        "out/shell.txt",
    shell:
        "echo $$ > {output}"


rule run_job:
    output:
        "out/run.txt",
    run:
        import os

        with open(output[0], "w") as f:
            f.write(f"{os.getpid()} {os.getppid()}")
"""

# what the script sees, in plain JSON; its first line notes which of two modules were loaded before it ran
ECHO = """
import sys
PRELOADED = [m for m in ("xml.dom.minidom", "email.mime.text") if m in sys.modules]
import json, os
import xml.dom.minidom


def plain(v):
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): plain(x) for k, x in v.items()}
    return v if v is None or isinstance(v, (bool, int, float)) else str(v)


s = snakemake
seen = {k: {"all": plain(list(getattr(s, k))), "named": plain(dict(getattr(s, k).items()))}
        for k in ("input", "output", "params", "wildcards", "log", "resources")}
seen.update(
    threads=s.threads, config=s.config, rule=s.rule, bench_iteration=s.bench_iteration, scriptdir=s.scriptdir,
    type=f"{type(s).__module__}.{type(s).__qualname__}", absent=s.input.get("absent"), first_param=plain(s.params[0]),
    types=sorted({type(v).__name__ for v in [*s.input, *s.input.trials, *s.output, *s.log]}),
    file=__file__, name=__name__, cwd=os.getcwd(),
    # how it ran: not compared between the executors
    pid=os.getpid(), parent=open(f"/proc/{os.getppid()}/cmdline").read().replace("\\0", " "), argv=sys.argv,
    preloaded=PRELOADED, env={k: os.environ.get(k) for k in KEYS},
)
open(s.output.table, "w").write(json.dumps(seen))
"""
WHERE_JOB = """
import os
parent = open(f"/proc/{os.getppid()}/cmdline").read().replace("\\0", " ")
open(snakemake.output[0], "w").write(f"{os.getpid()}\\n{parent}")
"""
HOW_IT_RAN = ("pid", "parent", "argv", "preloaded", "env")


def _echo_project(wd: Path) -> Path:
    (wd / "scripts").mkdir(parents=True)
    (wd / "in").mkdir()
    for name in ("h.csv", "t0.parquet", "t1.parquet"):
        (wd / "in" / name).write_text(name)
    (wd / "Snakefile").write_text(SNAKEFILE)
    (wd / "config.yaml").write_text("study:\n  name: tiny\n  trials: 3\n")
    (wd / "scripts" / "echo.py").write_text(f"KEYS = {sorted(ENV)!r}\n" + ECHO)
    (wd / "scripts" / "where.py").write_text(WHERE_JOB)
    return wd


def _ran(wd: Path, name: str) -> tuple[int, bool]:
    """(pid, whether its parent is a forkserver) of a job of the where script."""
    pid, parent = (wd / "out" / name).read_text().split("\n", 1)
    return int(pid), "multiprocessing.forkserver" in parent


@pytest.fixture(scope="module")
def echo_runs(tmp_path_factory):
    """The echo project run once under each executor: {executor: (workdir, completed process)}."""
    runs = {}
    # the local run makes only the script jobs it is compared on; the warm one every job
    scripts = [f"out/echo_{n}.json" for n in "ab"] + [f"out/where_{k}.txt" for k in range(3)]
    for executor, extra in (("local", scripts), ("warm", ["--warm-preload", "email.mime.text"])):
        wd = _echo_project(tmp_path_factory.mktemp(executor))
        runs[executor] = wd, snakemake(wd, "--executor", executor, "--cores", "2", *extra, timeout=300)
    return runs


@pytest.mark.workflow
def test_a_script_sees_the_same_snakemake_object_under_both_executors(echo_runs):
    """Input, output, params, wildcards, threads, resources, log, config, rule, the script's file, directory
    and working directory: as the rule declares them, and the same under ``--executor warm`` as under
    Snakemake's own executor."""
    seen = {
        ex: {n: json.loads((wd / "out" / f"echo_{n}.json").read_text()) for n in "ab"}
        for ex, (wd, _) in echo_runs.items()
    }
    for ex, (wd, _) in echo_runs.items():
        wd = Path(os.path.realpath(wd))
        a = seen[ex]["a"]
        assert a["input"] == {
            "all": ["in/h.csv", "in/t0.parquet", "in/t1.parquet"],
            "named": {"human": "in/h.csv", "trials": ["in/t0.parquet", "in/t1.parquet"]},
        }
        assert (a["output"]["named"], a["log"]["named"]) == ({"table": "out/echo_a.json"}, {"main": "logs/echo_a.log"})
        assert a["params"]["named"] == {"analysis": {"fmin": 0.5, "bands": [1, 2]}, "label": "set-a"}
        assert a["first_param"] == {"fmin": 0.5, "bands": [1, 2]} and a["absent"] is None
        assert a["wildcards"] == {"all": ["a"], "named": {"name": "a"}}
        assert a["resources"]["named"]["mem_mb"] == 100 and a["resources"]["named"]["_cores"] == 2
        assert (a["threads"], a["rule"], a["bench_iteration"]) == (2, "echo", None)
        assert a["config"] == {"study": {"name": "tiny", "trials": 3}}
        assert a["type"] == "snakemake.iocontainers.Snakemake" and a["types"] == ["str"]
        assert (a["file"], a["name"], a["cwd"]) == (str(wd / "scripts" / "echo.py"), "__main__", str(wd))
        assert os.path.realpath(a["scriptdir"]) == str(wd / "scripts")
        assert seen[ex]["b"]["params"]["named"]["label"] == "set-b"
    for n in "ab":
        local, warm = (_relative(seen[ex][n], echo_runs[ex][0]) for ex in ("local", "warm"))
        assert warm == local


def _relative(seen: dict, wd: Path) -> dict:
    """What a job saw, without how it ran, with its paths relative to its working directory."""
    out = {k: v for k, v in seen.items() if k not in HOW_IT_RAN}
    for k in ("file", "cwd", "scriptdir"):
        out[k] = os.path.relpath(os.path.realpath(out[k]), os.path.realpath(wd))
    return out


@pytest.mark.workflow
def test_warm_script_jobs_run_in_preloaded_workers_and_the_others_as_snakemake_runs_them(echo_runs):
    """Under ``--executor warm``: the script jobs run in at most ``--cores`` workers forked from the
    forkserver, with every module the rules' scripts import at their top level (and ``--warm-preload``'s)
    already loaded and one BLAS thread, ``sys.argv`` the script; a job with a benchmark or a shadow
    directory, a shell and a run job go to Snakemake's local executor; the workers end with Snakemake.
    Under ``--executor local`` every script job is a new interpreter that has loaded neither module."""
    wd, _ = echo_runs["warm"]
    echo = [json.loads((wd / "out" / f"echo_{n}.json").read_text()) for n in "ab"]
    where = [_ran(wd, f"where_{k}.txt") for k in range(3)]
    workers = {e["pid"] for e in echo} | {pid for pid, _ in where}
    assert len(workers) <= 2 and all(forked for _, forked in where)
    for e in echo:
        assert "multiprocessing.forkserver" in e["parent"] and e["preloaded"] == ["xml.dom.minidom", "email.mime.text"]
        assert e["env"] == ENV and e["argv"] == [e["file"]]
    for name in ("benchmarked.txt", "shadowed.txt"):
        pid, forked = _ran(wd, name)
        assert not forked and pid not in workers
    assert int((wd / "out" / "run.txt").read_text().split()[0]) not in workers
    assert (wd / "bench" / "benchmarked.tsv").exists() and (wd / "out" / "shell.txt").read_text().strip().isdigit()
    assert all(_ends_within(pid, 5.0) for pid in workers)
    wd, _ = echo_runs["local"]
    echo = [json.loads((wd / "out" / f"echo_{n}.json").read_text()) for n in "ab"]
    where = [_ran(wd, f"where_{k}.txt") for k in range(3)]
    assert len({e["pid"] for e in echo} | {pid for pid, _ in where}) == 5 and not any(f for _, f in where)
    assert all(e["preloaded"] == [] for e in echo)


# the rule of the two Snakefiles below: one job per name, of script one.py
RULE_ONE = """
rule one:
    output:
        "out/{name}.txt",
    log:
        "logs/{name}.log",
    script:
        "scripts/one.py"
"""
FAILING_SNAKEFILE = """
NAMES = ["ok1", "bad", "die", "ok2", "ok3"]


rule all:
    input:
        "out/summary.txt",


rule summary:
    input:
        expand("out/{name}.txt", name=NAMES),
    output:
        "out/summary.txt",
    shell:
        "cat {input} > {output}"
"""
ONE = """
import os, signal, time
name = snakemake.wildcards.name
if name == "bad":
    raise ValueError("broken on purpose\\nsecond line")
if name == "die":
    os.kill(os.getpid(), signal.SIGKILL)
time.sleep(0.2)
open(snakemake.output[0], "w").write(str(os.getpid()))
"""


def _rule_one_project(wd: Path, snakefile: str, script: str) -> None:
    (wd / "scripts").mkdir()
    (wd / "Snakefile").write_text(snakefile + "\n\n" + RULE_ONE)
    (wd / "scripts" / "one.py").write_text(script)


@pytest.mark.workflow
@pytest.mark.parametrize("keep_going", [True, False], ids=["keep-going", "stop"])
def test_a_failing_or_killed_script_job_fails_the_workflow(tmp_path, keep_going):
    """A script that raises and one whose worker is killed: each fails its own job, with the exception's
    first line (and traceback) or the signal; the workflow ends with a non-zero status and the rule that
    needs them does not run; with ``--keep-going`` every other job finishes."""
    _rule_one_project(tmp_path, FAILING_SNAKEFILE, ONE)
    args = ["--executor", "warm", "--cores", "2"] + (["--keep-going"] if keep_going else [])
    r = snakemake(tmp_path, *args, check=False, timeout=300)
    out = r.stdout + r.stderr
    assert r.returncode != 0 and not (tmp_path / "out" / "summary.txt").exists()
    assert not (tmp_path / "out" / "bad.txt").exists() and not (tmp_path / "out" / "die.txt").exists()
    if keep_going:
        assert all((tmp_path / "out" / f"{n}.txt").exists() for n in ("ok1", "ok2", "ok3"))
        assert out.count("Error in rule one:") == 2
        assert "message: ValueError: broken on purpose" in out and "\nsecond line" in out
        # the killed worker's job in one line that names it, the rule and its wildcards
        killed = r"message: rule one \(name=die\): its worker process \d+ ended \(signal 9\)\n"
        assert re.search(killed, out), out[-3000:]
    else:
        assert out.count("Error in rule one:") >= 1 and "Exiting because a job execution failed" in out


JOB_LOG_SNAKEFILE = """
rule all:
    input:
        expand("out/{name}.txt", name=["ok", "bad", "bug"]),
"""
JOB_LOG_SCRIPT = """
from dipbalance_workflow.script import job_log
from dipbalance.core.errors import ConfigError

name = snakemake.wildcards.name
with job_log(snakemake):
    if name == "bad":
        raise ConfigError("key 'x': value 3 is not allowed")
    if name == "bug":
        raise KeyError("boom")
    open(snakemake.output[0], "w").write("ok")
"""


@pytest.mark.workflow
@pytest.mark.parametrize("executor", ["warm", "local"])
def test_job_log_reports_as_the_scripts_expect_under_either_executor(tmp_path, executor):
    """An expected error: one line on the terminal naming the rule and its wildcards (no traceback), one in
    the log, the job failed with status 1; an unexpected one: its traceback in the log and in Snakemake's
    output; a success: the log ends with its CPU time."""
    _rule_one_project(tmp_path, JOB_LOG_SNAKEFILE, JOB_LOG_SCRIPT)
    r = snakemake(tmp_path, "--executor", executor, "--cores", "2", "--keep-going", check=False, timeout=300)
    out = r.stdout + r.stderr
    assert r.returncode != 0 and (tmp_path / "out" / "ok.txt").read_text() == "ok"
    assert [ln for ln in out.splitlines() if "value 3 is not allowed" in ln] == [
        "rule one (name=bad): key 'x': value 3 is not allowed"
    ]
    assert "ConfigError" not in out and "KeyError: 'boom'" in out and out.count("Error in rule one:") == 2
    if executor == "warm":  # the expected error exited with status 1, the unexpected one raised
        assert out.count("message: the script exited with status 1") == 1 and "message: KeyError: 'boom'" in out
    else:  # both scripts exited with status 1
        assert out.count("returned non-zero exit status 1") == 2
    logs = tmp_path / "logs"
    bad = (logs / "bad.log").read_text()
    assert bad.startswith("Traceback (most recent call last)") and bad.endswith(
        "\nerror: key 'x': value 3 is not allowed\n"
    )
    bug = (logs / "bug.log").read_text()
    assert bug.startswith("Traceback (most recent call last)") and bug.endswith("KeyError: 'boom'\n")
    assert re.fullmatch(r"cpu_s: \d+\.\d{4}\n", (logs / "ok.log").read_text())
