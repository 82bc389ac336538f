"""The in-process measures of ``make bench`` (no Snakemake): one trial, one set's analysis, one trial job, the
shipped recordings, the start of ``python -m dipbalance ip`` (:func:`bench_micro`; what each is: ``bench/run.py``'s
docstring)."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from dipbalance.core.anthropometry import body_from_anthropometry
from dipbalance.core.bands import DEFINITIONS
from dipbalance.core.ip import IPSettings, estimate_ip
from dipbalance.core.lqr import design
from dipbalance.core.model import body_from_config
from dipbalance.core.noise import motor_noise, trial_rng
from dipbalance.core.recordings import RecordingSettings, record_ips
from dipbalance.core.simulate import KERNEL, simulate_trial
from dipbalance.core.study import PSet
from dipbalance.fit.recordings import grid_curves
from dipbalance.pipeline.gains import gains_for_set
from dipbalance.pipeline.recordings import group_ip_trials, leg_signals, readable_records
from dipbalance.pipeline.trials import simulate_to_file
from dipbalance.recordings_io import CONTROLS_LEGS, POSTSTROKE_LEGS, RecordingGroup, RecordingSource

from results import Micro

__all__ = ["bench_micro"]

ROOT = Path(__file__).resolve().parents[1]
#: The set every in-process measure simulates (the paper's best fit).
PSET = PSet("table1", 1e6, 0.3, 0.9)


def _median_time(fn, repeat: int) -> float:
    """Median wall time (s) of ``repeat`` calls of ``fn(i)``, ``i = 0 .. repeat - 1``."""
    ts = []
    for i in range(repeat):
        t = time.perf_counter()
        fn(i)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def bench_library(cfg: dict) -> dict:
    """``sim_per_trial_s`` (median of 20), ``analysis_per_trial_s`` and ``..._2_threads_s`` (40 trials filtered
    together, median of 3, over 40)."""
    sim = cfg["simulation"]
    body = body_from_config(PSET.body_model, cfg["body_models"][PSET.body_model])
    K = design(body, PSET.alpha, PSET.beta, cfg["controller"]["Q"]).K
    n = int(round(sim["fs"] * sim["duration"]))

    def one(k):
        w = motor_noise(trial_rng(sim["base_seed"], PSET.id, k), n, PSET.sigma_r, sim["sigma2"])
        return simulate_trial(body, K, w, sim["fs"], sim["angle_bound"])

    t_sim = _median_time(one, 20)
    trials = [one(k) for k in range(int(sim["trials"]))]
    cop = np.array([t["cop"] for t in trials])
    th = np.array([t["theta_f"] for t in trials])
    ips = IPSettings.from_config(cfg["analysis"])

    def analysis(workers: int) -> float:
        return _median_time(lambda _: estimate_ip(cop, th, sim["fs"], ips, workers=workers), 3) / len(trials)

    one_thread, two_threads = analysis(1), analysis(2)
    return {"sim_per_trial_s": t_sim, "analysis_per_trial_s": one_thread, "analysis_per_trial_2_threads_s": two_threads}


def bench_trial_job(cfg: dict, tmp: Path) -> dict:
    """``trial_job_wall_s``: one trial job as rule simulate's script runs it (``simulate_to_file``: gains JSON
    in, noise, simulation, Parquet out), median of 20; ``bytes_per_trial``: the median size of those files."""
    gains = tmp / "gains.json"
    gains_for_set(PSET.as_dict(), cfg["body_models"][PSET.body_model], cfg["controller"]["Q"], gains)
    outs = [tmp / f"trial_{k:02d}.parquet" for k in range(20)]
    t = _median_time(lambda k: simulate_to_file(gains, k, cfg["simulation"], outs[k]), len(outs))
    return {"trial_job_wall_s": t, "bytes_per_trial": int(statistics.median(p.stat().st_size for p in outs))}


def bench_recordings(tmp: Path) -> dict:
    """``recordings_78_s``: reading and analysing the 78 shipped post-stroke recordings (3 groups, median of
    3); ``recordings_78_six_definitions_s``: the same records, each leg by all six IP definitions (median of 3);
    ``recordings_fit_grid_per_group_s``: one group's closed-form grid (median over the 3 groups)."""
    d = ROOT / "config/recordings/poststroke"
    meta = json.loads((d / "groups.json").read_text())
    post, ctrl = RecordingSource("parquet", POSTSTROKE_LEGS), RecordingSource("parquet", CONTROLS_LEGS)
    groups = [
        RecordingGroup("paretic", str(d / "poststroke.csv"), post, ("paretic",), "error"),
        RecordingGroup("nonparetic", str(d / "poststroke.csv"), post, ("non-paretic",), "error"),
        RecordingGroup("controls", str(d / "controls.csv"), ctrl, ("dominant", "non-dominant"), "error"),
    ]
    st = RecordingSettings()
    t_read = _median_time(lambda _: [group_ip_trials(g, st, tmp / f"{g.name}.parquet") for g in groups], 3)

    def six(_):
        """Every leg-record of the 3 groups read and estimated by all six IP definitions."""
        for g in groups:
            for r in readable_records(g):
                for _leg, fap, fvert, cop in leg_signals(r, g.legs, st):
                    record_ips(fap, fvert, cop, r.fs, r.entry.height_m, st, DEFINITIONS)

    def grid(i):
        m = meta[groups[i].name]
        body = body_from_anthropometry(m["mean_mass_kg"], m["mean_height_m"])
        grid_curves(body, st.centers(), st.com_height_factor * m["mean_height_m"])

    return {
        "recordings_78_s": t_read,
        "recordings_78_six_definitions_s": _median_time(six, 3),
        "recordings_fit_grid_per_group_s": _median_time(grid, len(groups)),
    }


def _command_s(args: list[str], repeat: int) -> float:
    """Median wall time (s) of ``repeat`` runs of ``python args`` (a new interpreter each)."""
    return _median_time(lambda _: subprocess.run([sys.executable, *args], check=True, capture_output=True), repeat)


def bench_cli_start(repeat: int = 9) -> dict:
    """``cli_ip_help_s``: the start of the ``ip`` command, ``python -m dipbalance ip --help``, and
    ``import_numpy_scipy_signal_s``: ``python -c "import numpy, scipy.signal"``, each the median of ``repeat``
    runs taken in turns (so that a busy spell of the machine falls on both), and their ratio."""
    help_s, floor_s = [], []
    for _ in range(repeat):
        help_s.append(_command_s(["-m", "dipbalance", "ip", "--help"], 1))
        floor_s.append(_command_s(["-c", "import numpy, scipy.signal"], 1))
    h, f = statistics.median(help_s), statistics.median(floor_s)
    return {"cli_ip_help_s": h, "import_numpy_scipy_signal_s": f, "ratio_cli_start_to_numpy_scipy": h / f}


def bench_micro(cfg: dict, tmp: Path) -> Micro:
    """Every in-process measure, for the default config ``cfg``; ``tmp`` takes the files they write."""
    measures = {**bench_library(cfg), **bench_trial_job(cfg, tmp), **bench_recordings(tmp), **bench_cli_start()}
    return Micro(kernel=KERNEL, **measures)
