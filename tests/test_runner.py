"""Tests of dipbalance.pipeline.runner: rule scripts run in processes forked from a warm
forkserver see the job as under Snakemake's ``script:``, fail loudly, and stay isolated."""

from __future__ import annotations

import ast
import json
import os
import threading
from pathlib import Path

import pytest
from snakemake.iocontainers import InputFiles, Namedlist

from dipbalance.pipeline.runner import PRELOAD, SCRIPT_ENV, Named, RuleJob, RuleScriptError, run_script

ROOT = Path(__file__).resolve().parents[1]

ECHO = """
import json, os, sys
s = snakemake
out = {
    "input": list(s.input), "human": s.input.human, "trials": s.input.trials,
    "absent": s.input.get("subjects"), "params": s.params.analysis, "first_param": s.params[0],
    "pset": s.wildcards.pset, "threads": s.threads, "log": s.log[0], "output": s.output.table,
    "pid": os.getpid(), "preloaded": [m for m in PRELOAD if m in sys.modules],
    "env": {k: os.environ.get(k) for k in SCRIPT_ENV},
    "types": sorted({type(v).__name__ for v in [*s.input, *s.input.trials, s.output.table]}),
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


def test_job_has_own_process_preloaded_library_and_one_blas_thread(tmp_path):
    run_script(_script(tmp_path, ECHO), _job(tmp_path))
    got = json.loads((tmp_path / "out.json").read_text())
    assert got["pid"] != os.getpid()
    assert got["preloaded"] == list(PRELOAD)
    assert got["env"] == SCRIPT_ENV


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


def test_unexpected_exception_and_signal_fail_the_job(tmp_path):
    with pytest.raises(RuleScriptError, match="exit status 1"):
        run_script(_script(tmp_path, "raise KeyError('boom')\n"), _job(tmp_path))
    with pytest.raises(RuleScriptError, match="exit status -9"):
        run_script(_script(tmp_path, "import os, signal\nos.kill(os.getpid(), signal.SIGKILL)\n"), _job(tmp_path))


def test_concurrent_jobs_each_get_their_own_status(tmp_path):
    """Jobs started and finished on many threads at once (as Snakemake's job threads do): every
    failing job fails, every other succeeds and wrote its output."""
    ok = _script(tmp_path, "import time; time.sleep(0.05); open(snakemake.output[0], 'w').write('ok')\n", "ok.py")
    bad = _script(tmp_path, "import time; time.sleep(0.05); raise SystemExit(3)\n", "bad.py")
    results = {}

    def one(k):
        try:
            run_script(bad if k % 2 else ok, _job(tmp_path, out=f"out{k}.txt"))
            results[k] = "ok"
        except RuleScriptError as e:
            results[k] = str(e)

    threads = [threading.Thread(target=one, args=(k,)) for k in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(16):
        if k % 2:
            assert "exit status 3" in results[k]
        else:
            assert results[k] == "ok" and (tmp_path / f"out{k}.txt").read_text() == "ok"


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
