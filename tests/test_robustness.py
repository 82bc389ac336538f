"""Robustness of the real workflow: diverging sets, interrupted runs, determinism, corrupted artifacts."""

from __future__ import annotations

import copy
import os
import signal
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from workflow_helpers import (
    TRIAL_TEMPORARY,
    check_readable,
    copy_project,
    copy_run,
    interrupt,
    load_tiny,
    snakemake,
    write_config,
)

pytestmark = pytest.mark.workflow  # runs Snakemake (make test-fast deselects these)

TABLES = "results/tables/human_comparison.csv"
# trials per set of the reference study (5 sets): trial jobs take a few ms each in the warm workers,
# so the interrupts below are timed by Snakemake's progress lines, not by the clock
REF_TRIALS = 10
N_SETS = 5
# jobs in flight at once in an interrupted run (its --cores, 2 at the most here): a resumed run may redo at
# most these
IN_FLIGHT = 2


def _cfg(trials=REF_TRIALS):
    cfg = load_tiny()
    cfg["simulation"]["trials"] = trials
    return cfg


def _data_files(wd: Path):
    return sorted(p.relative_to(wd) for p in (wd / "results").rglob("*.parquet"))


def _same_data(a: Path, b: Path, rel):
    ta, tb = pq.read_table(a / rel), pq.read_table(b / rel)
    return ta.equals(tb)


