"""Running the real workflow on a copy of the project in a temporary directory, interrupting it, and what a run
leaves on disk."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml

import dipbalance

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "config" / "test" / "tiny.yaml"
# a copy of the installed library taken with the workflow (see copy_project)
LIB = ".lib"


def rule_texts(root: Path = ROOT) -> dict[str, str]:
    """Every rule of ``root``'s workflow/rules with its body (nested in an ``if`` block or not)."""
    out = {}
    for smk in (root / "workflow/rules").glob("*.smk"):
        for m in re.finditer(r"^( *)rule (\w+):\n((?:\1[ \t]+.*\n|\n)*)", smk.read_text(), flags=re.M):
            out[m.group(2)] = m.group(3)
    return out


def stage_functions(root: Path = ROOT) -> dict[str, str]:
    """Rule -> the stage function its ``stage`` param names (``<module>.<function>`` of dipbalance.pipeline)."""
    out = {}
    for name, body in rule_texts(root).items():
        m = re.search(r'stage=stage\("([\w.]+)"\)', body)
        if m:
            out[name] = m.group(1)
    return out


def copy_project(dest: Path) -> Path:
    """Copy the Snakefile, config, workflow (with its machinery, workflow/engine) and profiles into ``dest``,
    and a snapshot of the installed library into ``dest/.lib``, which every run in ``dest`` imports (:func:`env`).

    The snapshot keeps the library and the rules of one copy consistent while the sources are being
    edited: the rules name library files in their ``code`` params, and the warm workers import the library
    once per run.
    """
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "Snakefile", dest / "Snakefile")
    for d in ("config", "workflow", "profiles"):
        shutil.copytree(ROOT / d, dest / d, dirs_exist_ok=True)
    shutil.copytree(
        Path(dipbalance.__file__).parent,
        dest / LIB / "dipbalance",
        dirs_exist_ok=True,
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    return dest


def env(workdir: Path | None = None) -> dict:
    """This interpreter's environment; with ``workdir`` (a :func:`copy_project` copy), its library first."""
    e = dict(os.environ)
    e["PATH"] = str(Path(sys.executable).parent) + os.pathsep + e.get("PATH", "")
    e.setdefault("MPLBACKEND", "Agg")
    if workdir is not None and (Path(workdir) / LIB).is_dir():
        # the copy's library and its workflow machinery (workflow/engine) before the installed ones
        libs = [str((Path(workdir) / p).resolve()) for p in (LIB, "workflow/engine")]
        e["PYTHONPATH"] = os.pathsep.join([*libs, *([e["PYTHONPATH"]] if e.get("PYTHONPATH") else [])])
    return e


def snakemake(
    workdir: Path, *args: str, check: bool = True, timeout: float = 600, env_extra: dict | None = None
) -> subprocess.CompletedProcess:
    """Run ``snakemake ARGS`` in ``workdir`` with this interpreter's environment (and ``env_extra``)."""
    cmd = [sys.executable, "-m", "snakemake", *args]
    e = {**env(workdir), **(env_extra or {})}
    r = subprocess.run(cmd, cwd=workdir, env=e, capture_output=True, text=True, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout[-4000:]}\n{r.stderr[-6000:]}")
    return r


def write_config(workdir: Path, cfg: dict, name: str = "study.yaml") -> Path:
    p = workdir / name
    p.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return p


def load_tiny() -> dict:
    return yaml.safe_load(TINY.read_text())


def tiny_project(dest: Path, trials: int) -> tuple[Path, Path]:
    """A copy of the project (:func:`copy_project`) with the tiny study at ``trials`` trials per set as its
    ``study.yaml``: (workdir, config file)."""
    wd = copy_project(dest)
    cfg = load_tiny()
    cfg["simulation"]["trials"] = trials
    return wd, write_config(wd, cfg)


def copy_run(src: Path, dest: Path) -> Path:
    """A copy of a finished run: workflow, library snapshot, results and Snakemake's records."""
    shutil.copytree(src, dest, symlinks=True)
    return dest


def job_counts(text: str) -> dict[str, int]:
    """Job counts per rule from Snakemake's "Job stats" table ({} if there is nothing to do)."""
    counts: dict[str, int] = {}
    if "Nothing to be done" in text:
        return counts
    block = text.split("Job stats:", 1)[1]
    for line in block.splitlines()[3:]:
        m = re.match(r"^(\w+)\s+(\d+)$", line.strip())
        if not m:
            break
        if m.group(1) != "total":
            counts[m.group(1)] = int(m.group(2))
    return counts


def planned_outputs(text: str) -> list[str]:
    """The outputs of the jobs listed in a Snakemake log or dry run."""
    return re.findall(r"^\s+output: (.+)$", text, flags=re.M)


def dry_run_jobs(workdir: Path, configfile: Path | None = None, *args: str) -> tuple[dict[str, int], list[str]]:
    """Job counts per rule and the outputs of the jobs a dry run would execute."""
    conf = ("--configfile", str(configfile)) if configfile is not None else ()
    r = snakemake(workdir, *conf, "-n", "--cores", "1", *args)
    text = r.stdout + r.stderr
    return job_counts(text), planned_outputs(text)


# ---------------------------------------------------------------- interrupting a run
PROGRESS = re.compile(r"^(\d+) of (\d+) steps \(")


def start(workdir: Path, *args: str, env_extra: dict | None = None, session: bool = False) -> subprocess.Popen:
    """Start ``snakemake ARGS`` in ``workdir``, its stderr a text pipe; ``session``: in a session (and process
    group) of its own, which every process it starts (the warm workers, their forkserver) is in too.

    SIGINT is left at its default, as under a terminal's Ctrl-C: a shell that starts the suite in the
    background (no job control) passes SIGINT on as ignored, and Python then installs no handler."""
    return subprocess.Popen(
        [sys.executable, "-m", "snakemake", *args],
        cwd=workdir,
        env={**env(workdir), **(env_extra or {})},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=session,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def sim_entries(wd: Path) -> set[str]:
    """Every entry of the set directories of results/sim (temporary files too)."""
    out = set()
    for body in os.scandir(wd / "results/sim"):
        for pset in os.scandir(body.path):
            out.update(f"{pset.path}/{e.name}" for e in os.scandir(pset.path))
    return out


def interrupt(
    wd: Path,
    args: list[str],
    sig: int,
    after_steps: int,
    at_new_file: bool = False,
    wait: float = 30,
    session: bool = False,
    group: bool = False,
    before: Callable[[subprocess.Popen], None] | None = None,
    env_extra: dict | None = None,
) -> str:
    """Start ``snakemake ARGS``, send ``sig`` as soon as Snakemake reports ``after_steps`` finished jobs (its main
    thread is then inside its job bookkeeping, where a signal is most likely to hurt) or, with ``at_new_file``,
    as soon as a file appears in results/sim after that (a trial job has just started writing), and wait for it
    to exit. ``session``: Snakemake runs in a session of its own (:func:`start`); ``group``: there, and ``sig``
    goes to its whole process group (the warm workers and their forkserver too); ``before(proc)`` is called just
    before the signal; ``env_extra``: more of its environment. Returns its output.

    Snakemake's own console is used: its progress lines are written by the thread that logs them, inside the
    bookkeeping (a logger plugin's, such as the profile's, come from a queue a moment later, when the next job may
    be running)."""
    args = [*args, "--logger-progress-console", "snakemake"]
    proc = start(wd, *args, env_extra=env_extra, session=session or group)
    lines: list[str] = []
    for line in proc.stderr:
        lines.append(line)
        m = PROGRESS.match(line)
        if m and int(m.group(1)) >= after_steps:
            break
    else:
        proc.wait()
        pytest.fail(f"the run ended before {after_steps} jobs were done:\n{''.join(lines[-40:])}")
    drain = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    drain.start()
    if at_new_file:
        seen, deadline = sim_entries(wd), time.monotonic() + 5
        while not (sim_entries(wd) - seen) and time.monotonic() < deadline:
            pass
    if before is not None:
        before(proc)
    send = (lambda s: os.killpg(proc.pid, s)) if group else proc.send_signal
    send(sig)
    # One Ctrl-C can be lost: while Snakemake's main thread runs an asyncio loop (asyncio.run), the
    # first SIGINT only cancels that loop's task, and a task that finishes first swallows it. A user
    # presses Ctrl-C again; so does the test, up to five times, while the run is still going.
    for _ in range(5 if sig == signal.SIGINT else 0):
        try:
            proc.wait(timeout=3.0)
            break
        except subprocess.TimeoutExpired:
            send(sig)
    try:
        proc.wait(timeout=wait)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        shutil.rmtree(wd / ".snakemake/locks", ignore_errors=True)
        pytest.fail(
            f"snakemake did not exit within {wait:g} s of {signal.Signals(sig).name} (killed). With "
            f"Snakemake 9.27 this is its SIGTERM handler (JobScheduler.exit_gracefully) waiting for the "
            f"scheduler lock that the interrupted main thread holds.\n{''.join(lines[-20:])}"
        )
    drain.join(timeout=10)
    assert proc.returncode != 0, "the interrupted run reported success"
    return "".join(lines)


# ---------------------------------------------------------------- what a run leaves
# the temporary file of an atomic write (dipbalance.io.atomic_path) that a kill cut short, of a trial file
TEMPORARY = re.compile(r"\.(.+)\.\w+\.tmp")
TRIAL_TEMPORARY = re.compile(r"\.trial_\d+\.parquet\.\w+\.tmp")
READERS = {".parquet": pq.read_table, ".json": lambda p: json.loads(p.read_text()), ".csv": pd.read_csv}


def artifacts(wd: Path) -> list[Path]:
    """The artifacts under results/ (every file but the hidden temporary files of writes), relative to ``wd``."""
    return sorted(p.relative_to(wd) for p in (wd / "results").rglob("*") if p.is_file() and not p.name.startswith("."))


def check_readable(wd: Path, stray: re.Pattern | None = None) -> list[Path]:
    """Every artifact under results/ opens in its reader (none is truncated), and every hidden file matches
    ``stray`` (the temporary files that a kill may leave: :data:`TEMPORARY`, :data:`TRIAL_TEMPORARY`; None: no
    hidden file at all). Returns the artifacts."""
    found = artifacts(wd)
    for rel in found:
        READERS[rel.suffix](wd / rel)  # raises on a partial file
    hidden = [p for p in (wd / "results").rglob(".*") if p.is_file()]
    assert all(stray.fullmatch(p.name) for p in hidden) if stray else not hidden, f"left behind: {hidden}"
    return found


def assert_same_bytes(ref: Path, wd: Path) -> None:
    """The artifacts of ``wd`` are those of ``ref``, byte for byte."""
    files, got = artifacts(ref), artifacts(wd)
    assert got == files, f"only in the run: {sorted(set(got) - set(files))}; missing: {sorted(set(files) - set(got))}"
    differ = [rel for rel in files if (ref / rel).read_bytes() != (wd / rel).read_bytes()]
    assert not differ, f"{len(differ)} of {len(files)} artifacts differ from the uninterrupted run: {differ[:5]}"
