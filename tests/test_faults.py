"""The fault suite (``make test-faults``; the injected full disk also in ``make test``): what a run of the workflow
leaves and says when something goes wrong, each fault on a small study (the tiny study's 5 sets x 10 trials,
its tables) run by a real Snakemake, and the rerun against an uninterrupted run of the same study, byte for byte.

- SIGKILL of Snakemake's process group (and of Snakemake alone) at three points of the trial phase: no worker
  or forkserver is left after 5 s, every artifact on disk opens (a write cut short leaves at most a hidden
  temporary file), and after ``--unlock`` the rerun completes;
- a full disk during the trial writes (injected ENOSPC from the Parquet writer; a real small file system when run
  as root): one line per failed job naming the file and "no space left", no partial artifact, the rerun after
  space is freed completes;
- a second run in the same directory stops at once on Snakemake's lock, while the first finishes unharmed;
- a worker killed mid-job: that job fails in one line naming the rule and wildcards, the others finish under
  ``--keep-going``, the rerun completes;
- a trial file replaced by another set's or another seed's: the job that reads it refuses it in one line naming
  both; the file deleted, the job asked for again (``--forcerun`` one of its outputs) completes the study.

Faults inside the workers come from ``tests/fault_modules/dipbalance_faults.py`` (``--warm-preload``)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
from workflow_helpers import (
    TEMPORARY,
    assert_same_bytes,
    check_readable,
    copy_run,
    env,
    interrupt,
    load_tiny,
    snakemake,
    start,
    tiny_project,
)

from dipbalance.pipeline.trials import simulate_to_file

pytestmark = pytest.mark.workflow  # runs Snakemake (make test-fast deselects these)

TABLES = "results/tables/human_comparison.csv"
TRIALS, N_SETS = 10, 5
SEED = load_tiny()["simulation"]["base_seed"]
FAULTS = Path(__file__).with_name("fault_modules")
# the set whose trial 3 the faults below hold or kill, and another one
VICTIM = "table1/alpha=1e+06_beta=0.3_sigma_r=0.9"
OTHER = "table1/alpha=1e+06_beta=1_sigma_r=0.9"
TIMEOUT = 300.0  # seconds a run of the small study may take on a busy machine (it takes about 10)


def _args(cfgfile: Path, *extra: str) -> list[str]:
    return ["--configfile", str(cfgfile), "--cores", "2", TABLES, *extra]


def _with_faults(wd: Path, faults_dir: Path | None = None, **faults: str) -> dict:
    """The environment entries of a run whose workers load the fault module with ``faults`` (its variables)."""
    path = os.pathsep.join([env(wd)["PYTHONPATH"], str(FAULTS)])
    return {"PYTHONPATH": path, "DIPBALANCE_FAULT_DIR": str(faults_dir or wd), **faults}


PRELOAD = ("--warm-preload", "dipbalance_faults")  # last: it takes every word after it


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The small study's tables, run once without a fault."""
    wd, cfgfile = tiny_project(tmp_path_factory.mktemp("ref"), TRIALS)
    snakemake(wd, *_args(cfgfile), timeout=TIMEOUT)
    return wd


def _trials(wd: Path) -> list[Path]:
    return sorted((wd / "results/sim").rglob("trial_*.parquet"))


def _process_tree(root: int) -> dict[int, tuple[int, str, str]]:
    """{pid: (parent, start time, command line)} of process ``root`` and every process descending from it."""
    procs = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
                cmdline = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except (OSError, IndexError):
                continue  # ended while being read
            procs[int(d.name)] = (int(fields[1]), fields[19], cmdline)
    tree, grew = {root}, True
    while grew:
        new = {pid for pid, (parent, _, _) in procs.items() if parent in tree} - tree
        tree, grew = tree | new, bool(new)
    return {pid: procs[pid] for pid in tree if pid in procs}


