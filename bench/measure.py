"""Running a process (Snakemake, or a floor) and measuring it: wall, CPU of every process it started, CPU of
its own process, the hypervisor's steal share, peak memory; and reading Snakemake's log and job logs.

Every run happens in a directory of its own (:func:`copy_project` for a study); :func:`run_measured` is
the one place that starts and measures a process, :func:`run_snakemake` adds Snakemake's log to it.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "Run",
    "SnakemakeLog",
    "children_cpu_s",
    "copy_project",
    "count_trials",
    "cpu_times",
    "job_log_cpu_s",
    "noop_median",
    "parse_log",
    "ratio",
    "run_measured",
    "run_snakemake",
    "steal_share",
]

#: What a study's copy holds: the workflow, its config and its profiles (the library and the workflow
#: machinery are the installed ones).
PROJECT_FILES = ("Snakefile", "config", "workflow", "profiles")
POLL_S = 0.25
#: No-op reruns per measure; their median is reported (one alone is too noisy on a shared machine).
NOOP_RUNS = 3
LOG_END = re.compile(r"^Finished jobid: \d+(?: \(Rule: (\w+)\))?")
PR_SET_CHILD_SUBREAPER = 36  # prctl(2), Linux


@dataclass(frozen=True)
class Run:
    """One measured process.

    Attributes
    ----------
    wall_s : float
        From its start to its exit.
    cpu_s : float
        User + system CPU of it and of every process it started (children rusage; those that outlive it,
        such as the warm workers' forkserver, are adopted and reaped: :func:`run_measured`).
    own_cpu_s : float or None
        Its own process alone, all its threads (``/proc/PID/stat``).
    steal_share : float or None
        The share of the time of the CPUs it ran on that the hypervisor gave to another guest.
    peak_rss_mb : float
        Its own peak resident set (VmHWM).
    log : Path or None
        The Snakemake log the run wrote (:func:`run_snakemake`).
    """

    wall_s: float
    cpu_s: float
    own_cpu_s: float | None
    steal_share: float | None
    peak_rss_mb: float
    log: Path | None = None


def ratio(a: float | None, b: float | None) -> float | None:
    """``a / b``, None when either is missing or ``b`` is 0."""
    return a / b if a is not None and b else None


def _own_cpu_s(pid: int) -> float | None:
    """User + system CPU time (s) of process ``pid`` itself, all its threads (also as a zombie)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _vm_hwm_kb(pid: int) -> int:
    """Peak resident set size (kB) of process ``pid`` so far (VmHWM), 0 if unreadable."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return 0


def _watch(pid: int) -> tuple[float | None, int]:
    """Poll a child until it exits, without reaping it; its own CPU time (read once more from the zombie, so
    the final one) and its peak RSS (kB)."""
    own, hwm = None, 0
    while os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None:
        hwm = max(hwm, _vm_hwm_kb(pid))
        own = _own_cpu_s(pid) or own
        time.sleep(POLL_S)
    return _own_cpu_s(pid) or own, hwm


def _adopt_orphans() -> bool:
    """Make this process the subreaper of its descendants (Linux): a process that a run started and that
    exits after it (the warm workers' forkserver) is then reaped here and counted in RUSAGE_CHILDREN."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _reap_orphans(timeout_s: float = 30.0) -> None:
    """Wait until every adopted descendant has exited and been reaped."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if os.waitpid(-1, os.WNOHANG)[0] == 0:
                time.sleep(POLL_S)
        except ChildProcessError:
            return


def cpu_times(cpus: set | None = None) -> tuple[float, float]:
    """(steal, total) jiffies since boot of the CPUs ``cpus``, all of them if None (``/proc/stat``). Steal is
    the time the hypervisor ran another guest while this one had work: wall time no process here was given."""
    rows = [ln.split() for ln in Path("/proc/stat").read_text().splitlines() if re.match(r"cpu\d+ ", ln)]
    steal = total = 0.0
    for r in rows:
        if cpus is None or int(r[0][3:]) in cpus:
            v = [float(x) for x in r[1:]]
            steal, total = steal + v[7], total + sum(v)
    return steal, total


def steal_share(before: tuple[float, float], after: tuple[float, float]) -> float | None:
    """The share of the CPUs' time stolen between two :func:`cpu_times` readings."""
    return ratio(after[0] - before[0], after[1] - before[1])


def children_cpu_s() -> float:
    """User + system CPU (s) of this process's children that have been waited for, and of theirs."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_measured(cmd: list[str], cwd: Path, env_extra: dict | None = None, cpus: set | None = None) -> Run:
    """Run ``cmd`` in ``cwd`` (``env_extra`` added to the environment; pinned to the CPUs ``cpus``, it and
    every process it starts, if given) and measure it (:class:`Run`); its output goes to ``cwd/bench.out``.

    Raises
    ------
    RuntimeError
        The command failed (the message ends with the last lines of its output).
    """
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", ""))
    env.setdefault("MPLBACKEND", "Agg")
    env.update(env_extra or {})
    _adopt_orphans()
    cpu0, used0, t0 = children_cpu_s(), cpu_times(cpus), time.perf_counter()
    pin = (lambda: os.sched_setaffinity(0, cpus)) if cpus else None
    with open(cwd / "bench.out", "w") as out:
        p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT, preexec_fn=pin)
        own, hwm = _watch(p.pid)
        p.wait()
    wall = time.perf_counter() - t0
    stolen = steal_share(used0, cpu_times(cpus))
    _reap_orphans()
    if p.returncode:
        tail = "\n".join((cwd / "bench.out").read_text().splitlines()[-25:])
        raise RuntimeError(f"{' '.join(cmd)} failed in {cwd} (exit {p.returncode}):\n{tail}")
    return Run(wall, children_cpu_s() - cpu0, own, stolen, hwm / 1024)


def run_snakemake(wd: Path, *args: str, env_extra: dict | None = None, cpus: set | None = None) -> Run:
    """``python -m snakemake ARGS`` in ``wd``, measured (:func:`run_measured`), with the log it wrote."""
    logs = wd / ".snakemake/log"
    before = set(logs.glob("*.log")) if logs.is_dir() else set()
    run = run_measured([sys.executable, "-m", "snakemake", *args], wd, env_extra, cpus)
    new = sorted(set(logs.glob("*.log")) - before)
    return dataclasses.replace(run, log=new[-1] if new else None)


@dataclass(frozen=True)
class SnakemakeLog:
    """The jobs one Snakemake run finished (``Finished jobid`` lines of its log), in all and per rule."""

    jobs: int
    by_rule: dict[str, int]


def parse_log(path: Path | None) -> SnakemakeLog:
    """The finished jobs of a Snakemake log (none without a log)."""
    by_rule: dict[str, int] = {}
    for line in path.read_text(errors="replace").splitlines() if path else ():
        if m := LOG_END.match(line.strip()):
            by_rule[m.group(1)] = by_rule.get(m.group(1), 0) + 1
    return SnakemakeLog(sum(by_rule.values()), by_rule)


def noop_median(wd: Path, *args: str, env_extra: dict | None = None) -> float:
    """The median wall time of :data:`NOOP_RUNS` no-op reruns of the finished run in ``wd``.

    They start after ``os.sync()``: a study has just written gigabytes of trial files, and the kernel's
    writeback of them would otherwise land in the no-ops."""
    os.sync()
    return statistics.median(run_snakemake(wd, *args, env_extra=env_extra).wall_s for _ in range(NOOP_RUNS))


def copy_project(src: Path, dst: Path) -> Path:
    """Copy the workflow (:data:`PROJECT_FILES`) of ``src`` to a new directory ``dst``."""
    dst.mkdir(parents=True)
    for name in PROJECT_FILES:
        (shutil.copytree if (src / name).is_dir() else shutil.copy2)(src / name, dst / name)
    return dst


def count_trials(wd: Path) -> int:
    """The trial files of a study's own sets (``results/sim``; replicates are elsewhere)."""
    return sum(1 for _ in (wd / "results/sim").rglob("trial_*.parquet"))


def job_log_cpu_s(wd: Path, rules: tuple[str, ...]) -> float:
    """The CPU time of a study's jobs of ``rules``: the ``cpu_s:`` lines their logs (``logs/<rule>/``) end
    with (``dipbalance_workflow.script.job_log``)."""
    total = 0.0
    for rule in rules:
        for log in (wd / "logs" / rule).rglob("*.log"):
            for line in reversed(log.read_text().splitlines()):
                if line.startswith("cpu_s: "):
                    total += float(line.split()[1])
                    break
    return total
