"""Benchmark (``make bench``): where the time of a study goes, on this machine, against floors of the same sitting.

Prints a table (each measure, its goal, whether it is met) and writes ``results/bench.json`` (every key: the
dataclasses of ``bench/results.py``). Not part of the tests. Every Snakemake run is ``python -m snakemake`` in a
temporary copy of Snakefile, config/, workflow/, profiles/ (the profile's ``--executor warm``), from an empty
``results/`` unless it is a no-op; a study from empty is pinned to CPUs 0-1. CPU is that of the process and
of every process it started (children rusage; the warm workers' forkserver, which outlives Snakemake, is
adopted and reaped); Snakemake's own CPU is its process's (``/proc/PID/stat``); ``steal_share`` is the share
of the CPUs' time the hypervisor gave to another guest meanwhile (``/proc/stat``). ``STUDY_ARGS`` below stands
for the study's arguments: none for the default study, ``--configfile config/test/tiny.yaml`` with
``--study tiny`` (:data:`STUDIES`).

In process (``micro``; ``bench/micro.py``, also with ``--quick``):

- ``sim_per_trial_s``: one trial of the default config (seeded noise, compiled step loop), median of 20;
- ``analysis_per_trial_s``, ``analysis_per_trial_2_threads_s``: ``estimate_ip`` of 40 trials with 1 and 2
  workers, median of 3, over 40;
- ``trial_job_wall_s``, ``bytes_per_trial``: ``simulate_to_file`` (rule simulate's call), median of 20, and the
  median size of its Parquet files;
- ``recordings_78_s``, ``recordings_fit_grid_per_group_s``: ``group_ip_trials`` of the 3 shipped post-stroke
  groups (median of 3), one group's ``grid_curves`` (median of the 3);
- ``cli_ip_help_s``, ``import_numpy_scipy_signal_s``, ``ratio_cli_start_to_numpy_scipy``: ``python -m dipbalance
  ip --help`` and ``python -c "import numpy, scipy.signal"``, in turns, median of 9 each, and their ratio (goal:
  at most 2).

The study (``study``): ``snakemake STUDY_ARGS --cores 2 --warm-trace TRACE`` from empty (the trace: one small
pickle per job, written by Snakemake's process; the side-by-side runs are not traced): ``full_study_s`` (wall),
``_cpu_s``, ``_snakemake_cpu_s``, ``_jobs`` (``Finished jobid`` lines of its log), ``_trials`` (trial files),
``_utilisation`` = CPU / (wall x 2), ``_steal_share``, ``_snakemake_cpu_per_job_s``, its peak RSS;
``trial_path_cpu_s``: the ``cpu_s:`` lines of its simulate, ip and spectral job logs; ``noop_s``:
``snakemake STUDY_ARGS --cores 2`` on the finished study, median of 3 (after ``os.sync()``).

Floors (``floors``; ``bench/floors.py``), then ``ratios`` (``ratio_study_to_pool_floor``,
``ratio_trial_path_cpu_to_pool_floor``, ``ratio_noop_to_trivial``, ``ratio_snakemake_cpu_per_job_to_trivial``,
``ratio_study_to_replay_floor`` and the same of the CPU):

- (a) ``floor_pool_*``: ``pool_floor``, the study's trials and IP from its gains files in a
  ``ProcessPoolExecutor(2)`` in this process;
- (b) ``floor_trivial_*``, ``trivial_noop_s``: ``snakemake --cores 2 --scheduler greedy --force-use-threads`` on
  ``write_trivial_snakefile``'s Snakefile of the study's shape and job count, then its no-op (median of 3);
- (c) ``replay_floor_*``: ``python bench/replay.py TRACE --workers 2`` in the study's directory, its
  ``results/`` and ``logs/`` emptied: every traced job without Snakemake, in dependency order (``_s``: the
  process from start to exit, as the study's; ``_pool_s``: its first submission to its last result).

Side by side (``side_by_side``; not with ``--floors-only``): the no-op (median of 3, on the finished study)
and the study from empty with, in turn, ``DIPBALANCE_WITHOUT=gc``, ``=sigterm``, ``=reevaluation``,
``--executor local`` (the warm executor off: one new interpreter per job, the longest runs of the bench) and
``DIPBALANCE_WITHOUT=gc,sigterm,reevaluation --executor local``: wall, CPU, Snakemake CPU per job, and
``gain_share`` = (that - study) / that, of the study and of the no-op.

``--speedup N`` runs only N rounds of the study and of floor (a) on 2 cores and pinned to CPU 0, ABBA order
(``speedup``; the other parts of an existing results/bench.json are kept). ``--study scale`` is the default
config with its sweeps replaced by a 250-set sweep (10 beta x 25 sigma_r at alpha 1e6, 10,000 trials) up to
``results/tables/human_comparison.csv`` (``make bench-scale``: with ``--floors-only``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from importlib.metadata import version
from pathlib import Path

import numpy as np
import yaml

from dipbalance.pipeline.config import check_config

from floors import replay_floor, study_pool_floor, trivial_workflow, write_trivial_snakefile
from measure import (
    Run,
    SnakemakeLog,
    copy_project,
    count_trials,
    job_log_cpu_s,
    noop_median,
    parse_log,
    ratio,
    run_snakemake,
)
from micro import bench_micro
from results import BenchResult, Floors, Meta, Ratios, Speedup, StudyMeasures, VariantMeasures, as_json, print_table

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
CORES = 2
#: The jobs floor (a) does again; their logs' ``cpu_s:`` lines are ``trial_path_cpu_s``.
TRIAL_PATH_RULES = ("simulate", "ip", "spectral")


def _sig3(v: float) -> float:
    return float(f"{v:.3g}")


def scale_config(cfg: dict) -> dict:
    """The default config with its sweeps replaced by one of 10 beta (0.1-2) x 25 sigma_r (0.3-3), log-spaced,
    3 significant digits, at alpha 1e6 on table1."""
    betas = [_sig3(v) for v in np.geomspace(0.1, 2.0, 10)]
    sigmas = [_sig3(v) for v in np.geomspace(0.3, 3.0, 25)]
    return {**cfg, "sweeps": {"scale": {"body_model": "table1", "alpha": [1.0e6], "beta": betas, "sigma_r": sigmas}}}


@dataclass(frozen=True)
class Study:
    """What every Snakemake run of a sitting runs: its config file (None: the default) and targets; with
    ``derive``, the config file is written into each copy from config/config.yaml."""

    name: str
    configfile: str | None = None
    targets: tuple[str, ...] = ()
    derive: Callable[[dict], dict] | None = None

    @property
    def args(self) -> tuple[str, ...]:
        return (*self.targets, *(("--configfile", self.configfile) if self.configfile else ()))


STUDIES = {
    s.name: s
    for s in (
        Study("default"),
        Study("tiny", "config/test/tiny.yaml"),
        Study("scale", "scale.yaml", ("results/tables/human_comparison.csv",), scale_config),
    )
}


@dataclass(frozen=True)
class Variant:
    """The study with something off: workarounds (``DIPBALANCE_WITHOUT``) and Snakemake arguments."""

    name: str
    without: str = ""
    args: tuple[str, ...] = ()
    gain_goal: float | None = None

    @property
    def env(self) -> dict:
        return {"DIPBALANCE_WITHOUT": self.without} if self.without else {}

    @property
    def how(self) -> str:
        return " ".join([*([f"DIPBALANCE_WITHOUT={self.without}"] if self.without else []), *self.args])


STUDY_AS_SHIPPED = Variant("study")
VARIANTS = (
    Variant("gc", "gc"),
    Variant("sigterm", "sigterm"),
    Variant("reevaluation", "reevaluation", gain_goal=0.10),
    Variant("warm", args=("--executor", "local"), gain_goal=0.10),
    Variant("all", "gc,sigterm,reevaluation", ("--executor", "local")),
)


@dataclass(frozen=True)
class Sitting:
    """The study of this bench run and the directory its copies go in."""

    study: Study
    tmp: Path

    def copy(self, name: str) -> Path:
        wd = copy_project(ROOT, self.tmp / name)
        if self.study.derive:
            cfg = yaml.safe_load((wd / "config/config.yaml").read_text())
            (wd / self.study.configfile).write_text(yaml.safe_dump(self.study.derive(cfg), sort_keys=False))
        return wd

    def from_empty(self, name: str, v: Variant = STUDY_AS_SHIPPED, *extra: str, cores: int = CORES):
        """The study from empty in a new copy ``name``, pinned to ``cores`` CPUs: its directory and run."""
        wd = self.copy(name)
        args = (*self.study.args, "--cores", str(cores), *v.args, *extra)
        return wd, run_snakemake(wd, *args, env_extra=v.env, cpus=set(range(cores)))

    def noop(self, wd: Path, v: Variant = STUDY_AS_SHIPPED) -> float:
        return noop_median(wd, *self.study.args, "--cores", str(CORES), *v.args, env_extra=v.env)

    def config(self, wd: Path) -> dict:
        path = wd / (self.study.configfile or "config/config.yaml")
        return check_config(yaml.safe_load(path.read_text()), SCHEMA, base_dir=str(wd)).config


def bench_study(s: Sitting) -> tuple[Path, Path, SnakemakeLog, StudyMeasures]:
    """The study from empty, traced, and its no-op: its directory, trace, log and measures."""
    trace = s.tmp / "trace"
    wd, run = s.from_empty("study", STUDY_AS_SHIPPED, "--warm-trace", str(trace))
    log = parse_log(run.log)
    m = StudyMeasures(
        full_study_s=run.wall_s,
        full_study_cpu_s=run.cpu_s,
        full_study_snakemake_cpu_s=run.own_cpu_s,
        full_study_jobs=log.jobs,
        full_study_jobs_by_rule=log.by_rule,
        full_study_trials=count_trials(wd),
        full_study_utilisation=run.cpu_s / (run.wall_s * CORES),
        full_study_steal_share=run.steal_share,
        full_study_snakemake_cpu_per_job_s=ratio(run.own_cpu_s, log.jobs),
        full_study_snakemake_peak_rss_mb=run.peak_rss_mb,
        trial_path_cpu_s=job_log_cpu_s(wd, TRIAL_PATH_RULES),
        noop_s=s.noop(wd),
    )
    return wd, trace, log, m


def bench_floors(s: Sitting, wd: Path, trace: Path, log: SnakemakeLog) -> Floors:
    """Floors (a), (b) and (c) of the finished study in ``wd`` (whose results (c) replaces)."""
    cfg = s.config(wd)
    pool = study_pool_floor(wd, cfg, s.tmp / "floor_pool", CORES)
    twd = s.tmp / "floor_trivial"
    write_trivial_snakefile(twd, **trivial_workflow(log.by_rule, int(cfg["simulation"]["trials"])))
    targs = ("--cores", str(CORES), "--scheduler", "greedy", "--force-use-threads")
    trivial = run_snakemake(twd, *targs)
    tjobs = parse_log(trivial.log).jobs
    replay, printed = replay_floor(wd, trace, CORES, cpus=set(range(CORES)))
    return Floors(
        floor_pool_s=pool["wall_s"],
        floor_pool_cpu_s=pool["cpu_s"],
        floor_pool_utilisation=pool["cpu_s"] / (pool["wall_s"] * CORES),
        floor_pool_steal_share=pool["steal_share"],
        floor_trivial_jobs=tjobs,
        floor_trivial_s=trivial.wall_s,
        floor_trivial_cpu_per_job_s=ratio(trivial.own_cpu_s, tjobs),
        trivial_noop_s=noop_median(twd, *targs),
        replay_floor_jobs=printed["jobs"],
        replay_floor_s=replay.wall_s,
        replay_floor_pool_s=printed["pool_wall_s"],
        replay_floor_cpu_s=replay.cpu_s,
        replay_floor_utilisation=replay.cpu_s / (replay.wall_s * CORES),
        replay_floor_steal_share=replay.steal_share,
    )


def ratios(m: StudyMeasures, f: Floors) -> Ratios:
    return Ratios(
        ratio_study_to_pool_floor=ratio(m.full_study_s, f.floor_pool_s),
        ratio_trial_path_cpu_to_pool_floor=ratio(m.trial_path_cpu_s, f.floor_pool_cpu_s),
        ratio_snakemake_cpu_per_job_to_trivial=ratio(
            m.full_study_snakemake_cpu_per_job_s, f.floor_trivial_cpu_per_job_s
        ),
        ratio_noop_to_trivial=ratio(m.noop_s, f.trivial_noop_s),
        ratio_study_to_replay_floor=ratio(m.full_study_s, f.replay_floor_s),
        ratio_study_cpu_to_replay_floor=ratio(m.full_study_cpu_s, f.replay_floor_cpu_s),
    )


def bench_variant(s: Sitting, v: Variant, m: StudyMeasures, noop_s: float) -> VariantMeasures:
    """The study from empty with ``v``, beside the study ``m``; ``noop_s``: its no-op, measured earlier."""
    wd, run = s.from_empty(f"without_{v.name}", v)
    jobs = parse_log(run.log).jobs
    shutil.rmtree(wd)
    return VariantMeasures(
        variant=v.name,
        how=v.how,
        wall_s=run.wall_s,
        cpu_s=run.cpu_s,
        snakemake_cpu_per_job_s=ratio(run.own_cpu_s, jobs),
        gain_share=ratio(run.wall_s - m.full_study_s, run.wall_s),
        noop_s=noop_s,
        gain_noop_share=ratio(noop_s - m.noop_s, noop_s),
        gain_goal=v.gain_goal,
    )


def _unstolen(run: Run) -> float:
    """The wall time of a run that the hypervisor left to its CPUs: wall x (1 - its steal share)."""
    return run.wall_s * (1 - (run.steal_share or 0.0))


def bench_speedup(s: Sitting, rounds: int) -> Speedup:
    """``rounds`` rounds of: the study from empty on 2 cores and on 1 (pinned), floor (a) with 2 workers and
    with 1 (pinned), from the first study's gains; every other round in reverse order (ABBA), so that a drift
    of the machine's speed falls on both sides. The medians of the speedups (1-core wall / 2-core wall)."""
    runs: dict[str, list] = {"s2": [], "s1": [], "f2": [], "f1": []}
    gains_wd: list[Path] = []

    def study(cores: int):
        wd, r = s.from_empty(f"speedup_{cores}_{len(runs[f's{cores}'])}", cores=cores)
        runs[f"s{cores}"].append(r)
        if gains_wd:
            shutil.rmtree(wd)
        else:
            gains_wd.append(wd)  # floor (a) simulates from this study's gains

    def floor(cores: int):
        cfg = s.config(gains_wd[0])
        runs[f"f{cores}"].append(study_pool_floor(gains_wd[0], cfg, s.tmp / "pool", cores, set(range(cores))))

    steps = (lambda: study(2), lambda: study(1), lambda: floor(2), lambda: floor(1))
    for r in range(rounds):
        for step in steps if r % 2 == 0 else steps[::-1]:
            step()
    s2, s1, f2, f1 = runs["s2"], runs["s1"], [f["wall_s"] for f in runs["f2"]], [f["wall_s"] for f in runs["f1"]]
    speedup = [a.wall_s / b.wall_s for a, b in zip(s1, s2)]
    floor_speedup = [a / b for a, b in zip(f1, f2)]
    med = statistics.median
    return Speedup(
        measured_at=datetime.now().isoformat(timespec="seconds"),
        study=s.study.name,
        rounds=rounds,
        study_2_cores_s=tuple(r.wall_s for r in s2),
        study_1_core_s=tuple(r.wall_s for r in s1),
        floor_2_cores_s=tuple(f2),
        floor_1_core_s=tuple(f1),
        study_2_cores_steal=tuple(r.steal_share for r in s2),
        study_1_core_steal=tuple(r.steal_share for r in s1),
        speedup_median_ratio=med(speedup),
        floor_speedup_median_ratio=med(floor_speedup),
        ratio_speedup_to_floor_speedup_median=med(a / b for a, b in zip(speedup, floor_speedup)),
        speedup_of_unstolen_time_median_ratio=med(_unstolen(a) / _unstolen(b) for a, b in zip(s1, s2)),
    )