def _trials(wd: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in (wd / "results").rglob("trial_*.parquet")}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run of the tiny study (tables only) with --cores 2."""
    wd = copy_project(tmp_path_factory.mktemp("ref"))
    cfgfile = write_config(wd, _cfg())
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "2", TABLES)
    return wd, cfgfile


def _interrupt(wd: Path, cfgfile: Path, sig: int, cores: int, after_steps: int, at_new_file: bool = False) -> str:
    """The run of the tables with ``--cores cores``, interrupted with ``sig`` (workflow_helpers.interrupt)."""
    return interrupt(wd, ["--configfile", str(cfgfile), "--cores", str(cores), TABLES], sig, after_steps, at_new_file)


def _check_interrupted(wd: Path, killed: bool = False) -> dict[Path, int]:
    """What an interrupt may leave: complete trial files only, no table; no temporary file unless the
    process was killed (then only the hidden temporary file of a write it cut short)."""
    done = _trials(wd)
    assert 0 < len(done) < N_SETS * REF_TRIALS, "the interrupt came too late to test anything"
    assert not (wd / TABLES).exists()
    check_readable(wd, TRIAL_TEMPORARY if killed else None)  # nothing that exists is partial
    return done


def _check_resumed(ref: Path, wd: Path, interrupted: dict[Path, int]) -> None:
    """The resumed run redid at most the jobs in flight at the interrupt and matches the reference."""
    rewritten = [p for p, m in interrupted.items() if p.stat().st_mtime_ns != m]
    # in flight: at most one job per core of the interrupted run
    assert len(rewritten) <= IN_FLIGHT, f"the resumed run simulated finished trials again: {rewritten}"
    files = _data_files(ref)
    assert files == _data_files(wd)
    for rel in files:
        assert _same_data(ref, wd, rel), rel
    pd.testing.assert_frame_equal(pd.read_csv(ref / TABLES), pd.read_csv(wd / TABLES))


def test_interrupted_run_resumes_to_identical_results_on_one_core(reference, tmp_path):
    # SIGINT (Ctrl-C) with --cores 1 against the reference's --cores 2: also a check that the data do
    # not depend on the number of cores or the order in which the jobs ran
    ref, _ = reference
    wd = copy_project(tmp_path / "wf")
    cfgfile = write_config(wd, _cfg())
    _interrupt(wd, cfgfile, signal.SIGINT, cores=1, after_steps=N_SETS + 4)  # 9 jobs: gains and trials
    done = _check_interrupted(wd)
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "1", TABLES)
    _check_resumed(ref, wd, done)


def _interrupt_twice_and_resume(reference, tmp_path: Path, sig: int) -> None:
    """Interrupt the run with ``sig`` (--cores 2) twice, after the gains and a few trials, then 6 jobs into the
    resumed run, each time resumed; then the run completes and matches the reference. SIGTERM: Snakemake says
    it finishes the running jobs. SIGKILL: sent as a trial job creates its file, and the lock it leaves is
    removed with --unlock."""
    ref, _ = reference
    wd = copy_project(tmp_path / "wf")
    cfgfile = write_config(wd, _cfg())
    killed = sig == signal.SIGKILL
    done: dict[Path, int] = {}
    for after in (N_SETS + 4, 6):
        out = _interrupt(wd, cfgfile, sig, cores=2, after_steps=after, at_new_file=killed)
        if not killed:
            assert "Will exit after finishing currently running jobs" in out, out[-3000:]
        done = _check_interrupted(wd, killed=killed)
        if killed:
            snakemake(wd, "--configfile", str(cfgfile), "--unlock")
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "2", TABLES)
    _check_resumed(ref, wd, done)


def test_sigterm_lets_running_jobs_finish_and_leaves_no_partial_trial(reference, tmp_path):
    # SIGTERM (kill, scancel, a CI timeout): Snakemake finishes the running jobs and stops. Twice, each
    # time resumed, then the run completes to the reference's data.
    _interrupt_twice_and_resume(reference, tmp_path, signal.SIGTERM)


def test_sigkill_leaves_no_partial_trial(reference, tmp_path):
    # SIGKILL (the OOM killer, a node failure, SLURM after KillWait): Snakemake dies at once, and its warm
    # workers end with it. Sent as a trial job creates its file, it cuts the write short: the atomic writes leave at
    # most a hidden temporary file, never a partial trial file. Snakemake's lock stays behind:
    # --unlock, then resume.
    _interrupt_twice_and_resume(reference, tmp_path, signal.SIGKILL)


def test_more_trials_leave_existing_trials_untouched(reference, tmp_path):
    ref, _ = reference
    wd = copy_run(ref, tmp_path / "wf")
    before = _trials(wd)
    cfgfile = write_config(wd, _cfg(trials=REF_TRIALS + 1))
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "2", TABLES)
    for p, m in before.items():
        assert p.stat().st_mtime_ns == m, f"{p} was rewritten"
        assert _same_data(ref, wd, p.relative_to(wd))
    assert len(before) == N_SETS * REF_TRIALS
    assert len(list((wd / "results").rglob(f"trial_{REF_TRIALS:02d}.parquet"))) == N_SETS


def _diverging(cfg, on_failure):
    cfg = copy.deepcopy(cfg)
    cfg["simulation"]["on_failure"] = on_failure
    # 1000x more ankle than hip noise (10 kN m per sample) topples the body at once
    cfg["sweeps"]["broken"] = {"body_model": "table1", "points": [{"alpha": 1.0e6, "beta": 0.3, "sigma_r": 1000.0}]}
    return cfg


BROKEN = "table1/alpha=1e+06_beta=0.3_sigma_r=1000"


def test_diverging_set_is_reported_in_tables_and_figures(tmp_path):
    wd = copy_project(tmp_path / "wf")
    cfgfile = write_config(wd, _diverging(_cfg(trials=2), "record"))
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "2")
    comp = pd.read_csv(wd / TABLES).set_index("pset")
    assert comp.loc[BROKEN, "status"].startswith("failed")
    assert "angle bound" in comp.loc[BROKEN, "status"] and "t = " in comp.loc[BROKEN, "status"]
    ok = comp.drop(index=[BROKEN])
    assert (ok["status"] == "ok").all() and ok["asymptote_mean"].notna().all()
    summ = pd.read_csv(wd / "results/tables/ip_summary.csv")
    assert summ[summ["pset"] == BROKEN]["status"].str.startswith("failed").all()
    assert (wd / "results/figures/fig5.png").is_file()


def test_diverging_set_fails_only_its_jobs_with_keep_going(tmp_path):
    wd = copy_project(tmp_path / "wf")
    cfgfile = write_config(wd, _diverging(_cfg(trials=2), "error"))
    r = snakemake(wd, "--configfile", str(cfgfile), "--cores", "2", "--keep-going", TABLES, check=False)
    assert r.returncode != 0
    log = (wd / f"logs/simulate/{BROKEN}/trial_00.log").read_text()
    assert f"set {BROKEN}, trial 0" in log and "angle bound" in log and log.startswith("Traceback")
    # the job's one line, its traceback in its log only
    out = r.stdout + r.stderr
    assert f"set {BROKEN}, trial 0" in out and "angle bound" in out and "Traceback" not in out
    assert not list((wd / "results/sim").rglob(".*.tmp")), "a failed trial left a temporary file"
    assert not (wd / f"results/sim/{BROKEN}/trial_00.parquet").exists()
    for pset_dir in (wd / "results/ip").glob("*/*"):
        assert "sigma_r=1000" not in pset_dir.name
    assert len(list((wd / "results/ip").glob("*/*/summary.parquet"))) == N_SETS  # every other set completed


def test_corrupted_artifact_is_named_with_what_to_do(reference, tmp_path):
    ref, _ = reference
    wd = copy_run(ref, tmp_path / "wf")
    victim = sorted((wd / "results/sim").rglob("trial_01.parquet"))[0]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 3])
    cfgfile = write_config(wd, _cfg())
    # the truncated trial is newer than its set's IP outputs: the ip job reruns and has to read it
    r = snakemake(wd, "--configfile", str(cfgfile), "--cores", "1", TABLES, check=False)
    assert r.returncode != 0
    out = r.stdout + r.stderr
    rel = os.path.relpath(victim, wd)
    assert f"cannot read artifact {rel}" in out and "delete it and rerun" in out
    logs = "".join(p.read_text() for p in (wd / "logs/ip").rglob("*.log"))
    assert "Traceback" in logs and "delete it and rerun" in logs and "Traceback" not in out
