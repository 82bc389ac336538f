"""What a person sees while a study runs and when a job fails: the progress logger plugin
(``snakemake_logger_plugin_progress``, the profiles' default), the failed job's line (``job_log``, its log) and
the closing summary of ``make reproduce`` (``python -m dipbalance_workflow outputs``).

The expectations: for the time left, schedules whose remaining time is known exactly; for the console, what a
terminal and a pipe receive from real Snakemake runs (a pseudo-terminal, ``pty``, for the one-line form) of a small
project under the repository's own profile and of the tiny study; for the summary, the files a finished run of
the tiny study left on disk."""

from __future__ import annotations

import contextlib
import copy
import fcntl
import os
import pty
import re
import select
import shutil
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest
from dipbalance_workflow.outputs import study_outputs, summary
from dipbalance_workflow.reruns import load_rules
from dipbalance_workflow.script import logged_error
from snakemake.exceptions import LockException, format_exception_to_string
from snakemake_logger_plugin_progress import exception_message, lock_message
from snakemake_logger_plugin_progress._run import Job, Run
from workflow_helpers import ROOT, copy_project, env, load_tiny, snakemake, write_config

from dipbalance.core.errors import ConfigError
from dipbalance.pipeline.config import check_config

SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
# a progress line, as the plugin writes it on a terminal and in a pipe
PROGRESS = re.compile(
    r"^(\d+) of (\d+) steps \((\d+(?:\.\d+)?)%\) done( · running [\w ×,]+)?( · \d+ failed)?"
    r" · \d+:\d\d:\d\d elapsed( · (estimating the time left|about \d+ (s|min|h \d\d min) left))?$"
)


# ---------------------------------------------------------------- the time left, against schedules with a known answer
def _job(rule: str, t: float) -> Job:
    return Job(rule, {}, [], t)


def test_equal_jobs_on_p_cores_give_the_exact_time_left():
    """N jobs of d seconds on p cores, k rounds done at t = k d: (N - k p) d / p seconds are left."""
    n, d, p = 24, 3.0, 4
    run = Run(start=0.0)
    run.plan({"step": n, "total": n}, 0.0)
    assert run.left(0.0) is None  # nothing finished: no rate yet
    jobid = 0
    for k in range(3):
        for _ in range(p):
            run.started(jobid, _job("step", k * d))
            run.ended(jobid, (k + 1) * d)
            jobid += 1
        assert run.left((k + 1) * d) == pytest.approx((n - (k + 1) * p) * d / p, rel=1e-12)


def test_each_rule_costs_its_own_jobs_mean_time_less_what_running_jobs_spent():
    """One core: rule a (3 jobs of 1 s), then rule b (2 jobs of 5 s). After a and the first b job (t = 8 s) one
    b job of 5 s is left; 2 s into it, 3 s."""
    run = Run(start=0.0)
    run.plan({"a": 3, "b": 2, "total": 5}, 0.0)
    t = 0.0
    for jobid, (rule, d) in enumerate([("a", 1.0)] * 3 + [("b", 5.0)]):
        run.started(jobid, _job(rule, t))
        t += d
        run.ended(jobid, t)
    assert t == 8.0 and run.left(8.0) == pytest.approx(5.0, rel=1e-12)
    run.started(9, _job("b", 8.0))
    assert run.left(10.0) == pytest.approx(3.0, rel=1e-12)


def test_a_plain_line_is_due_every_five_percent_and_when_a_rule_starts():
    """1000 jobs of one rule, one at a time, then a second rule's job: a plain line when the first job starts,
    at every 50th job done (20 in all) and when the second rule starts."""
    run = Run(start=0.0)
    run.plan({"a": 999, "b": 1, "total": 1000}, 0.0)
    due = []
    for k in range(999):
        run.started(k, _job("a", k))
        due.append(("start", k) if run.milestone() else None)
        run.ended(k, k + 1.0)
        run.done = k + 1
        due.append(("done", k + 1) if run.milestone() else None)
    run.started(999, _job("b", 999.0))
    due.append(("start b", 999) if run.milestone() else None)
    assert [x for x in due if x] == [("start", 0)] + [("done", j) for j in range(50, 999, 50)] + [("start b", 999)]


