"""Tests of dipbalance.pipeline.runner: rule scripts run in processes forked from a warm
forkserver see the job as under Snakemake's ``script:``, fail loudly, and stay isolated."""

from __future__ import annotations

import ast
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from snakemake.iocontainers import InputFiles, Namedlist

from dipbalance.pipeline.runner import PRELOAD, SCRIPT_ENV, Named, RuleJob, RuleScriptError, run_script

ROOT = Path(__file__).resolve().parents[1]

ECHO = """
import ctypes, json, os, sys
import numpy, scipy.linalg

def blas_threads():
    \"\"\"{library: its pool size}, asked of every OpenBLAS numpy and scipy have loaded.\"\"\"
    out = {}
    for path in {line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line}:
        lib = ctypes.CDLL(path)
        for name in ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads"):
            if hasattr(lib, name):
                out[os.path.basename(path)] = getattr(lib, name)()
                break
    return out

s = snakemake
out = {
    "input": list(s.input), "human": s.input.human, "trials": s.input.trials,
    "absent": s.input.get("subjects"), "params": s.params.analysis, "first_param": s.params[0],
    "pset": s.wildcards.pset, "threads": s.threads, "log": s.log[0], "output": s.output.table,
    "pid": os.getpid(), "preloaded": [m for m in PRELOAD if m in sys.modules],
    "env": {k: os.environ.get(k) for k in SCRIPT_ENV},
    "types": sorted({type(v).__name__ for v in [*s.input, *s.input.trials, s.output.table]}),
    "argv": sys.argv,
    "blas_threads": blas_threads(),
}
open(s.output.table, "w").write(json.dumps(out))
""".replace("PRELOAD", repr(list(PRELOAD))).replace("SCRIPT_ENV", repr(list(SCRIPT_ENV)))


def _namedlist(cls, items, names):
    """A Snakemake Namedlist with ``names``: {name: index or (start, end)}."""
    nl = cls(toclone=list(items))
    for name, where in names.items():
        nl._set_name(name, *(where if isinstance(where, tuple) else (where,)))
    return nl


def _job(tmp_path, out="out.json", **kw):
    return RuleJob.of(
        kw.get("input", _namedlist(InputFiles, ["h.csv", "t0.parquet", "t1.parquet"], {"human": 0, "trials": (1, 3)})),
        _namedlist(Namedlist, [str(tmp_path / out)], {"table": 0}),
        _namedlist(Namedlist, [{"fmin": 0.5, "bands": [1, 2]}], {"analysis": 0}),
        _namedlist(Namedlist, ["table1/alpha=1e6"], {"pset": 0}),
        2,
        Namedlist(toclone=[str(tmp_path / "job.log")]),
    )