def bench_execution(s: Sitting, side_by_side: bool) -> dict:
    """The study, its no-op, the three floors and (``side_by_side``) every variant: the parts they fill."""
    wd, trace, log, m = bench_study(s)
    noops = {v.name: s.noop(wd, v) for v in VARIANTS} if side_by_side else {}
    f = bench_floors(s, wd, trace, log)  # (c) replaces the study's results: the no-ops come first
    shutil.rmtree(wd)
    side = tuple(bench_variant(s, v, m, noops[v.name]) for v in VARIANTS) if side_by_side else None
    return {"study": m, "floors": f, "ratios": ratios(m, f), "side_by_side": side}


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the in-process measures only (no Snakemake)")
    ap.add_argument("--study", choices=STUDIES, default="default", help="the study every Snakemake run runs")
    ap.add_argument("--floors-only", action="store_true", help="the study, its no-op, the floors; no side by side")
    ap.add_argument("--speedup", type=int, metavar="N", default=0, help="only N ABBA rounds of the 1 -> 2 core speedup")
    ap.add_argument("--out", default=str(ROOT / "results/bench.json"))
    a = ap.parse_args(argv)
    if a.speedup and (a.quick or a.floors_only):
        ap.error("--speedup runs only the speedup: not with --quick or --floors-only")
    return a