def test_no_time_left_while_most_jobs_to_do_are_of_rules_with_no_finished_job():
    """A 2-s fit done and 4 trials to do, none finished: no estimate (their cost is unknown); once one has, 3 to
    do at its 1 s, less the 0.5 s each running one has spent, at the wall time per job second so far (3.5 s over
    3 s done + 1 s running): 2 s x 0.875 = 1.75 s."""
    run = Run(start=0.0)
    run.plan({"fit": 1, "simulate": 4, "total": 5}, 0.0)
    run.started(0, _job("fit", 0.0))
    run.ended(0, 2.0)
    run.done = 1
    run.started(1, _job("simulate", 2.0))
    assert run.left(2.5) is None
    assert run.line(2.5).endswith(" · 0:00:02 elapsed · estimating the time left")
    run.ended(1, 3.0)
    run.done = 2
    for j in (2, 3):
        run.started(j, _job("simulate", 3.0))
    assert run.left(3.5) == pytest.approx(1.75, rel=1e-12)
    line = run.line(3.5)
    assert line == "2 of 5 steps (40%) done · running simulate ×2 · 0:00:03 elapsed · about 2 s left", line
    assert PROGRESS.match(line)


# ---------------------------------------------------------------- messages
def test_an_exception_as_snakemake_formats_it_is_its_message_alone(tmp_path):
    """Snakemake's text of an exception raised in a Snakefile (class, file and line, message, traceback): the
    plugin keeps the message only."""
    smk = tmp_path / "common.smk"
    source = (
        "from dipbalance.core.errors import ConfigError\n\ndef check():\n    raise ConfigError('config key a: no')\n"
    )
    source += "check()\n"
    try:
        exec(compile(source, str(smk), "exec"), {})
    except ConfigError as e:
        text = format_exception_to_string(e, {str(smk): {i: i for i in range(1, 6)}})
    assert text.startswith(f'ConfigError in file "{smk}", line 4:\nconfig key a: no\n  File "'), text
    assert exception_message(text) == "config key a: no"
    assert exception_message("Nothing like an exception") == "Nothing like an exception"


def test_snakemakes_lock_error_is_one_line_naming_the_directory(tmp_path, monkeypatch):
    """Snakemake's own text of its LockException (four lines, the working directory in them) becomes one line
    with the directory and --unlock."""
    monkeypatch.chdir(tmp_path)
    try:
        raise LockException()
    except LockException as e:
        text = format_exception_to_string(e)
    assert text.count("\n") >= 3 and f"\n{tmp_path}\n" in text
    line = lock_message(text)
    assert "\n" not in line and f"locked: {tmp_path} is locked by another Snakemake run" in line
    assert line.startswith("Error: Directory cannot be locked") and "--unlock" in line


def test_logged_error_is_the_last_line_of_a_failed_jobs_log_only(tmp_path):
    logs = {
        "expected": "Traceback (most recent call last):\n  File ...\nConfigError: bad\nerror: key 'x': bad\n",
        "bug": "Traceback (most recent call last):\n  File ...\nKeyError: 'boom'\n",
        "ok": "error: a message of the job on its stderr\ncpu_s: 0.0100\n",
    }
    for name, text in logs.items():
        (tmp_path / f"{name}.log").write_text(text)
    assert logged_error([tmp_path / "expected.log"]) == "key 'x': bad"
    assert logged_error([tmp_path / "absent.log", tmp_path / "expected.log"]) == "key 'x': bad"
    for name in ("bug", "ok", "absent"):
        assert logged_error([tmp_path / f"{name}.log"]) is None


