"""Benchmark (``make bench``): where the time of a study goes, on this machine.

Prints a table (each measure, its goal, whether it is met) and writes ``results/bench.json``.
Not part of the tests.

In process (always):

- ``sim_per_trial_s``: one 50-s trial at 1 kHz (seeded noise, compiled step loop, outputs), median of 20;
- ``analysis_per_trial_s`` / ``analysis_per_trial_2_threads_s``: band-wise IP of 40 trials filtered
  together (``estimate_ip``, 1 thread as rule ip runs, and 2), median of 3, divided by 40;
- ``trial_job_wall_s``: one trial job as rule simulate runs it in Snakemake's process
  (``simulate_to_file``: gains JSON in, noise, simulation, Parquet out), median of 20;
  ``bytes_per_trial``: median size of those 20 trial files.

Snakemake runs (``snakemake --cores 2`` in a temporary copy of Snakefile, config/, workflow/, profiles/;
skipped by ``--quick``):

- ``paper_study_*``: the paper's study (issue 11's scope: the default config without the co-spectral
  estimator, the delay study and the two extra human groups; :func:`paper_scope`) from an empty
  ``results/``, in its own copy: wall time (goal 120 s, aim 90 s) and the measures below, and its
  no-op rerun (``paper_study_noop_s``, median of three);
- ``full_study_*``: the full default study from an empty ``results/``: wall time, CPU time of all processes (children
  rusage), CPU time of Snakemake's own process (from /proc/PID/stat; with ``run:`` jobs under
  ``--force-use-threads`` it includes the gains, simulate and ip work), jobs (``Finished jobid`` lines of
  the run's .snakemake/log), trials (trial files, counted before any later run), Snakemake CPU per job,
  wall per trial job (study wall / trials) and the same for the simulate phase alone (log timestamps of
  the first simulate job's start and the last one's end; 1-s resolution);
- three no-op reruns (``noop_s``: their median; ``noop_runs_s``: each), and the rerun after one sweep edit
  (one beta value of the first grid sweep); ``report_html_s``: ``snakemake --report`` of the finished study
  (``make reproduce``'s second step);
- ``--scale``: a 250-set sweep (10 beta log-spaced 0.1-2 x 25 sigma_r log-spaced 0.3-3, 3 significant
  digits, alpha 1e6, table1, 40 trials: 10,000 trials) up to results/tables/human_comparison.csv, with
  the default config's other sections: wall, CPU per trial, Snakemake CPU per job, peak memory of
  Snakemake's process (VmHWM) and the cost per trial relative to the default study's.
  ``--scale-only`` runs just that and compares with the default study in an existing results/bench.json
  (the file is updated, not replaced).
- ``--speedup N`` runs only the 1 -> 2 core speedup, N rounds of the study and of floor (a) on 2 cores and
  pinned to one CPU, in ABBA order, with the hypervisor's steal share of each run (:func:`bench_speedup`;
  results/bench.json is updated, not replaced).
"""

from __future__ import annotations

import argparse
import ctypes
import itertools
import json
import os
import platform
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import numpy as np
import yaml
from floors import pool_floor, study_sets, trivial_workflow, write_trivial_snakefile

from dipbalance.core.anthropometry import body_from_anthropometry
from dipbalance.core.ip import IPSettings, estimate_ip
from dipbalance.core.lqr import design
from dipbalance.core.model import body_from_config
from dipbalance.core.noise import motor_noise, trial_rng
from dipbalance.core.recordings import RecordingSettings
from dipbalance.core.simulate import KERNEL, simulate_trial
from dipbalance.core.study import PSet, expand_sweeps
from dipbalance.fit.recordings import grid_curves
from dipbalance.pipeline.config import check_config
from dipbalance.pipeline.gains import gains_for_set
from dipbalance.pipeline.recordings import RecordingGroup, group_ip_trials
from dipbalance.pipeline.trials import simulate_to_file
from dipbalance.recordings_io import CONTROLS_LEGS, POSTSTROKE_LEGS, RecordingSource

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
PROJECT_FILES = ("Snakefile", "config", "workflow", "profiles")
CORES = "2"
SCALE_TARGET = "results/tables/human_comparison.csv"
POLL_S = 0.25
NOOP_RUNS = 3  # a no-op rerun varied by 1 s or more between runs on our machine; the median is reported
#: key -> (upper bound, aim or None), or (None, lower bound) for a measure that must reach a value.
#: Every other measure is reported without a goal.
GOALS = {
    # issue 20, ratios to floors of the same sitting
    "full_study_utilisation": (None, 0.90),
    "full_study_machine_busy": (None, 0.90),
    "ratio_trial_path_cpu_to_pool_floor": (1.1, None),
    "ratio_snakemake_cpu_per_job_to_trivial": (1.2, None),
    "speedup_1_to_2_cores_ratio": (None, 1.9),
    "speedup_median_ratio": (None, 1.9),
    "ratio_noop_to_trivial": (1.25, None),
    "gain_forkserver_share": (None, 0.10),
    "gain_reevaluation_share": (None, 0.10),
    "gain_reevaluation_1core_share": (None, 0.10),
    "sim_per_trial_s": (0.05, None),
    "analysis_per_trial_s": (0.05, None),
    "bytes_per_trial": (3_000_000, None),
    "paper_study_s": (120.0, 90.0),
    "paper_study_wall_per_trial_s": (0.05, None),
    "noop_s": (3.0, None),
    "paper_study_noop_s": (3.0, None),
    "scale_wall_s": (480.0, None),
    "scale_cost_ratio": (1.5, None),
    "recordings_78_s": (10.0, None),
    "recordings_fit_grid_per_group_s": (20.0, None),
}
LOG_TIME = re.compile(r"^\[(\w{3} \w{3} +\d+ \d\d:\d\d:\d\d \d{4})\]$")
LOG_START = re.compile(r"^(?:local)?rule (\w+):$")
LOG_END = re.compile(r"^Finished jobid: \d+(?: \(Rule: (\w+)\))?")


