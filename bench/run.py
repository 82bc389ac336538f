"""Benchmark (``make bench``): where the time of a study goes, on this machine.

Prints a table and writes ``results/bench.json``. Not part of the tests.

Measured:
- per-trial simulation (50 s at 1 kHz, in process: noise, step loop, outputs);
- per-trial IP analysis (40 trials filtered together, divided by 40; 1 thread as in rule ip, and 2);
- one trial job's wall time including interpreter start (``python -m dipbalance simulate``);
- bytes per trial artifact;
- the full default study from an empty ``results/`` with ``--cores 2`` (wall time, CPU time of all
  processes, and of Snakemake's own process), a no-op rerun, and the rerun after one sweep edit
  (in a temporary copy of the project).
  ``--quick`` skips these three.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
GOALS = {"trial_job_wall_s": 0.35, "full_study_s": 300.0, "noop_s": 5.0, "bytes_per_trial": 3_000_000,
         "sim_per_trial_s": 0.05, "analysis_per_trial_s": 0.05}


def _median_time(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def bench_library(cfg) -> dict:
    from dipbalance.ip import estimate_ip
    from dipbalance.lqr import design
    from dipbalance.model import body_from_config
    from dipbalance.simulate import _kernel, draw_noise, simulate_trial, trial_seed
    from dipbalance.stages import ip_settings

    sim = cfg["simulation"]
    body = body_from_config("table1", cfg["body_models"]["table1"])
    K = design(body, 1e6, 0.3, cfg["controller"]["Q"]).K
    n = int(sim["fs"] * sim["duration"])

    def one(k=0):
        w = draw_noise(trial_seed(sim["base_seed"], "bench", k), n, 0.9, sim["sigma2"])
        return simulate_trial(body, K, w, sim["fs"], sim["angle_bound"])

    t_sim = _median_time(one, 20)
    trials = [one(k) for k in range(sim["trials"])]
    cop = np.array([t["cop"] for t in trials])
    th = np.array([t["theta_f"] for t in trials])
    ips = ip_settings(cfg["analysis"])
    t_ip1 = _median_time(lambda: estimate_ip(cop, th, sim["fs"], ips), 3) / len(trials)
    t_ip2 = _median_time(lambda: estimate_ip(cop, th, sim["fs"], ips, workers=2), 3) / len(trials)
    return {"sim_per_trial_s": t_sim, "analysis_per_trial_s": t_ip1, "analysis_per_trial_2_threads_s": t_ip2,
            "compiled_kernel": _kernel is not None}


def bench_trial_job(cfg, tmp: Path) -> dict:
    from dipbalance.stages import gains_for_set
    from dipbalance.study import PSet

    sim = cfg["simulation"]
    ps = PSet("table1", 1e6, 0.3, 0.9)
    gains = tmp / "gains.json"
    gains_for_set(ps.as_dict(), cfg["body_models"]["table1"], cfg["controller"]["Q"], gains)
    out = tmp / "trial_00.parquet"
    cmd = [sys.executable, "-m", "dipbalance", "simulate", "--gains", str(gains), "--trial", "0", "--fs",
           str(sim["fs"]), "--duration", str(sim["duration"]), "--sigma2", str(sim["sigma2"]), "--base-seed",
           str(sim["base_seed"]), "--angle-bound", str(sim["angle_bound"]), "--out", str(out)]
    t = _median_time(lambda: subprocess.run(cmd, check=True), 10)
    return {"trial_job_wall_s": t, "bytes_per_trial": out.stat().st_size}


def _snakemake(wd, *args):
    """Run snakemake in ``wd``; return wall time, CPU time of it and all its jobs, and of its own process."""
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", ""))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-m", "snakemake", *args],
                         cwd=wd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    own = None
    while p.poll() is None:  # the process's own user + system time, read from /proc while it runs
        try:
            fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
            own = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            pass
        time.sleep(0.5)
    wall = time.perf_counter() - t
    if p.returncode:
        raise subprocess.CalledProcessError(p.returncode, ["snakemake", *args])
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, own


def bench_workflow(tmp: Path) -> dict:
    wd = tmp / "study"
    wd.mkdir()
    shutil.copy(ROOT / "Snakefile", wd)
    for d in ("config", "workflow", "profiles"):
        shutil.copytree(ROOT / d, wd / d)
    full, full_cpu, full_own = _snakemake(wd, "--cores", "2")
    n_trials = len(list((wd / "results/sim").rglob("trial_*.parquet")))
    noop = _snakemake(wd, "--cores", "2")[0]
    cfg = yaml.safe_load((wd / "config/config.yaml").read_text())
    cfg["sweeps"]["table1_beta"]["beta"][0] = 0.12  # one value of one sweep -> 3 new sets (one per alpha)
    (wd / "edited.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    edit = _snakemake(wd, "--cores", "2", "--configfile", "edited.yaml")[0]
    return {"full_study_s": full, "full_study_cpu_s": full_cpu, "full_study_snakemake_cpu_s": full_own,
            "noop_s": noop, "sweep_edit_rerun_s": edit, "trials_in_study": n_trials}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the full-study runs")
    ap.add_argument("--out", default=str(ROOT / "results/bench.json"))
    a = ap.parse_args(argv)
    cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    res = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()}}
    res.update(bench_library(cfg))
    with tempfile.TemporaryDirectory() as tmp:
        res.update(bench_trial_job(cfg, Path(tmp)))
        if not a.quick:
            res.update(bench_workflow(Path(tmp)))
    print(f"{'measure':<28}{'value':>16}{'goal':>16}")
    for k, v in res.items():
        if k == "machine" or isinstance(v, bool) or v is None:
            continue
        goal = GOALS.get(k)
        unit = "B" if k.startswith("bytes") else ("" if k.startswith("trials") else "s")
        val = f"{v:,.0f} {unit}" if unit != "s" else f"{v:.3f} s"
        g = "" if goal is None else (f"≤ {goal:,.0f} B" if unit == "B" else f"≤ {goal:g} s")
        print(f"{k:<28}{val:>16}{g:>16}")
    print(f"compiled step loop: {res['compiled_kernel']}")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    print(f"written: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