# ---------------------------------------------------------------- real runs of a small project under the profile
STEPS = 60  # jobs of rule step in the small project
SMALL_SNAKEFILE = """
rule all:
    input:
        "out/gathered.txt",


rule gather:
    input:
        expand("out/step_{k}.txt", k=range(STEPS)),
    output:
        "out/gathered.txt",
    log:
        "logs/gather.log",
    script:
        "scripts/job.py"


rule step:
    output:
        "out/step_{k}.txt",
    log:
        "logs/step_{k}.log",
    script:
        "scripts/job.py"
"""
JOB = """
import time
from dipbalance_workflow.script import job_log
from dipbalance.core.errors import ArtifactError

k = snakemake.wildcards.get("k")
with job_log(snakemake):
    time.sleep(0.05)
    if k == "{bad}":
        raise ArtifactError("cannot read artifact in/x.parquet: truncated; delete it and rerun")
    if k == "{bug}":
        raise KeyError("boom")
    open(snakemake.output[0], "w").write("ok")
"""


def _small_project(wd: Path, bad: str = "-", bug: str = "-", steps: int = STEPS) -> Path:
    """A project of ``steps`` short script jobs and one that gathers them, run under the repository's own default
    profile (its executor and logger); job ``bad`` fails on bad input, job ``bug`` with a bug."""
    (wd / "scripts").mkdir(parents=True)
    (wd / "Snakefile").write_text(f"STEPS = {steps}\n" + SMALL_SNAKEFILE)
    (wd / "scripts" / "job.py").write_text(JOB.replace("{bad}", bad).replace("{bug}", bug))
    shutil.copytree(ROOT / "profiles" / "default", wd / "profiles" / "default")
    return wd


def _under_a_terminal(wd: Path, *args: str, columns: int = 120, timeout: float = 300) -> str:
    """Snakemake's output in ``wd`` with stdout and stderr a pseudo-terminal of ``columns`` columns."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, columns, 0, 0))
    cmd = [sys.executable, "-m", "snakemake", *args]
    p = subprocess.Popen(cmd, cwd=wd, env=env(), stdin=slave, stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    out, deadline = b"", time.monotonic() + timeout
    while time.monotonic() < deadline:
        if select.select([master], [], [], 1.0)[0]:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the terminal closed: every process that had it has ended
                break
            if not chunk:
                break
            out += chunk
    os.close(master)
    assert p.wait(timeout=60) is not None
    return out.decode()


def _progress_lines(text: str) -> list[re.Match]:
    return [m for m in map(PROGRESS.match, text.splitlines()) if m]


@pytest.mark.workflow
def test_without_a_terminal_the_progress_is_a_few_plain_lines(tmp_path):
    """stderr a pipe: one plain line at the start, one per 5 % of the jobs and one per rule that starts, in
    order, the last at 100 %; then the closing line; none of Snakemake's per-job text, no terminal control."""
    wd = _small_project(tmp_path)
    r = snakemake(wd, "--cores", "2")
    out = r.stdout + r.stderr
    lines = _progress_lines(r.stderr)
    done = [int(m[1]) for m in lines]
    assert {int(m[2]) for m in lines} == {STEPS + 2}
    assert done == sorted(done) and done[0] == 0 and done[-1] == STEPS + 2, done
    assert len(lines) <= 1 + 100 // 5 + 3, len(lines)  # the start, 5 % steps, the three rules' starts
    assert any("left" in m[0] and "estimating" not in m[0] for m in lines)
    assert re.search(
        rf"^finished {STEPS + 2} of {STEPS + 2} steps in \d+:\d\d:\d\d; Snakemake's full log: "
        r"\.snakemake/log/\S+\.snakemake\.log$",
        r.stderr,
        flags=re.M,
    ), r.stderr[-2000:]
    for routine in ("Select jobs to execute", "localrule", "Finished jobid", "\r", "\x1b["):
        assert routine not in out, routine
    assert len(r.stderr.splitlines()) < STEPS, r.stderr  # fewer lines than jobs (the default: a dozen per job)


@pytest.mark.workflow
def test_quiet_progress_leaves_out_the_progress_and_claims_no_count(tmp_path):
    """Under ``--quiet progress`` Snakemake sends the logger neither progress nor job-finished events: a
    successful run closes with its time alone (not "stopped after 0 of N"), a failed one still names its job."""
    r = snakemake(_small_project(tmp_path / "ok"), "--cores", "2", "--quiet", "progress")
    assert not _progress_lines(r.stderr), r.stderr[-2000:]
    assert re.search(r"^ended after \d+:\d\d:\d\d; Snakemake's full log: ", r.stderr, flags=re.M), r.stderr[-2000:]
    assert "stopped" not in r.stderr and "steps" not in r.stderr, r.stderr[-2000:]
    r = snakemake(_small_project(tmp_path / "bad", bad="3"), "--cores", "2", "--quiet", "progress", check=False)
    assert r.returncode != 0
    assert "rule step (k=3): cannot read artifact in/x.parquet" in r.stderr, r.stderr[-2000:]
    assert re.search(r"^stopped after \d+ of \d+ steps in ", r.stderr, flags=re.M), r.stderr[-2000:]