# ============================================================================ in process
def _median_time(fn, repeat: int) -> float:
    """Median wall time (s) of ``repeat`` calls of ``fn(i)``, ``i = 0 .. repeat - 1``."""
    ts = []
    for i in range(repeat):
        t = time.perf_counter()
        fn(i)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def bench_library(cfg: dict) -> dict:
    """Simulation and IP analysis per trial, in this process.

    Returns
    -------
    dict
        ``sim_per_trial_s``, ``analysis_per_trial_s``, ``analysis_per_trial_2_threads_s``, ``kernel``.
    """
    sim = cfg["simulation"]
    ps = PSet("table1", 1e6, 0.3, 0.9)
    body = body_from_config(ps.body_model, cfg["body_models"][ps.body_model])
    K = design(body, ps.alpha, ps.beta, cfg["controller"]["Q"]).K
    n = int(round(sim["fs"] * sim["duration"]))

    def one(k):
        w = motor_noise(trial_rng(sim["base_seed"], ps.id, k), n, ps.sigma_r, sim["sigma2"])
        return simulate_trial(body, K, w, sim["fs"], sim["angle_bound"])

    t_sim = _median_time(one, 20)
    trials = [one(k) for k in range(int(sim["trials"]))]
    cop = np.array([t["cop"] for t in trials])
    th = np.array([t["theta_f"] for t in trials])
    ips = IPSettings.from_config(cfg["analysis"])
    t_ip1 = _median_time(lambda _: estimate_ip(cop, th, sim["fs"], ips, workers=1), 3) / len(trials)
    t_ip2 = _median_time(lambda _: estimate_ip(cop, th, sim["fs"], ips, workers=2), 3) / len(trials)
    return {
        "sim_per_trial_s": t_sim,
        "analysis_per_trial_s": t_ip1,
        "analysis_per_trial_2_threads_s": t_ip2,
        "kernel": KERNEL,
    }


def bench_recordings(tmp: Path) -> dict:
    """Reading and analysing the 78 shipped post-stroke recordings (3 groups, 156 leg-records; median of 3),
    and the 24,192-cell three-parameter grid of one group's closed form (median over the 3 groups).

    Returns
    -------
    dict
        ``recordings_78_s``, ``recordings_fit_grid_per_group_s``.
    """
    d = ROOT / "config/recordings/poststroke"
    meta = json.loads((d / "groups.json").read_text())
    post, ctrl = RecordingSource("parquet", POSTSTROKE_LEGS), RecordingSource("parquet", CONTROLS_LEGS)
    groups = [
        RecordingGroup("paretic", str(d / "poststroke.csv"), post, ("paretic",)),
        RecordingGroup("nonparetic", str(d / "poststroke.csv"), post, ("non-paretic",)),
        RecordingGroup("controls", str(d / "controls.csv"), ctrl, ("dominant", "non-dominant")),
    ]
    st = RecordingSettings()
    t_read = _median_time(lambda _: [group_ip_trials(g, st, tmp / f"{g.name}.parquet") for g in groups], 3)

    def grid(i):
        m = meta[groups[i].name]
        body = body_from_anthropometry(m["mean_mass_kg"], m["mean_height_m"])
        grid_curves(body, st.centers(), st.com_height_factor * m["mean_height_m"])

    return {"recordings_78_s": t_read, "recordings_fit_grid_per_group_s": _median_time(grid, 3)}


def bench_trial_job(cfg: dict, tmp: Path) -> dict:
    """One trial job as rule simulate runs it (``simulate_to_file`` in this process), median of 20.

    Returns
    -------
    dict
        ``trial_job_wall_s`` and ``bytes_per_trial`` (median size of the 20 files).
    """
    ps = PSet("table1", 1e6, 0.3, 0.9)
    gains = tmp / "gains.json"
    gains_for_set(ps.as_dict(), cfg["body_models"][ps.body_model], cfg["controller"]["Q"], gains)
    outs = [tmp / f"trial_{k:02d}.parquet" for k in range(20)]
    t = _median_time(lambda k: simulate_to_file(gains, k, cfg["simulation"], outs[k]), len(outs))
    return {"trial_job_wall_s": t, "bytes_per_trial": int(statistics.median(p.stat().st_size for p in outs))}


# ============================================================================ running Snakemake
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
    """Poll a child until it exits, without reaping it; return its own CPU time and peak RSS (kB).

    The CPU time is read once more from the zombie, so it is the final one.
    """
    own, hwm = None, 0
    while os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None:
        hwm = max(hwm, _vm_hwm_kb(pid))
        own = _own_cpu_s(pid) or own
        time.sleep(POLL_S)
    return _own_cpu_s(pid) or own, hwm


PR_SET_CHILD_SUBREAPER = 36  # prctl(2), Linux


def _adopt_orphans() -> bool:
    """Make this process the subreaper of its descendants (Linux), so that a process Snakemake
    started and left to exit after it (the rule-script forkserver, dipbalance/pipeline/runner.py,
    with the CPU of every rule script) is reaped here and counted in RUSAGE_CHILDREN."""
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