def _running(pid: int, started: str) -> bool:
    """Whether the process ``pid`` that started at ``started`` (clock ticks after boot) has not ended."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[19] == started and fields[0] not in ("Z", "X")


def _left_after(procs: dict[int, tuple[int, str, str]], seconds: float) -> dict[int, str]:
    """Those of ``procs`` still running ``seconds`` from now (or as soon as none is)."""
    t_end = time.monotonic() + seconds
    while True:
        left = {pid: cmd for pid, (_, started, cmd) in procs.items() if _running(pid, started)}
        if not left or time.monotonic() > t_end:
            return left
        time.sleep(0.05)


def _wait_for_pid(pid_file: Path, proc: subprocess.Popen, lines: list[str]) -> int:
    """The pid in ``pid_file`` once the fault module has written it (a job of ``proc`` is held)."""
    t_end = time.monotonic() + TIMEOUT
    while not pid_file.exists():
        assert proc.poll() is None and time.monotonic() < t_end, "".join(lines[-40:])
        time.sleep(0.02)
    return int(pid_file.read_text())


# ---------------------------------------------------------------- SIGKILL
@pytest.mark.faults
@pytest.mark.parametrize(
    "after, group",
    [(N_SETS + 1, True), (N_SETS + 20, True), (N_SETS + 40, True), (N_SETS + 20, False)],
    ids=["group-first-trials", "group-mid-trials", "group-last-trials", "snakemake-alone-mid-trials"],
)
def test_sigkill_during_the_trials_leaves_no_process_and_no_partial_artifact(reference, tmp_path, after, group):
    """``after`` jobs into the run, the next trial job to write is held inside the Parquet writer, and then the
    kill is sent: a worker is mid-job. The kill of the process group takes every process at once; the kill of
    Snakemake alone leaves its workers and forkserver to notice (a worker must not write an output that nobody
    records)."""
    wd, cfgfile = tiny_project(tmp_path / "wf", TRIALS)
    faults_dir = tmp_path / "faults"
    faults_dir.mkdir()
    arm = faults_dir / "arm"
    faults = _with_faults(
        wd, faults_dir, DIPBALANCE_FAULT_HOLD=r"/\.trial_\d+\.parquet\.", DIPBALANCE_FAULT_ARM=str(arm)
    )
    seen: dict = {}

    def before(proc):  # the held worker, and what runs under Snakemake as the signal is sent
        arm.touch()
        try:
            seen.update(held=_wait_for_pid(faults_dir / "held.pid", proc, []), ran=_process_tree(proc.pid))
        except BaseException:
            os.killpg(proc.pid, signal.SIGKILL)  # no run left behind
            raise
        seen["pid"] = proc.pid

    args = _args(cfgfile, *PRELOAD)
    out = interrupt(wd, args, signal.SIGKILL, after, group=group, before=before, env_extra=faults, wait=TIMEOUT)
    ran = seen["ran"]
    forkserver = [pid for pid, (parent, _, cmd) in ran.items() if parent == seen["pid"] and "forkserver" in cmd]
    workers = [pid for pid, (parent, _, _) in ran.items() if parent in forkserver]
    assert len(forkserver) == 1 and seen["held"] in workers, ran
    left = _left_after(ran, 5.0)
    assert not left, f"left 5 s after SIGKILL: {left}"
    assert 0 < len(_trials(wd)) < N_SETS * TRIALS, "the kill came too late to test anything"
    assert not (wd / TABLES).exists(), out[-2000:]
    check_readable(wd, TEMPORARY)
    snakemake(wd, "--configfile", str(cfgfile), "--unlock")
    snakemake(wd, *_args(cfgfile), timeout=TIMEOUT)
    assert_same_bytes(reference, wd)


# ---------------------------------------------------------------- full disk
NO_SPACE_LINE = re.compile(
    r"rule (\w+) \((.+)\): cannot write artifact (results/\S+): no space left on device; nothing partial was "
    r"kept\. Free space on its file system and rerun the workflow\."
)


def _check_full_disk(r: subprocess.CompletedProcess, wd: Path) -> list[str]:
    """The run failed with one line per failed job naming the file and "no space left", and no traceback;
    nothing it could not write exists, in part or under a temporary name. Returns the files named."""
    out = r.stdout + r.stderr
    assert r.returncode != 0
    lines = [ln for ln in out.splitlines() if "no space left" in ln]
    assert lines and all(NO_SPACE_LINE.fullmatch(ln) for ln in lines), lines
    named = [NO_SPACE_LINE.fullmatch(ln).group(3) for ln in lines]
    failed = re.search(r"^failed: (\d+) jobs?: ", out, re.M)
    assert failed and len(set(named)) == len(named) == int(failed.group(1)), out[-3000:]
    assert "Traceback" not in out and "OSError" not in out
    assert not any((wd / p).exists() for p in named)
    check_readable(wd)  # and no temporary file is left
    return named


def test_a_full_disk_during_the_trial_writes_is_one_line_and_the_rerun_completes(reference, tmp_path):
    """The Parquet writer of trials 5 to 9 fails half-way with ENOSPC (injected); trials 0 to 4 are written."""
    wd, cfgfile = tiny_project(tmp_path / "wf", TRIALS)
    faults = _with_faults(wd, DIPBALANCE_FAULT_ENOSPC=r"/\.trial_0[5-9]\.parquet\.")
    r = snakemake(wd, *_args(cfgfile, *PRELOAD), check=False, env_extra=faults, timeout=TIMEOUT)
    named = _check_full_disk(r, wd)
    assert all(re.fullmatch(r"results/sim/.+/trial_0[5-9]\.parquet", p) for p in named), named
    snakemake(wd, *_args(cfgfile), timeout=TIMEOUT)  # space freed: the writer as it is
    assert_same_bytes(reference, wd)


@pytest.mark.faults
@pytest.mark.skipif(os.geteuid() != 0, reason="mounts a small file system (root, as make test-slurm)")
def test_a_small_file_system_that_fills_during_the_trial_writes(reference, tmp_path):
    """results/ on a 4-MB tmpfs: the gains and about 9 trials (0.44 MB each) fit, then it is full; space is
    freed by growing it (remount), and the rerun completes."""
    wd, cfgfile = tiny_project(tmp_path / "wf", TRIALS)
    results = wd / "results"
    results.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(results)], check=True)
    try:
        r = snakemake(wd, *_args(cfgfile), check=False, timeout=TIMEOUT)
        _check_full_disk(r, wd)
        assert 0 < len(_trials(wd)) < N_SETS * TRIALS
        subprocess.run(["mount", "-o", "remount,size=256m", str(results)], check=True)
        snakemake(wd, *_args(cfgfile), timeout=TIMEOUT)
        assert_same_bytes(reference, wd)
    finally:
        subprocess.run(["umount", str(results)], check=True)


# ---------------------------------------------------------------- a held job: a second run, a killed worker
def _held(proc: subprocess.Popen, faults_dir: Path) -> tuple[int, list[str], threading.Thread]:
    """Wait until a job of ``proc`` is held (the fault module's held.pid): (the worker's pid, the run's stderr
    lines so far and to come, the thread that reads them)."""
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    reader.start()
    return _wait_for_pid(faults_dir / "held.pid", proc, lines), lines, reader


@pytest.mark.faults
def test_a_second_run_in_the_same_directory_stops_at_once_and_the_first_finishes(reference, tmp_path):
    """The first run is held in the middle of a trial job; the second, started then, stops on Snakemake's lock
    before it runs any job; released, the first completes to the uninterrupted run's files."""
    wd, cfgfile = tiny_project(tmp_path / "wf", TRIALS)
    faults_dir = tmp_path / "faults"
    faults_dir.mkdir()
    faults = _with_faults(wd, faults_dir, DIPBALANCE_FAULT_HOLD=rf"{re.escape(VICTIM)}/\.trial_03\.parquet\.")
    first = start(wd, *_args(cfgfile, *PRELOAD), env_extra=faults)
    try:
        _, lines, _ = _held(first, faults_dir)
        second = snakemake(wd, *_args(cfgfile), check=False, timeout=TIMEOUT)
        assert first.poll() is None  # it stopped while the first was still running
        out = second.stdout + second.stderr
        locked = [ln for ln in out.splitlines() if "cannot be locked" in ln]
        assert second.returncode != 0 and len(locked) == 1 and str(wd) in locked[0], out[-3000:]
        assert "--unlock" in locked[0] and "LockException" not in out and " steps (" not in out
        (faults_dir / "release").touch()
        assert first.wait(timeout=TIMEOUT) == 0, "".join(lines[-40:])
    finally:
        first.kill()
    assert_same_bytes(reference, wd)