@pytest.mark.workflow
def test_on_a_terminal_the_progress_is_one_line_redrawn_in_place(tmp_path):
    """Under a pseudo-terminal of 120 columns: every progress update is drawn over the last on one line
    (carriage return, erase to its end), never wider than the terminal, with the rules running and the time
    left; then the closing line below it."""
    wd = _small_project(tmp_path)
    out = _under_a_terminal(wd, "--cores", "2", columns=120)
    drawn = [row for row in out.split("\r\n") if "steps (" in row]
    assert len(drawn) == 1, drawn[:3]  # one physical line holds every update, and at last the closing line
    *updates, closing = [u for u in drawn[0].split("\r\x1b[K") if u]
    assert len(updates) >= STEPS, len(updates)
    assert all(PROGRESS.match(u) and len(u) < 120 for u in updates), [u for u in updates if not PROGRESS.match(u)][:3]
    done = [int(PROGRESS.match(u)[1]) for u in updates]
    assert done == sorted(done) and done[-1] == STEPS + 2
    assert any("running step ×2" in u for u in updates) and any(re.search(r"about \d+ s left", u) for u in updates)
    assert re.match(rf"finished {STEPS + 2} of {STEPS + 2} steps in ", closing), closing


@pytest.mark.workflow
@pytest.mark.parametrize("executor", ["warm", "local"])
def test_a_bad_input_job_is_one_line_and_a_bugs_traceback_is_shown(tmp_path, executor):
    """With --keep-going: the job that failed on bad input is one line, ``rule step (k=3): <message>``, its
    traceback in its log only; the bug's traceback is on the console, with its job's line; the closing lines name
    both jobs and their logs. No "Error in rule" block, under either executor."""
    wd = _small_project(tmp_path, bad="3", bug="7", steps=12)
    r = snakemake(wd, "--cores", "2", "--keep-going", "--executor", executor, check=False)
    out = r.stdout + r.stderr
    message = "cannot read artifact in/x.parquet: truncated; delete it and rerun"
    assert r.returncode != 0
    assert [ln for ln in out.splitlines() if "cannot read artifact" in ln] == [f"rule step (k=3): {message}"]
    log = (wd / "logs/step_3.log").read_text()
    assert log.startswith("Traceback (most recent call last)") and "ArtifactError" in log
    assert log.endswith(f"error: {message}\n")
    assert out.count("Traceback (most recent call last)") == 1 and "KeyError: 'boom'" in out  # the bug's only
    assert re.search(r"^rule step \(k=7\): .*\(log: logs/step_7\.log\)$", out, flags=re.M), out[-3000:]
    failed = _only_line(out, "failed: 2 jobs: ")
    assert "rule step (k=3) (log: logs/step_3.log)" in failed and "rule step (k=7) (log: logs/step_7.log)" in failed
    assert re.search(r"^stopped after 10 of 14 steps in ", out, flags=re.M), out[-2000:]
    assert "Error in rule" not in out and "WorkflowError" not in out


# ---------------------------------------------------------------- the real workflow: bad input, a bug, a config error
def _tiny(trials: int = 2) -> dict:
    cfg = load_tiny()
    cfg["simulation"]["trials"] = trials
    return cfg


def _first_set(cfg: dict) -> str:
    return check_config(copy.deepcopy(cfg), SCHEMA, ROOT).psets[0].id


def _only_line(out: str, needle: str) -> str:
    lines = [ln for ln in out.splitlines() if needle in ln]
    assert len(lines) == 1, lines or out[-3000:]
    return lines[0]