def _script(tmp_path, text, name="script.py"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_script_sees_the_job_as_snakemake_gives_it(tmp_path):
    run_script(_script(tmp_path, ECHO), _job(tmp_path))
    got = json.loads((tmp_path / "out.json").read_text())
    assert got["input"] == ["h.csv", "t0.parquet", "t1.parquet"]
    assert (got["human"], got["trials"], got["absent"]) == ("h.csv", ["t0.parquet", "t1.parquet"], None)
    assert got["params"] == got["first_param"] == {"fmin": 0.5, "bands": [1, 2]}
    assert (got["pset"], got["threads"], got["log"]) == ("table1/alpha=1e6", 2, str(tmp_path / "job.log"))
    assert got["types"] == ["str"]  # Snakemake's path objects arrive as plain strings
    assert got["argv"] == [str(tmp_path / "script.py")]  # as under script:, not Snakemake's arguments


def test_job_has_own_process_preloaded_library_and_one_blas_thread(tmp_path):
    run_script(_script(tmp_path, ECHO), _job(tmp_path))
    got = json.loads((tmp_path / "out.json").read_text())
    assert got["pid"] != os.getpid()
    assert got["preloaded"] == list(PRELOAD)
    assert got["env"] == SCRIPT_ENV
    # the pools themselves, numpy's and scipy's OpenBLAS (default: one thread per core)
    assert len(got["blas_threads"]) >= 1 and set(got["blas_threads"].values()) == {1}, got["blas_threads"]


def test_jobs_do_not_share_state(tmp_path):
    """A module global set by one job is not seen by the next: each is a fresh fork."""
    text = """
import dipbalance.io as io
open(snakemake.output[0], "w").write(str(getattr(io, "_left_by_a_job", None)))
io._left_by_a_job = 1
"""
    script = _script(tmp_path, text)
    for _ in range(2):
        run_script(script, _job(tmp_path))
        assert (tmp_path / "out.json").read_text() == "None"


def test_expected_failure_is_one_line_in_the_log_and_an_error(tmp_path):
    text = """
from dipbalance.core.errors import ConfigError
from dipbalance.io import rule_log
with rule_log(snakemake.log[0]):
    raise ConfigError("key 'x': value 3 is not allowed")
"""
    with pytest.raises(RuleScriptError, match=r"script\.py failed with exit status 1; see .*job\.log"):
        run_script(_script(tmp_path, text), _job(tmp_path))
    assert (tmp_path / "job.log").read_text() == "error: key 'x': value 3 is not allowed\n"


def test_unexpected_exception_has_its_traceback_in_the_log(tmp_path):
    text = """
from dipbalance.io import rule_log
with rule_log(snakemake.log[0]):
    raise KeyError("boom")
"""
    with pytest.raises(RuleScriptError, match="exit status 1"):
        run_script(_script(tmp_path, text), _job(tmp_path))
    log = (tmp_path / "job.log").read_text()
    assert log.startswith("Traceback (most recent call last)") and log.endswith("KeyError: 'boom'\n")


def test_unexpected_exception_and_signal_fail_the_job(tmp_path):
    with pytest.raises(RuleScriptError, match="exit status 1"):
        run_script(_script(tmp_path, "raise KeyError('boom')\n"), _job(tmp_path))
    with pytest.raises(RuleScriptError, match="exit status -9"):
        run_script(_script(tmp_path, "import os, signal\nos.kill(os.getpid(), signal.SIGKILL)\n"), _job(tmp_path))


def test_concurrent_jobs_each_get_their_own_status(tmp_path):
    """Jobs started and finished on many threads at once (as Snakemake's job threads do): every
    failing job fails with its own status, every other succeeds and wrote its output. Without the
    lock around start and join, about 1 in 70 of these jobs read another's status or 255."""
    ok = _script(tmp_path, "open(snakemake.output[0], 'w').write('ok')\n", "ok.py")
    bad = _script(tmp_path, "raise SystemExit(3)\n", "bad.py")
    results = {}

    def one(t):
        for k in range(t * 20, t * 20 + 20):
            try:
                run_script(bad if k % 2 else ok, _job(tmp_path, out=f"out{k}.txt"))
                results[k] = "ok"
            except RuleScriptError as e:
                results[k] = str(e)

    threads = [threading.Thread(target=one, args=(t,)) for t in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wrong = {
        k: r
        for k, r in results.items()
        if (k % 2 and "exit status 3" not in r)
        or (not k % 2 and (r != "ok" or not (tmp_path / f"out{k}.txt").exists()))
    }
    assert len(results) == 320 and not wrong, wrong


def test_a_lost_server_stops_its_scripts_and_the_next_job_gets_a_new_one(tmp_path):
    """The forkserver killed while a script runs: the job fails saying so, the script is stopped
    (it must not write its output after its job has failed), and the next job runs."""
    text = """
import os, time
open(snakemake.output[0] + ".started", "w").write(f"{os.getpid()} {os.getppid()}")
while not os.path.exists(snakemake.output[0] + ".go"):
    time.sleep(0.01)
open(snakemake.output[0], "w").write("written after its job failed")
"""
    script, out = _script(tmp_path, text), tmp_path / "out.json"
    errors = []

    def job():
        try:
            run_script(script, _job(tmp_path))
        except RuleScriptError as e:
            errors.append(str(e))

    t = threading.Thread(target=job)
    t.start()
    started = Path(f"{out}.started")
    for _ in range(3000):
        if started.exists() and started.read_text():
            break
        time.sleep(0.01)
    pid, server = map(int, started.read_text().split())
    os.kill(server, signal.SIGKILL)
    t.join(30)
    assert not t.is_alive() and len(errors) == 1 and "ended while the script ran" in errors[0], errors
    Path(f"{out}.go").write_text("")
    time.sleep(0.3)
    assert not out.exists()
    state = Path(f"/proc/{pid}/stat")
    assert not state.exists() or state.read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    run_script(_script(tmp_path, ECHO, "echo.py"), _job(tmp_path))
    assert json.loads(out.read_text())["pid"] != pid


def test_scripts_run_where_the_system_has_no_pidfds(tmp_path, monkeypatch):
    """macOS has no ``os.pidfd_open``: jobs run as before, only a lost server's are not stopped."""
    monkeypatch.delattr(os, "pidfd_open")
    run_script(_script(tmp_path, ECHO), _job(tmp_path))
    assert json.loads((tmp_path / "out.json").read_text())["threads"] == 2
    with pytest.raises(RuleScriptError, match="exit status 3"):
        run_script(_script(tmp_path, "raise SystemExit(3)\n", "bad.py"), _job(tmp_path))


def test_a_module_that_fails_to_preload_fails_only_the_scripts_that_import_it(tmp_path):
    """In a fresh interpreter whose every Python (the forkserver's too) finds a preloaded module
    that raises at import: the server survives, names it on stderr, and only a script that imports
    the module fails, with the module's own error."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(
        """
import importlib.abc, importlib.util, sys
class Broken(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, name, path=None, target=None):
        return importlib.util.spec_from_loader(name, self) if name == "dipbalance.pipeline.report" else None
    def create_module(self, spec):
        return None
    def exec_module(self, module):
        raise ValueError("a bug in the module")
sys.meta_path.insert(0, Broken())
"""
    )
    code = f"""
from pathlib import Path
from dipbalance.pipeline.runner import RuleJob, RuleScriptError, Named, run_script
d = Path({str(tmp_path)!r})
(d / "light.py").write_text("import dipbalance.io; open(snakemake.output[0], 'w').write('ok')")
(d / "needs.py").write_text("import dipbalance.pipeline.report")
run_script(d / "light.py", RuleJob(output=Named([str(d / "light.txt")])))
assert (d / "light.txt").read_text() == "ok"
try:
    run_script(d / "needs.py", RuleJob())
except RuleScriptError as e:
    print("failed:", e)
"""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "failed: rule script needs.py failed with exit status 1" in r.stdout
    assert "could not preload dipbalance.pipeline.report (ValueError: a bug in the module)" in r.stderr
    assert r.stderr.count("ValueError: a bug in the module") == 2  # the notice, and the script's own error


def test_preload_covers_every_module_the_rule_scripts_import():
    imported = set()
    for path in (ROOT / "workflow" / "scripts").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                imported.add(node.module)
            elif isinstance(node, ast.Import):
                imported.update(a.name for a in node.names)
    assert imported and imported <= set(PRELOAD)


def test_named_copies_a_namedlist():
    nl = _namedlist(InputFiles, ["h.csv", "t0", "t1"], {"human": 0, "trials": (1, 3)})
    n = Named.of(nl)
    assert list(n) == ["h.csv", "t0", "t1"] and n.human == "h.csv" and n.trials == ["t0", "t1"]
    assert n.get("trials") == ["t0", "t1"] and n.get("absent", 5) == 5


# ---------------------------------------------------------------- the worker pool of the trial path
def _pid_and(x):
    return os.getpid(), x * 2


def _raise_simulation_error(msg):
    from dipbalance.core.errors import SimulationError

    raise SimulationError(msg)


def _die(_):
    os.kill(os.getpid(), signal.SIGKILL)


def test_pool_runs_calls_in_long_lived_workers():
    """A call runs in another process and returns its value; the same worker serves later calls
    (no process per job), and keyword arguments and Snakemake's path objects arrive as plain values."""
    from snakemake.io import _IOFile

    from dipbalance.pipeline.runner import in_pool

    pids = set()
    for k in range(20):
        pid, v = in_pool(_pid_and, k)
        assert v == 2 * k and pid != os.getpid()
        pids.add(pid)
    assert len(pids) <= max(1, os.cpu_count() or 1)  # at most the pool's workers, however many calls
    assert in_pool(str.upper, _IOFile("results/a.json", None)) == "RESULTS/A.JSON"


def test_pool_raises_the_jobs_own_error():
    from dipbalance.core.errors import SimulationError
    from dipbalance.pipeline.runner import in_pool

    with pytest.raises(SimulationError, match="diverged at 3 s"):
        in_pool(_raise_simulation_error, "diverged at 3 s")


def test_a_killed_worker_fails_its_job_and_the_next_job_gets_a_new_pool():
    from dipbalance.pipeline.runner import in_pool

    with pytest.raises(RuleScriptError, match="_die: a worker process of the pool ended"):
        in_pool(_die, 0)
    assert in_pool(_pid_and, 4)[1] == 8


def test_without_forkserver_a_script_runs_in_a_new_interpreter(tmp_path, monkeypatch):
    """DIPBALANCE_WITHOUT=forkserver (make bench's side-by-side run): the script sees the same job, with
    SCRIPT_ENV, in an interpreter that has imported none of PRELOAD beforehand."""
    monkeypatch.setenv("DIPBALANCE_WITHOUT", "forkserver")
    run_script(_script(tmp_path, ECHO), _job(tmp_path))
    out = json.loads((tmp_path / "out.json").read_text())
    assert out["pset"] == "table1/alpha=1e6" and out["trials"] == ["t0.parquet", "t1.parquet"]
    assert all(v == "1" for v in out["env"].values())
    assert "dipbalance.pipeline.analysis" not in out["preloaded"]
    with pytest.raises(RuleScriptError, match="bad.py failed with exit status 3"):
        run_script(_script(tmp_path, "raise SystemExit(3)\n", "bad.py"), _job(tmp_path))


def test_without_forkserver_pool_workers_are_spawned_with_one_blas_thread():
    """DIPBALANCE_WITHOUT=forkserver: the pool's workers, new interpreters, have SCRIPT_ENV as a forked
    worker has (a fair side-by-side), though the parent process has none of it."""
    code = (
        "import os\n"
        "from dipbalance.pipeline.runner import in_pool\n"
        "print(os.getenv('OPENBLAS_NUM_THREADS'), in_pool(os.getenv, 'OPENBLAS_NUM_THREADS'))\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in SCRIPT_ENV}
    env["DIPBALANCE_WITHOUT"] = "forkserver"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["None", "1"]


def test_pool_workers_end_with_the_process_that_started_them(tmp_path):
    """SIGKILL of Snakemake (the OOM killer, a node failure) must not leave workers that go on writing
    outputs nobody records: each worker ends with the process that started it."""
    prog = tmp_path / "parent.py"
    prog.write_text(
        "import os, sys, time\n"
        "from dipbalance.pipeline.runner import in_pool\n"
        "if __name__ == '__main__':\n"
        "    print(in_pool(os.getpid), flush=True)\n"
        "    time.sleep(60)\n"
    )
    parent = subprocess.Popen([sys.executable, str(prog)], stdout=subprocess.PIPE, text=True)
    worker = int(parent.stdout.readline())
    fd = os.pidfd_open(worker)
    try:
        parent.kill()
        parent.wait()
        import select

        assert select.select([fd], [], [], 10.0)[0], "the worker outlived its parent by 10 s"
    finally:
        os.close(fd)