@pytest.mark.faults
def test_a_worker_killed_mid_job_fails_that_job_alone_in_one_line(reference, tmp_path):
    """The worker of trial 3 of one set is killed (SIGKILL, as the OOM killer does) while the job runs: under
    --keep-going every other job finishes, the killed one fails with one line naming it; the rerun completes."""
    wd, cfgfile = tiny_project(tmp_path / "wf", TRIALS)
    faults = _with_faults(wd, DIPBALANCE_FAULT_HOLD=rf"{re.escape(VICTIM)}/\.trial_03\.parquet\.")
    proc = start(wd, *_args(cfgfile, "--keep-going", *PRELOAD), env_extra=faults)
    try:
        pid, lines, reader = _held(proc, wd)
        os.kill(pid, signal.SIGKILL)
        assert proc.wait(timeout=TIMEOUT) != 0
    finally:
        proc.kill()
    reader.join(timeout=10)  # the last lines
    out = "".join(lines)
    worker = [ln.strip() for ln in out.splitlines() if "its worker process" in ln]
    job, log = f"rule simulate (pset={VICTIM}, trial=03)", f"logs/simulate/{VICTIM}/trial_03.log"
    assert worker == [f"{job}: its worker process {pid} ended (signal 9) (log: {log})"]
    assert re.search(r"^failed: 1 job: rule simulate ", out, re.M), out[-3000:]
    victim = wd / f"results/sim/{VICTIM}/trial_03.parquet"
    assert not victim.exists() and len(_trials(wd)) == N_SETS * TRIALS - 1
    summaries = sorted((wd / "results/ip").rglob("summary.parquet"))
    assert len(summaries) == N_SETS - 1 and not (wd / f"results/ip/{VICTIM}").exists()
    check_readable(wd, TEMPORARY)  # the killed job's temporary file may be left
    snakemake(wd, *_args(cfgfile), timeout=TIMEOUT)
    assert_same_bytes(reference, wd)