@pytest.mark.workflow
def test_a_diverging_trial_with_on_failure_error_is_one_line_its_traceback_in_its_log(tmp_path):
    """simulation.on_failure: error and a set that falls over: its trial job's SimulationError is one line
    naming the rule and its wildcards, word for word the log's last line; the traceback is in the log only."""
    cfg = _tiny()
    cfg["simulation"]["on_failure"] = "error"
    cfg["sweeps"]["broken"] = {"body_model": "table1", "points": [{"alpha": 1.0e6, "beta": 0.3, "sigma_r": 1000.0}]}
    broken = "table1/alpha=1e+06_beta=0.3_sigma_r=1000"
    wd = copy_project(tmp_path / "wf")
    target = f"results/sim/{broken}/trial_00.parquet"
    r = snakemake(wd, "--configfile", str(write_config(wd, cfg)), "--cores", "2", target, check=False)
    out = r.stdout + r.stderr
    log = (wd / f"logs/simulate/{broken}/trial_00.log").read_text()
    message = logged_error([wd / f"logs/simulate/{broken}/trial_00.log"])
    assert r.returncode != 0 and message and "angle bound" in message
    assert _only_line(out, "angle bound") == f"rule simulate (pset={broken}, trial=00): {message}"
    assert log.startswith("Traceback (most recent call last)") and "SimulationError" in log
    assert "Traceback" not in out and "Error in rule" not in out


@pytest.mark.workflow
def test_a_corrupted_artifact_is_one_line_and_a_bug_shows_its_traceback(tmp_path):
    """A truncated gains file read by a trial job: ``rule simulate (...): cannot read artifact ...; delete it and
    rerun``, nothing else of it on the console. The same job with a bug in the library (a snapshot of it edited to
    raise): the traceback on the console, down to the library's line, and the job's line with its log."""
    cfg = _tiny()
    pset = _first_set(cfg)
    wd = copy_project(tmp_path / "wf")
    cfgfile = write_config(wd, cfg)
    gains = wd / f"results/gains/{pset}.json"
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "1", f"results/gains/{pset}.json")
    good = gains.read_text()
    gains.write_text(good[:40])
    trial = f"results/sim/{pset}/trial_00.parquet"
    r = snakemake(wd, "--configfile", str(cfgfile), "--cores", "1", trial, check=False)
    out = r.stdout + r.stderr
    line = _only_line(out, "cannot read artifact")
    assert r.returncode != 0 and line.startswith(f"rule simulate (pset={pset}, trial=00): cannot read artifact ")
    assert "delete it and rerun" in line and f"results/gains/{pset}.json" in line
    assert "Traceback" not in out and "Error in rule" not in out
    gains.write_text(good)
    lib = wd / ".lib/dipbalance/pipeline/trials.py"
    lib.write_text(lib.read_text() + "\n\ndef simulate_to_file(*args):\n    raise RuntimeError('a bug on purpose')\n")
    r = snakemake(wd, "--configfile", str(cfgfile), "--cores", "1", trial, check=False)
    out = r.stdout + r.stderr
    assert r.returncode != 0 and "Traceback (most recent call last)" in out
    assert f'File "{lib.resolve()}"' in out and "RuntimeError: a bug on purpose" in out
    assert re.search(
        rf"^rule simulate \(pset={re.escape(pset)}, trial=00\): RuntimeError: a bug on purpose \(log: ", out, flags=re.M
    ), out[-3000:]


def _config_error_lines(wd: Path, cfg: dict) -> tuple[list[str], str]:
    """The console of a run of ``cfg`` that fails its config check (less Snakemake's note of the profile it
    read), and the check's own message."""
    with pytest.raises(ConfigError) as e, contextlib.chdir(wd):  # paths as the workflow gives them
        check_config(copy.deepcopy(cfg), SCHEMA, ".")
    r = snakemake(wd, "--configfile", str(write_config(wd, cfg)), "--cores", "1", check=False)
    assert r.returncode != 0
    lines = [ln for ln in (r.stdout + r.stderr).splitlines() if not ln.startswith("Using workflow specific profile")]
    return lines, str(e.value)


