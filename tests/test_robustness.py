"""Robustness of the real workflow: diverging sets, interrupted runs, determinism, corrupted artifacts."""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from workflow_helpers import copy_project, env, load_tiny, snakemake, write_config

TABLES = "results/tables/human_comparison.csv"
# trials per set of the reference study (5 sets): enough that an interrupt lands mid-run even though
# a 10-s trial job takes only ~0.1 s
REF_TRIALS = 10


def _cfg(trials=REF_TRIALS):
    cfg = load_tiny()
    cfg["simulation"]["trials"] = trials
    return cfg


def _data_files(wd: Path):
    return sorted(p.relative_to(wd) for p in (wd / "results").rglob("*.parquet"))


def _same_data(a: Path, b: Path, rel):
    ta, tb = pq.read_table(a / rel), pq.read_table(b / rel)
    return ta.equals(tb)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run of the tiny study (tables only) with --cores 2."""
    wd = copy_project(tmp_path_factory.mktemp("ref"))
    cfgfile = write_config(wd, _cfg())
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "2", TABLES)
    return wd, cfgfile


def test_interrupted_run_resumes_to_identical_results_on_one_core(reference, tmp_path):
    ref, _ = reference
    wd = copy_project(tmp_path / "wf")
    cfgfile = write_config(wd, _cfg())
    cmd = [sys.executable, "-m", "snakemake", "--configfile", str(cfgfile), "--cores", "1", TABLES]
    # default SIGINT handling, as under a terminal's Ctrl-C: a shell that starts the suite in the
    # background (no job control) passes SIGINT on as ignored, and Python then installs no handler
    proc = subprocess.Popen(cmd, cwd=wd, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and len(list((wd / "results").rglob("trial_*.parquet"))) < 4:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    done = list((wd / "results").rglob("trial_*.parquet"))
    assert 4 <= len(done) < 5 * REF_TRIALS, "the interrupt came too late to test anything"
    assert not (wd / TABLES).exists()
    for p in done:  # nothing that exists is partial
        pq.read_table(p)
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "1", TABLES)
    files = _data_files(ref)
    assert files == _data_files(wd)
    for rel in files:
        assert _same_data(ref, wd, rel), rel
    pd.testing.assert_frame_equal(pd.read_csv(ref / TABLES), pd.read_csv(wd / TABLES))


def test_sigterm_leaves_no_partial_trial(tmp_path):
    wd = copy_project(tmp_path / "wf")
    cfg = _cfg(trials=12)
    cfgfile = write_config(wd, cfg)
    proc = subprocess.Popen([sys.executable, "-m", "snakemake", "--configfile", str(cfgfile), "--cores", "2",
                             TABLES], cwd=wd, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((wd / "results").rglob("trial_*.parquet"))) < 6:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=120)
    for p in (wd / "results").rglob("trial_*.parquet"):
        pq.read_table(p)
    # and a rerun completes what is missing
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "2", TABLES)
    assert len(list((wd / "results").rglob("trial_*.parquet"))) == 12 * 5


def test_more_trials_leave_existing_trials_untouched(reference, tmp_path):
    ref, _ = reference
    wd = copy_project(tmp_path / "wf")
    # start from a copy of the reference results
    subprocess.run(["cp", "-a", str(ref / "results"), str(ref / ".snakemake"), str(wd)], check=True)
    before = {p: p.stat().st_mtime_ns for p in (wd / "results").rglob("trial_*.parquet")}
    cfgfile = write_config(wd, _cfg(trials=REF_TRIALS + 1))
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "2", TABLES)
    for p, m in before.items():
        assert p.stat().st_mtime_ns == m, f"{p} was rewritten"
        assert _same_data(ref, wd, p.relative_to(wd))
    assert len(before) == 5 * REF_TRIALS
    assert len(list((wd / "results").rglob(f"trial_{REF_TRIALS:02d}.parquet"))) == 5


def _diverging(cfg, on_failure):
    cfg = copy.deepcopy(cfg)
    cfg["simulation"]["on_failure"] = on_failure
    # 1000x more ankle than hip noise (10 kN m per sample) topples the body at once
    cfg["sweeps"]["broken"] = {"body_model": "table1", "points": [{"alpha": 1.0e+6, "beta": 0.3, "sigma_r": 1000.0}]}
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
    assert f"set {BROKEN}, trial 0" in log and "angle bound" in log and "Traceback" not in log
    for pset_dir in (wd / "results/ip").glob("*/*"):
        assert "sigma_r=1000" not in pset_dir.name
    assert len(list((wd / "results/ip").glob("*/*/summary.parquet"))) == 5  # every other set completed


def test_corrupted_artifact_is_named_with_what_to_do(reference, tmp_path):
    ref, _ = reference
    wd = copy_project(tmp_path / "wf")
    subprocess.run(["cp", "-a", str(ref / "results"), str(ref / ".snakemake"), str(wd)], check=True)
    victim = sorted((wd / "results/sim").rglob("trial_01.parquet"))[0]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 3])
    cfgfile = write_config(wd, _cfg())
    r = snakemake(wd, "--configfile", str(cfgfile), "--cores", "1", TABLES, check=False)
    assert r.returncode != 0
    out = r.stdout + r.stderr
    rel = os.path.relpath(victim, wd)
    assert f"cannot read artifact {rel}" in out and "delete it and rerun" in out
    logs = "".join(p.read_text() for p in (wd / "logs/ip").rglob("*.log"))
    assert "Traceback" not in logs and "delete it and rerun" in logs