# ---------------------------------------------------------------- a trial file replaced
@pytest.mark.faults
@pytest.mark.parametrize("how", ["another set", "another seed"])
def test_a_trial_file_of_another_set_or_seed_is_refused_naming_both(reference, tmp_path, how):
    """A finished run's trial 2 of one set replaced by trial 2 of another set, or by the same trial under
    another base seed: the set's ip job (rerun, its input changed) refuses it in one line naming the file, what
    it records and what the job expected; deleted, the file is simulated again and the tables are as before."""
    wd = copy_run(reference, tmp_path / "wf")
    cfgfile = wd / "study.yaml"
    target = wd / f"results/sim/{VICTIM}/trial_02.parquet"
    if how == "another set":
        shutil.copy(wd / f"results/sim/{OTHER}/trial_02.parquet", target)
        records = f"trial 2 of set {OTHER} (base seed {SEED})"
    else:
        sim = {**load_tiny()["simulation"], "base_seed": SEED + 1}
        simulate_to_file(wd / f"results/gains/{VICTIM}.json", 2, sim, target)
        records = f"trial 2 of set {VICTIM} (base seed {SEED + 1})"
    r = snakemake(wd, *_args(cfgfile), check=False, timeout=TIMEOUT)
    out = r.stdout + r.stderr
    assert r.returncode != 0
    rel = target.relative_to(wd)
    assert [ln for ln in out.splitlines() if "trial file" in ln] == [
        f"rule ip (pset={VICTIM}): trial file {rel} records {records}, but this job reads trial 2 of set {VICTIM} "
        f"(base seed {SEED}) there: it was copied or moved from elsewhere. Delete it and rerun this job, which "
        f"simulates it again."
    ]
    assert "Traceback" not in out
    # the job's outputs were removed with its failure, and the tables are still those of the good trials: a
    # plain run has nothing to do, and the job is asked for by one of its outputs
    target.unlink()
    dry = snakemake(wd, *_args(cfgfile), "-n")
    assert "Nothing to be done" in dry.stdout + dry.stderr
    snakemake(wd, *_args(cfgfile, "--forcerun", f"results/ip/{VICTIM}/summary.parquet"), timeout=TIMEOUT)
    assert_same_bytes(reference, wd)