@pytest.mark.workflow
def test_a_config_error_is_its_one_line_without_wrapper_or_traceback(tmp_path):
    """A bad config value, and a recording whose column the config names but the file does not have: the console
    shows the check's message and nothing else; the recording is named as the bad file, not as a config key."""
    wd = copy_project(tmp_path / "wf")
    cfg = _tiny()
    cfg["simulation"]["trials"] = 1
    lines, message = _config_error_lines(wd, cfg)
    assert lines == [message] and message.startswith("config key simulation.trials: value 1 is not allowed")
    cfg = _tiny()
    cfg["recordings"]["groups"]["paretic"]["columns"]["paretic"]["cop"] = "paretic COP (m)"
    lines, message = _config_error_lines(wd, cfg)
    assert lines == [message], lines
    assert re.match(r"recording \S+\.parquet: no column \['paretic COP \(m\)'\]; columns found: \[", message), message
    assert not (wd / "results").exists()


# ---------------------------------------------------------------- the closing summary of make reproduce
def _named_files(text: str) -> set[str]:
    """The files (and directories, ending in ``/``) a summary names: ``dir/: a b (.png .pdf)``,
    ``dir/: a.csv b.csv``, ``dir/file.ext``, wrapped lines joined."""
    entries: list[str] = []
    for line in text.splitlines()[1:]:
        if line.startswith("Not made yet"):
            continue
        if "results/" in line:
            entries.append(line[line.index("results/") :])
        else:
            entries[-1] += " " + line.strip()
    out = set()
    for entry in entries:
        if ": " not in entry:
            out.add(entry)
            continue
        d, rest = entry.split(": ", 1)
        m = re.fullmatch(r"(.*) \(((?:\.\w+ ?)+)\)", rest)
        names, exts = (m[1].split(), m[2].split()) if m else (rest.split(), [""])
        out |= {d + n + x for n in names for x in exts}
    return out


@pytest.mark.workflow
def test_the_closing_summary_names_every_product_of_a_finished_study(tiny_study):
    """``python -m dipbalance_workflow outputs`` after the tiny study (with its HTML report): every file the run
    left in results/tables, results/figures and results/report, and the HTML report, is named (the post-stroke
    tables, figure and report section among them), each directory of the per-set jobs too, and nothing is
    missing; every category of the report is a group."""
    wd, _, cfgfile = tiny_study
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "dipbalance_workflow",
            "outputs",
            "--configfile",
            str(cfgfile),
            "--html",
            "results/report.html",
        ],
        cwd=wd,
        env=env(wd),
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    named = _named_files(r.stdout)
    on_disk = {str(p.relative_to(wd)) for d in ("tables", "figures", "report") for p in (wd / "results" / d).iterdir()}
    assert on_disk | {"results/report.html"} <= named, sorted(on_disk - named)
    for product in (
        "results/tables/poststroke_fits.csv",
        "results/tables/poststroke_comparisons.csv",
        "results/figures/fig_poststroke.png",
        "results/report/poststroke.md",
    ):
        assert product in named, product
    per_set = {f"results/{d.name}/" for d in (wd / "results").iterdir() if d.is_dir()} - {
        f"results/{d}/" for d in ("tables", "figures", "report", "closed_form", "appendix1", "delay")
    }
    assert per_set <= named, sorted(per_set - named)
    assert "Not made yet" not in r.stdout
    for category in ("Figures", "Tables", "Beyond the paper", "Reproduction"):
        assert re.search(rf"^  {category} +results/", r.stdout, flags=re.M), category


def test_the_summary_counts_the_files_not_made_yet_and_wraps_long_groups():
    _, rules = load_rules(ROOT, ROOT / "config/test/tiny.yaml")
    groups = study_outputs(rules)
    files = [p for paths in groups.values() for p in paths if not p.endswith("/")]
    text = summary(groups, exists=lambda p: p != files[3], width=90)
    assert text.splitlines()[-1] == f"Not made yet: 1 of these {len(files)} files, such as {files[3]}."
    assert max(len(ln) for ln in text.splitlines()[:-1]) <= 90
    assert _named_files(text) == set(files) | {p for p in groups["Per set, fit and group"]}
    assert text.startswith("Outputs of the study:\n")