def _cpu_times(cpus: set | None = None) -> tuple[float, float, float]:
    """(busy, steal, total) jiffies since boot of the CPUs ``cpus``, all of them if None (/proc/stat).
    Busy is all but idle and iowait, steal included; steal is the time the hypervisor ran another guest
    while this one had work (the share of it is ``steal_share``: wall time that no process here was given)."""
    rows = [ln.split() for ln in Path("/proc/stat").read_text().splitlines() if re.match(r"cpu\d+ ", ln)]
    busy = steal = total = 0.0
    for r in rows:
        if cpus is None or int(r[0][3:]) in cpus:
            v = [float(x) for x in r[1:]]
            busy, steal, total = busy + sum(v) - v[3] - v[4], steal + v[7], total + sum(v)
    return busy, steal, total


def _machine_times() -> tuple[float, float]:
    """(busy, total) jiffies of all CPUs since boot (/proc/stat: idle and iowait are not busy)."""
    busy, _, total = _cpu_times()
    return busy, total


def _steal_share(before: tuple, after: tuple) -> float | None:
    """The share of the CPUs' time stolen between two :func:`_cpu_times` readings."""
    total = after[2] - before[2]
    return (after[1] - before[1]) / total if total else None


def run_snakemake(wd: Path, *args: str, env_extra: dict | None = None, cpus: set | None = None) -> dict:
    """Run ``python -m snakemake ARGS`` in ``wd`` (with ``env_extra`` added to the environment; on the CPUs
    ``cpus`` only, if given, it and every process it starts) and measure it.

    Returns
    -------
    dict
        ``wall_s``; ``machine_busy`` (the share of all the machine's CPU time that was not idle
        meanwhile: also the kernel's writeback of the trial files, and any other load); ``steal_share``
        (the share of the time of the CPUs it ran on, ``cpus`` or all, that the hypervisor gave to another
        guest: :func:`_cpu_times`); ``cpu_s``
        (Snakemake and every process it started, children rusage; those
        that outlive it, such as the rule-script forkserver, are adopted and reaped here);
        ``own_cpu_s`` (Snakemake's process alone); ``peak_rss_mb`` (its VmHWM, or else the
        children's ru_maxrss, the largest of any process this benchmark waited for); ``log`` (the
        run's log).
    """
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", ""))
    env.update(env_extra or {})
    logs = wd / ".snakemake/log"
    before_logs = set(logs.glob("*.log")) if logs.is_dir() else set()
    _adopt_orphans()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    busy0, total0 = _machine_times()
    used0 = _cpu_times(cpus)
    t = time.perf_counter()
    pin = (lambda: os.sched_setaffinity(0, cpus)) if cpus else None
    with open(wd / "bench_snakemake.out", "w") as out:
        p = subprocess.Popen(
            [sys.executable, "-m", "snakemake", *args],
            cwd=wd,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            preexec_fn=pin,
        )
        own, hwm = _watch(p.pid)
        p.wait()
    wall = time.perf_counter() - t
    busy1, total1 = _machine_times()
    steal = _steal_share(used0, _cpu_times(cpus))
    _reap_orphans()
    if p.returncode:
        tail = "\n".join((wd / "bench_snakemake.out").read_text().splitlines()[-25:])
        raise RuntimeError(f"snakemake {' '.join(args)} failed in {wd} (exit {p.returncode}):\n{tail}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    new_logs = sorted(set(logs.glob("*.log")) - before_logs)
    peak_kb = hwm or after.ru_maxrss
    return {
        "wall_s": wall,
        "machine_busy": (busy1 - busy0) / (total1 - total0),
        "steal_share": steal,
        "cpu_s": cpu,
        "own_cpu_s": own,
        "peak_rss_mb": peak_kb / 1024,
        "log": new_logs[-1] if new_logs else None,
    }


def parse_log(path: Path | None) -> dict:
    """Jobs of one Snakemake run from its log.

    Returns
    -------
    dict
        ``jobs`` (``Finished jobid`` lines), ``by_rule`` (finished jobs per rule), ``simulate_phase_s``
        (from the timestamp before the first simulate job's start to the one before the last simulate
        job's ``Finished`` line; 1-s resolution; None without simulate jobs) and ``jobs_span_s`` (from
        the first timestamp, before the first job, to the last; 1-s resolution).
    """
    if path is None:
        return {"jobs": None, "by_rule": {}, "simulate_phase_s": None, "jobs_span_s": None}
    stamp = first = last = start = None
    jobs, by_rule = 0, {}
    for line in path.read_text(errors="replace").splitlines():
        line = line.strip()
        if m := LOG_TIME.match(line):
            stamp = datetime.strptime(m.group(1), "%a %b %d %H:%M:%S %Y")
            start = start or stamp
        elif (m := LOG_START.match(line)) and m.group(1) == "simulate" and first is None:
            first = stamp
        elif m := LOG_END.match(line):
            jobs += 1
            by_rule[m.group(1)] = by_rule.get(m.group(1), 0) + 1
            if m.group(1) == "simulate":
                last = stamp
    phase = (last - first).total_seconds() if first and last else None
    span = (stamp - start).total_seconds() if start and stamp else None
    return {"jobs": jobs, "by_rule": by_rule, "simulate_phase_s": phase, "jobs_span_s": span}


def copy_project(src: Path, dst: Path) -> Path:
    """Copy the workflow (Snakefile, config/, workflow/, profiles/) of ``src`` to a new ``dst``."""
    dst.mkdir(parents=True)
    for name in PROJECT_FILES:
        (shutil.copytree if (src / name).is_dir() else shutil.copy2)(src / name, dst / name)
    return dst


def count_trials(wd: Path) -> int:
    return sum(1 for _ in (wd / "results/sim").rglob("trial_*.parquet"))


# ============================================================================ default study
def study_measures(prefix: str, run: dict, trials: int, log: dict | None = None) -> dict:
    """The measures of one study run (keys prefixed with ``prefix``, except the per-trial ones); ``log``:
    the run's :func:`parse_log`, if already read."""
    log = log or parse_log(run["log"])
    jobs, phase = log["jobs"], log["simulate_phase_s"]
    n_sim = log["by_rule"].get("simulate", 0)
    return {
        f"{prefix}_s": run["wall_s"],
        f"{prefix}_cpu_s": run["cpu_s"],
        f"{prefix}_snakemake_cpu_s": run["own_cpu_s"],
        f"{prefix}_jobs": jobs,
        f"{prefix}_jobs_by_rule": log["by_rule"],
        f"{prefix}_trials": trials,
        f"{prefix}_snakemake_cpu_per_job_s": run["own_cpu_s"] / jobs if jobs and run["own_cpu_s"] else None,
        f"{prefix}_wall_per_trial_s": run["wall_s"] / trials if trials else None,
        f"{prefix}_simulate_phase_s": phase,
        f"{prefix}_simulate_phase_per_trial_s": phase / n_sim if phase is not None and n_sim else None,
        f"{prefix}_peak_rss_mb": run["peak_rss_mb"],
    }


def edit_one_sweep(cfg: dict) -> tuple[dict, int]:
    """The config with the first beta of its first grid sweep changed; and how many sets that adds."""
    new = json.loads(json.dumps(cfg))
    name = next(k for k, sw in new["sweeps"].items() if "beta" in sw)
    new["sweeps"][name]["beta"][0] = round(new["sweeps"][name]["beta"][0] * 1.2, 6)
    old_ids = {p.id for p in expand_sweeps(cfg["sweeps"], cfg["body_models"])}
    added = [p for p in expand_sweeps(new["sweeps"], new["body_models"]) if p.id not in old_ids]
    return new, len(added)


def sweep_edit_measures(wd: Path, config: str | None, targets: list[str]) -> dict:
    """The rerun of a finished study in ``wd`` after one sweep edit (one beta of the first grid sweep)."""
    cfg = yaml.safe_load((wd / (config or "config/config.yaml")).read_text())
    edited, added = edit_one_sweep(cfg)
    (wd / "edited.yaml").write_text(yaml.safe_dump(edited, sort_keys=False))
    edit = run_snakemake(wd, *targets, "--cores", CORES, "--configfile", "edited.yaml")
    log = parse_log(edit["log"])
    return {
        "sweep_edit_rerun_s": edit["wall_s"],
        "sweep_edit_new_sets": added,
        "sweep_edit_jobs": log["jobs"],
        "sweep_edit_jobs_by_rule": log["by_rule"],
    }


def bench_study(project: Path, tmp: Path, config: str | None, targets: list[str]) -> dict:
    """A study from empty, a no-op rerun and the rerun after one sweep edit: the smoke-test path
    (``--study-config``, ``--study-target``); the default study is :func:`bench_execution`."""
    wd = copy_project(project, tmp / "study")
    cfg_args = ["--configfile", config] if config else []
    full = run_snakemake(wd, *targets, "--cores", CORES, *cfg_args)
    res = study_measures("full_study", full, count_trials(wd))  # trials counted before any later run
    res["wall_per_trial_job_s"] = res.pop("full_study_wall_per_trial_s")
    res.update(noop_measures("noop", wd, *targets, "--cores", CORES, *cfg_args))
    res.update(sweep_edit_measures(wd, config, targets))
    res["full_study_variant"] = f"config {config or 'config/config.yaml'}, targets {targets or 'all'}"
    return res


def paper_scope(cfg: dict) -> dict:
    """The default config reduced to the paper's study (issue 11's scope): no co-spectral estimator,
    no delay study, only the human group of the paper's comparisons."""
    new = json.loads(json.dumps(cfg))
    new["analysis"].setdefault("spectral", {})["enabled"] = False
    new.pop("delay_study", None)
    hd = new["human_data"]
    if isinstance(hd, dict):
        keep = new["comparison"].get("human_group") or "boehm2019_young"
        new["human_data"] = {keep: hd[keep]}
    return new


def bench_paper_study(project: Path, tmp: Path) -> dict:
    """The paper's study (:func:`paper_scope`) from empty, in its own copy: the 120-s goal of issue 11."""
    wd = copy_project(project, tmp / "paper")
    cfg = yaml.safe_load((wd / "config/config.yaml").read_text())
    (wd / "paper.yaml").write_text(yaml.safe_dump(paper_scope(cfg), sort_keys=False))
    run = run_snakemake(wd, "--cores", CORES, "--configfile", "paper.yaml")
    res = study_measures("paper_study", run, count_trials(wd))
    res.update(noop_measures("paper_study_noop", wd, "--cores", CORES, "--configfile", "paper.yaml"))
    return res


def noop_measures(key: str, wd: Path, *args: str, env_extra: dict | None = None) -> dict:
    """``NOOP_RUNS`` no-op reruns: ``key + '_s'`` their median wall time, ``key + '_runs_s'`` each.

    They start after ``os.sync()``: a study has just written 4-6 GB of trial files, and the
    kernel's writeback of them would otherwise land in the no-ops (it made them 1-2 s slower and
    varied by as much)."""
    os.sync()
    walls = [run_snakemake(wd, *args, env_extra=env_extra)["wall_s"] for _ in range(NOOP_RUNS)]
    return {f"{key}_s": statistics.median(walls), f"{key}_runs_s": walls}


# ============================================================================ execution (issue 20)
#: The workarounds measured side by side (dipbalance/pipeline/workarounds.py): the study without each, on
#: 2 cores and (REEVALUATION_1CORE) on one. sigterm, a fix of a hang, was measured in two sittings to
#: cost nothing (docs/speed.md) and is not rerun here.
WITHOUT = ("forkserver", "reevaluation", "gc")
#: The logs of the pooled jobs that floor (a) does again (it reads the study's gains files).
POOLED_LOGS = ("simulate", "ip", "spectral")


def trial_path_cpu_s(wd: Path) -> float:
    """CPU time of the study's jobs that floor (a) does again (:data:`POOLED_LOGS`): the ``cpu_s:`` lines
    their logs end with (dipbalance.io.logged)."""
    total = 0.0
    for d in POOLED_LOGS:
        for log in (wd / "logs" / d).rglob("*.log"):
            for line in reversed(log.read_text().splitlines()):
                if line.startswith("cpu_s: "):
                    total += float(line.split()[1])
                    break
    return total


def _ratio(a, b):
    return a / b if a is not None and b else None


def _study_run(project: Path, tmp: Path, name: str, cores: str, env: dict | None = None) -> tuple[Path, dict]:
    """The default study from empty in a new copy, with ``--cores cores`` on that many CPUs."""
    wd = copy_project(project, tmp / name)
    return wd, run_snakemake(wd, "--cores", cores, env_extra=env, cpus=set(range(int(cores))))


def bench_floors(wd: Path, log: dict, tmp: Path) -> dict:
    """Floor (a), the trial path in a plain process pool, and floor (b), a trivial Snakefile of the study's
    shape (first run, no-op), next to the finished study in ``wd`` (``log``: its run's :func:`parse_log`)."""
    cfg = _study_config(wd)
    pool = study_pool_floor(wd, tmp, int(CORES))
    shape = trivial_workflow(log["by_rule"], int(cfg["simulation"]["trials"]))
    twd = tmp / "floor_trivial"
    write_trivial_snakefile(twd, **shape)
    targs = ("--cores", CORES, "--scheduler", "greedy", "--force-use-threads")
    first = run_snakemake(twd, *targs)
    tjobs = parse_log(first["log"])["jobs"]
    noop = noop_measures("trivial_noop", twd, *targs)
    return {
        "floor_pool_s": pool["wall_s"],
        "floor_pool_cpu_s": pool["cpu_s"],
        "floor_pool_utilisation": pool["cpu_s"] / (pool["wall_s"] * int(CORES)),
        "floor_pool_steal_share": pool["steal_share"],
        "floor_trivial_jobs": tjobs,
        "floor_trivial_s": first["wall_s"],
        "floor_trivial_cpu_per_job_s": _ratio(first["own_cpu_s"], tjobs),
        **noop,
    }


def _study_config(wd: Path) -> dict:
    return check_config(yaml.safe_load((wd / "config/config.yaml").read_text()), SCHEMA, base_dir=str(wd)).config


def study_pool_floor(wd: Path, tmp: Path, cores: int, cpus: set | None = None) -> dict:
    """Floor (a) of the finished study in ``wd`` with ``cores`` workers; with ``cpus``, this process and its
    workers pinned to them (as the one-CPU study is: the same computation's own speedup, against which the
    study's is read). Its ~5 GB of trial files are removed afterwards. Returns :func:`floors.pool_floor`'s
    measures and ``steal_share`` (of the CPUs it ran on, as :func:`run_snakemake`)."""
    cfg = _study_config(wd)
    before = os.sched_getaffinity(0)
    if cpus:
        os.sched_setaffinity(0, cpus)
    try:
        t0 = _cpu_times(cpus)
        res = pool_floor(study_sets(wd), cfg["simulation"], cfg["analysis"], tmp / "floor_pool", cores)
        return {**res, "steal_share": _steal_share(t0, _cpu_times(cpus))}
    finally:
        os.sched_setaffinity(0, before)
        shutil.rmtree(tmp / "floor_pool", ignore_errors=True)


def bench_execution(project: Path, tmp: Path, side_by_side: bool = True) -> dict:
    """The full default study on 2 cores and on 1, its no-op, the two floors, and the study without each
    workaround, all in this sitting; the ratios issue 20 asks for. ``side_by_side=False`` (``--floors-only``)
    stops after the floors: the study, its no-op and the two floors (~7 min)."""
    wd, run = _study_run(project, tmp, "study", CORES)
    log = parse_log(run["log"])
    res = study_measures("full_study", run, count_trials(wd), log)
    res["wall_per_trial_job_s"] = res.pop("full_study_wall_per_trial_s")
    res["full_study_utilisation"] = run["cpu_s"] / (run["wall_s"] * int(CORES))
    res["full_study_machine_busy"] = run["machine_busy"]
    res["full_study_steal_share"] = run["steal_share"]
    res["full_study_utilisation_jobs"] = _ratio(run["cpu_s"], (log["jobs_span_s"] or 0) * int(CORES))
    res["trial_path_cpu_s"] = trial_path_cpu_s(wd)
    res.update(noop_measures("noop", wd, "--cores", CORES))
    # make reproduce's second step: Snakemake's HTML report of the finished study
    res["report_html_s"] = run_snakemake(wd, "--cores", "1", "--report", "results/report.html")["wall_s"]
    res.update(bench_floors(wd, log, tmp))
    res["ratio_study_to_pool_floor"] = _ratio(res["full_study_s"], res["floor_pool_s"])
    res["ratio_trial_path_cpu_to_pool_floor"] = _ratio(res["trial_path_cpu_s"], res["floor_pool_cpu_s"])
    res["ratio_snakemake_cpu_per_job_to_trivial"] = _ratio(
        res["full_study_snakemake_cpu_per_job_s"], res["floor_trivial_cpu_per_job_s"]
    )
    res["ratio_noop_to_trivial"] = _ratio(res["noop_s"], res["trivial_noop_s"])
    if not side_by_side:
        return res
    for name in WITHOUT:
        env = {"DIPBALANCE_WITHOUT": name}
        res.update(noop_measures(f"noop_without_{name}", wd, "--cores", CORES, env_extra=env))
        _, other = _study_run(project, tmp, f"without_{name}", CORES, env)
        res[f"without_{name}_s"] = other["wall_s"]
        res[f"without_{name}_cpu_s"] = other["cpu_s"]
        jobs = parse_log(other["log"])["jobs"]
        res[f"without_{name}_snakemake_cpu_per_job_s"] = _ratio(other["own_cpu_s"], jobs)
        res[f"gain_{name}_share"] = _ratio(other["wall_s"] - run["wall_s"], other["wall_s"])
        res[f"gain_{name}_noop_share"] = _ratio(
            res[f"noop_without_{name}_s"] - res["noop_s"], res[f"noop_without_{name}_s"]
        )
        shutil.rmtree(tmp / f"without_{name}")
    one_wd, one = _study_run(project, tmp, "study_1core", "1")
    res["full_study_1core_s"] = one["wall_s"]
    res["full_study_1core_cpu_s"] = one["cpu_s"]
    res["full_study_1core_utilisation"] = one["cpu_s"] / one["wall_s"]
    res["full_study_1core_machine_busy"] = one["machine_busy"]
    res["full_study_1core_steal_share"] = one["steal_share"]
    res["speedup_1_to_2_cores_ratio"] = _ratio(one["wall_s"], run["wall_s"])
    res["full_study_cpu_2_to_1_core_ratio"] = _ratio(run["cpu_s"], one["cpu_s"])
    pool1 = study_pool_floor(wd, tmp, 1, cpus={0})
    res["floor_pool_1core_s"] = pool1["wall_s"]
    res["floor_pool_1core_cpu_s"] = pool1["cpu_s"]
    res["floor_pool_1core_steal_share"] = pool1["steal_share"]
    res["floor_speedup_1_to_2_cores_ratio"] = _ratio(pool1["wall_s"], res["floor_pool_s"])
    res["floor_pool_cpu_2_to_1_core_ratio"] = _ratio(res["floor_pool_cpu_s"], pool1["cpu_s"])
    res["ratio_speedup_to_floor_speedup"] = _ratio(
        res["speedup_1_to_2_cores_ratio"], res["floor_speedup_1_to_2_cores_ratio"]
    )
    shutil.rmtree(one_wd)
    wd1, other = _study_run(
        project, tmp, "study_1core_without_reevaluation", "1", {"DIPBALANCE_WITHOUT": "reevaluation"}
    )
    res["without_reevaluation_1core_s"] = other["wall_s"]
    res["gain_reevaluation_1core_share"] = _ratio(other["wall_s"] - one["wall_s"], other["wall_s"])
    shutil.rmtree(wd1)
    return res


def _unstolen(run: dict) -> float:
    """The wall time of a run that the hypervisor left to its CPUs: wall x (1 - its steal share)."""
    return run["wall_s"] * (1 - (run["steal_share"] or 0.0))


def bench_speedup(project: Path, tmp: Path, rounds: int) -> dict:
    """The 1 -> 2 core speedup, settled over ``rounds`` rounds (``--speedup N``): in each, the study from empty
    on 2 cores and pinned to one CPU, and floor (a) with 2 workers and pinned to one CPU; round 0 in the
    order study 2, study 1, floor 2, floor 1 and every other round reversed (ABBA), so that a drift of
    the machine's speed falls on both sides. Returns each round's speedups and steal shares, and their
    medians: the study's speedup, the plain pool's, their ratio, and the study's speedup of the CPU time
    the hypervisor left (:func:`_unstolen`: wall x (1 - steal share), 1 CPU over 2)."""
    rows = {k: [] for k in ("study_2", "study_1", "floor_2", "floor_1")}
    gains_wd = None

    def study(cores):
        nonlocal gains_wd
        wd, r = _study_run(project, tmp, f"speedup_study_{cores}_{len(rows['study_' + cores])}", cores)
        rows["study_" + cores].append(r)
        if gains_wd is None:
            gains_wd = wd  # the floor simulates from this study's gains
        else:
            shutil.rmtree(wd)

    def floor(cores):
        rows[f"floor_{cores}"].append(study_pool_floor(gains_wd, tmp, int(cores), cpus=set(range(int(cores)))))

    steps = (lambda: study(CORES), lambda: study("1"), lambda: floor(CORES), lambda: floor("1"))
    for r in range(rounds):
        for step in steps if r % 2 == 0 else steps[::-1]:
            step()
    s2, s1, f2, f1 = (rows[k] for k in ("study_2", "study_1", "floor_2", "floor_1"))
    speedup = [a["wall_s"] / b["wall_s"] for a, b in zip(s1, s2)]
    floor_speedup = [a["wall_s"] / b["wall_s"] for a, b in zip(f1, f2)]
    unstolen = [_unstolen(a) / _unstolen(b) for a, b in zip(s1, s2)]
    med = statistics.median
    return {
        "speedup_rounds": rounds,
        "speedup_study_2_cores_s": [r["wall_s"] for r in s2],
        "speedup_study_1_core_s": [r["wall_s"] for r in s1],
        "speedup_floor_2_cores_s": [r["wall_s"] for r in f2],
        "speedup_floor_1_core_s": [r["wall_s"] for r in f1],
        "speedup_study_2_cores_steal": [r["steal_share"] for r in s2],
        "speedup_study_1_core_steal": [r["steal_share"] for r in s1],
        "speedup_floor_2_cores_steal": [r["steal_share"] for r in f2],
        "speedup_floor_1_core_steal": [r["steal_share"] for r in f1],
        "speedup_study_cpu_2_to_1_core": [a["cpu_s"] / b["cpu_s"] for a, b in zip(s2, s1)],
        "speedup_floor_cpu_2_to_1_core": [a["cpu_s"] / b["cpu_s"] for a, b in zip(f2, f1)],
        "speedup_each_ratio": speedup,
        "floor_speedup_each_ratio": floor_speedup,
        "speedup_median_ratio": med(speedup),
        "floor_speedup_median_ratio": med(floor_speedup),
        "ratio_speedup_to_floor_speedup_median": med(a / b for a, b in zip(speedup, floor_speedup)),
        "speedup_of_unstolen_time_median_ratio": med(unstolen),
    }


# ============================================================================ scale sweep
def _sig3(v: float) -> float:
    return float(f"{v:.3g}")


def scale_sweep(n_sets: int | None = None) -> dict:
    """The scale sweep: 10 beta x 25 sigma_r at alpha 1e6, table1.

    ``n_sets`` (smoke tests) keeps that many sets spread evenly over the grid, as a ``points`` sweep.
    """
    betas = [_sig3(v) for v in np.geomspace(0.1, 2.0, 10)]
    sigmas = [_sig3(v) for v in np.geomspace(0.3, 3.0, 25)]
    grid = list(itertools.product(betas, sigmas))
    if n_sets is None or n_sets >= len(grid):
        return {"body_model": "table1", "alpha": [1.0e6], "beta": betas, "sigma_r": sigmas}
    idx = np.unique(np.linspace(0, len(grid) - 1, max(1, n_sets)).round().astype(int))
    return {
        "body_model": "table1",
        "points": [{"alpha": 1.0e6, "beta": grid[i][0], "sigma_r": grid[i][1]} for i in idx],
    }


def bench_scale(project: Path, tmp: Path, n_sets: int | None, trials: int | None) -> dict:
    """The scale sweep up to its tables, in a temporary copy, with a generated config.

    The config is config/config.yaml with ``sweeps`` replaced by the one scale sweep
    (and ``simulation.trials`` by ``trials`` if given).
    """
    wd = copy_project(project, tmp / "scale")
    cfg = yaml.safe_load((wd / "config/config.yaml").read_text())
    cfg["sweeps"] = {"scale": scale_sweep(n_sets)}
    if trials:
        cfg["simulation"]["trials"] = int(trials)
    (wd / "scale.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    run = run_snakemake(wd, SCALE_TARGET, "--cores", CORES, "--configfile", "scale.yaml")
    n_trials = count_trials(wd)
    res = {"scale_sets": len(expand_sweeps(cfg["sweeps"], cfg["body_models"])), "scale_wall_s": run["wall_s"]}
    res.update((k, v) for k, v in study_measures("scale", run, n_trials).items() if k != "scale_s")
    res["scale_cpu_per_trial_s"] = run["cpu_s"] / n_trials if n_trials else None
    return res


def add_scale_ratio(res: dict, ref: dict | None, source: str) -> None:
    """``scale_cost_ratio`` = (scale wall / scale trials) / (default wall / default trials), and the same
    for the simulate phases alone (``scale_simulate_phase_cost_ratio``), against the default study ``ref``."""
    ref = ref or {}
    res["scale_reference"] = source
    if ref.get("full_study_s") and ref.get("full_study_trials") and res.get("scale_wall_per_trial_s"):
        res["scale_cost_ratio"] = res["scale_wall_per_trial_s"] / (ref["full_study_s"] / ref["full_study_trials"])
    else:
        res["scale_cost_ratio"] = None
        res["scale_reference"] = f"{source}: no default-study numbers, ratio not computed"
    a, b = res.get("scale_simulate_phase_per_trial_s"), ref.get("full_study_simulate_phase_per_trial_s")
    res["scale_simulate_phase_cost_ratio"] = a / b if a and b else None


def stored_reference(path: Path) -> tuple[dict | None, str]:
    """The default-study numbers of an existing bench.json, and a sentence saying where they come from."""
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return None, f"no readable {path}"
    when = old.get("measured_at", "unknown time")
    variant = f", {old['full_study_variant']}" if old.get("full_study_variant") else ""
    return old, f"default study read from {path} (measured {when}{variant}), not run now"


# ============================================================================ report
def _unit(key: str) -> str:
    if key.startswith("bytes"):
        return " B"
    if key.endswith("ratio") or key.startswith("ratio_"):
        return " x"
    if key.endswith(("_share", "_utilisation", "_busy")):
        return ""
    return {"_s": " s", "mb": " MB"}.get(key[-2:], "")


def _fmt(key: str, v) -> str:
    """A measure's value with its unit."""
    digits = {" s": ".3f", " x": ".2f", " MB": ",.0f"}.get(_unit(key), ".3f" if isinstance(v, float) else ",")
    return f"{v:{digits}}{_unit(key)}"


def goal_status(key: str, v) -> tuple[str, str, bool | None]:
    """Goal text, verdict text and verdict of one measure ('' and None without a goal)."""
    if key not in GOALS or v is None:
        return "", "", None
    bound, aim = GOALS[key]
    unit = _unit(key)
    if bound is None:  # a lower bound
        met = v >= aim
        return f"≥ {aim:g}{unit}", "yes" if met else "NO", bool(met)
    num = "{:,}".format if isinstance(bound, int) else "{:g}".format
    text = f"≤ {num(bound)}{unit}" + (f", aim {num(aim)}{unit}" if aim is not None else "")
    met = v <= bound
    verdict = "yes" if met else "NO"
    if met and aim is not None:
        verdict += " (aim met)" if v <= aim else " (aim not met)"
    return text, verdict, bool(met)


def print_table(res: dict) -> dict:
    """Print every scalar measure with its goal and verdict; return ``{key: met}`` for those with a goal."""
    verdicts = {}
    print(f"{'measure':<40}{'value':>14}  {'goal':<22}{'met'}")
    for k, v in res.items():
        if isinstance(v, list) and v and all(isinstance(x, float) for x in v):  # one value per round
            print(f"{k:<40}  {', '.join(_fmt(k, x) for x in v)}")
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        goal, verdict, met = goal_status(k, v)
        print(f"{k:<40}{_fmt(k, v):>14}  {goal:<22}{verdict}")
        if met is not None:
            verdicts[k] = met
    for k in ("kernel", "full_study_variant", "scale_reference"):
        if res.get(k):
            print(f"{k}: {res[k]}")
    return verdicts


# ============================================================================ main
def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip every Snakemake run")
    ap.add_argument("--scale", action="store_true", help="also run the 250-set scale sweep (~8 min)")
    ap.add_argument("--paper", action="store_true", help="also run the paper's study alone (issue 11's scope)")
    ap.add_argument("--floors-only", action="store_true", help="the study, its no-op and the floors only (~7 min)")
    ap.add_argument(
        "--scale-only",
        action="store_true",
        help="run only the scale sweep; compare with the default study in --out, and update it",
    )
    ap.add_argument(
        "--speedup",
        type=int,
        metavar="N",
        default=0,
        help="run only N rounds of the 1 -> 2 core speedup of the study and of floor (a), ABBA (~9 min a round)",
    )
    ap.add_argument("--out", default=str(ROOT / "results/bench.json"))
    hidden = argparse.SUPPRESS  # smoke tests of the Snakemake code paths on a small study
    ap.add_argument("--project", default=str(ROOT), help=hidden)  # the checkout whose workflow is copied
    ap.add_argument("--scale-sets", type=int, default=None, help=hidden)
    ap.add_argument("--trials", type=int, default=None, help=hidden)  # trials per set of the scale sweep
    ap.add_argument("--study-config", default=None, help=hidden)  # default study: config (project-relative)
    ap.add_argument("--study-target", nargs="*", default=[], help=hidden)  # default study: targets
    return ap.parse_args(argv)


def measure(a, cfg: dict, tmp: Path, old: tuple[dict | None, str]) -> dict:
    """Run the measures that ``a`` asks for; return them in report order."""
    res = {}
    project = Path(a.project).resolve()
    if a.speedup:
        return bench_speedup(project, tmp, a.speedup)
    if not a.scale_only:
        res.update(bench_library(cfg))
        res.update(bench_trial_job(cfg, tmp))
        res.update(bench_recordings(tmp))
    if a.quick:
        return res
    if not a.scale_only:
        if a.paper:
            res.update(bench_paper_study(project, tmp))
        if a.study_config or a.study_target:
            res.update(bench_study(project, tmp, a.study_config, a.study_target))
        else:
            res.update(bench_execution(project, tmp, side_by_side=not a.floors_only))
            res.update(sweep_edit_measures(tmp / "study", None, []))
    if a.scale or a.scale_only:
        res.update(bench_scale(project, tmp, a.scale_sets, a.trials))
        ref = (res, "default study of this run") if not a.scale_only else old
        add_scale_ratio(res, *ref)
    return res


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.speedup and (a.scale_only or a.quick):
        sys.exit("--speedup runs only the speedup: not with --scale-only or --quick")
    if a.quick and (a.scale or a.scale_only):
        print("--quick skips every Snakemake run, the scale sweep too")
    out = Path(a.out)
    old = stored_reference(out)
    cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    started = datetime.now().isoformat(timespec="seconds")
    machine = {
        "cpus": os.cpu_count(),
        "load_avg_1min_at_start": os.getloadavg()[0],
        "python": platform.python_version(),
        "platform": platform.platform(),
    }
    with tempfile.TemporaryDirectory(prefix="dipbalance-bench-") as tmp:
        res = measure(a, cfg, Path(tmp), old)
    verdicts = print_table(res)
    if (a.scale_only or a.speedup) and old[0]:  # keep the default-study numbers next to the new ones
        tag = "scale" if a.scale_only else "speedup"
        res = {**old[0], **res, f"{tag}_measured_at": started, f"{tag}_machine": machine}
    else:
        res.update(measured_at=started, machine=machine)
    res.update(goals={k: list(v) for k, v in GOALS.items()}, goals_met={**res.get("goals_met", {}), **verdicts})
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2, default=str) + "\n")
    print(f"written: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