def meta(a, study: Study) -> Meta:
    return Meta(
        measured_at=datetime.now().isoformat(timespec="seconds"),
        study=study.name,
        study_args=study.args,
        quick=a.quick,
        floors_only=a.floors_only,
        speedup_rounds=a.speedup,
        cpus=os.cpu_count(),
        load_avg_1min_at_start=os.getloadavg()[0],
        python=platform.python_version(),
        platform=platform.platform(),
        snakemake=version("snakemake"),
    )


def write(res: BenchResult, out: Path) -> None:
    """``results/bench.json``; a ``--speedup`` run replaces only the ``speedup`` part of an existing one."""
    data = as_json(res)
    if res.speedup is not None and out.exists():
        old = json.loads(out.read_text())
        goals = {k: v for k, v in old.get("goals_met", {}).items() if not k.startswith("speedup.")}
        data = {**old, "speedup": data["speedup"], "goals_met": {**goals, **data["goals_met"]}}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=2, default=str) + "\n")
    print(f"written: {out}")


def main(argv=None) -> int:
    a = parse_args(argv)
    study = STUDIES[a.study]
    cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    res = BenchResult(meta(a, study))
    with tempfile.TemporaryDirectory(prefix="dipbalance-bench-") as tmp:
        s = Sitting(study, Path(tmp))
        if a.speedup:
            res = BenchResult(res.meta, speedup=bench_speedup(s, a.speedup))
        else:
            res = BenchResult(res.meta, micro=bench_micro(cfg, Path(tmp)))
            if not a.quick:
                res = BenchResult(res.meta, res.micro, **bench_execution(s, side_by_side=not a.floors_only))
    print_table(res)
    write(res, Path(a.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
