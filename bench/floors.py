"""The three floors ``make bench`` measures a study against, in the same sitting.

(a) :func:`pool_floor`: the study's trial path (simulate every trial, then each set's filter IP
    and, where the study made it, its co-spectral IP) as plain library calls in a
    ``concurrent.futures.ProcessPoolExecutor`` with the same cores, from the gains files the
    study wrote: what the trial path costs without any workflow engine (:func:`study_pool_floor`).
(b) :func:`trivial_workflow`: a generated Snakefile with the study's shape and job count (per set
    one head job, its trials, its aggregates; the other jobs alone), whose jobs write an empty
    file: what Snakemake itself costs for that many jobs, first run and no-op.
(c) :func:`replay_floor`: every job of the study (recorded with ``--warm-trace``) run again without
    Snakemake, in dependency order, in a plain process pool with the same workers (``bench/replay.py``):
    the study's wall time over this one's is the whole cost of orchestration.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import shutil
import sys
import time
from pathlib import Path

from dipbalance.pipeline.analysis import analyse_set
from dipbalance.pipeline.job import Job
from dipbalance.pipeline.spectral import analyse_set_spectral
from dipbalance.pipeline.trials import simulate_to_file

from measure import Run, children_cpu_s, cpu_times, run_measured, steal_share

__all__ = [
    "pool_floor",
    "replay_floor",
    "study_pool_floor",
    "study_sets",
    "trivial_workflow",
    "write_trivial_snakefile",
]

REPLAY = Path(__file__).resolve().with_name("replay.py")


def study_sets(study: Path) -> list[dict]:
    """The sets of a finished study: per gains file, its trials and which IP estimators ran on it."""
    out = []
    for g in sorted((study / "results/gains").rglob("*.json")):
        pset = str(g.relative_to(study / "results/gains").with_suffix(""))
        trials = sorted((study / "results/sim" / pset).glob("trial_*.parquet"))
        ip = study / "results/ip" / pset
        if trials:
            out.append(
                {
                    "pset": pset,
                    "gains": g,
                    "trials": len(trials),
                    "filter": (ip / "summary.parquet").exists(),
                    "spectral": (ip / "spectral.parquet").exists(),
                }
            )
    return out


def _analyse(kind: str, trial_paths: list[str], gains: str, seed: int, analysis: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    params = {"analysis": analysis, "simulation": {"base_seed": seed}}
    if kind == "filter":
        output = {"bands": out / "bands.parquet", "summary": out / "summary.parquet"}
        analyse_set(Job({"trials": trial_paths, "gains": gains}, output, params))
    else:
        output = {"trials": out / "spectral_trials.parquet", "summary": out / "spectral.parquet"}
        analyse_set_spectral(Job({"trials": trial_paths, "gains": gains}, output, params))


def pool_floor(sets: list[dict], sim: dict, analysis: dict, work: Path, cores: int) -> dict:
    """Floor (a): every set's trials, then its analyses, in a process pool of ``cores`` workers.

    A set's analyses are submitted as soon as its last trial is written, so the pool is never
    idle while work is left. Returns ``wall_s``, ``cpu_s`` (the workers', reaped at the pool's
    shutdown), ``trials`` and ``tasks``.
    """
    before, t0 = children_cpu_s(), time.perf_counter()
    pending, left, tasks = {}, {}, 0
    with cf.ProcessPoolExecutor(max_workers=cores) as pool:
        for s in sets:
            d = work / "sim" / s["pset"]
            d.mkdir(parents=True, exist_ok=True)
            paths = [str(d / f"trial_{k:02d}.parquet") for k in range(s["trials"])]
            left[s["pset"]] = (s, paths, len(paths))
            for p, k in zip(paths, range(s["trials"])):
                pending[pool.submit(simulate_to_file, str(s["gains"]), k, sim, p)] = s["pset"]
        while pending:
            done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for f in done:
                f.result()
                tasks += 1
                pset = pending.pop(f)
                if pset is None:
                    continue
                s, paths, n = left[pset]
                left[pset] = (s, paths, n - 1)
                if n - 1 == 0:
                    for kind in ("filter", "spectral"):
                        if s[kind]:
                            out = work / "ip" / kind / pset
                            job = (kind, paths, str(s["gains"]), sim["base_seed"], analysis, out)
                            pending[pool.submit(_analyse, *job)] = None
    wall = time.perf_counter() - t0
    return {
        "wall_s": wall,
        "cpu_s": children_cpu_s() - before,
        "trials": sum(s["trials"] for s in sets),
        "tasks": tasks,
    }


def study_pool_floor(study: Path, cfg: dict, work: Path, cores: int, cpus: set | None = None) -> dict:
    """Floor (a) of the finished study in ``study`` (its validated config ``cfg``) with ``cores`` workers, in
    ``work``; with ``cpus``, this process and its workers pinned to them. Its trial files are removed
    afterwards. Returns :func:`pool_floor`'s measures and ``steal_share`` (of the CPUs it ran on)."""
    before = os.sched_getaffinity(0)
    if cpus:
        os.sched_setaffinity(0, cpus)
    try:
        t0 = cpu_times(cpus)
        res = pool_floor(study_sets(study), cfg["simulation"], cfg["analysis"], work, cores)
        return {**res, "steal_share": steal_share(t0, cpu_times(cpus))}
    finally:
        os.sched_setaffinity(0, before)
        shutil.rmtree(work, ignore_errors=True)


def replay_floor(study: Path, trace: Path, workers: int, cpus: set | None = None) -> tuple[Run, dict]:
    """Floor (c): empty the ``results/`` and ``logs/`` of the study in ``study``, then run every job recorded in
    ``trace`` again (``bench/replay.py``, measured as a Snakemake run is). Returns the process's :class:`Run`
    and what the replay printed (``jobs``, ``pool_wall_s``, ``jobs_cpu_s``)."""
    for d in ("results", "logs"):
        shutil.rmtree(study / d, ignore_errors=True)
    run = run_measured([sys.executable, str(REPLAY), str(trace), "--workers", str(workers)], study, cpus=cpus)
    return run, json.loads((study / "bench.out").read_text().strip().splitlines()[-1])


TRIVIAL = """# generated by bench/floors.py: the shape and job count of a study, every job writes an empty file
SETS = {sets!r}
TRIALS = {trials}
AGGREGATES = {aggregates}
OTHERS = {others}


def touch(path):
    open(path, "w").close()


rule all:
    input:
        expand("agg/{{s}}/{{a}}.txt", s=SETS, a=range(AGGREGATES)),
        expand("other/{{i}}.txt", i=range(OTHERS)),


rule head:
    output:
        "head/{{s}}.txt",
    run:
        touch(output[0])


rule trial:
    input:
        "head/{{s}}.txt",
    output:
        "trial/{{s}}/{{k}}.txt",
    run:
        touch(output[0])


rule aggregate:
    input:
        lambda w: expand("trial/{{s}}/{{k}}.txt", s=w.s, k=range(TRIALS)),
    output:
        "agg/{{s}}/{{a}}.txt",
    run:
        touch(output[0])


rule other:
    output:
        "other/{{i}}.txt",
    run:
        touch(output[0])
"""


def write_trivial_snakefile(wd: Path, n_sets: int, trials: int, aggregates: int, others: int) -> Path:
    """A trivial Snakefile in ``wd`` with ``n_sets * (1 + trials + aggregates) + others + 1`` jobs."""
    wd.mkdir(parents=True, exist_ok=True)
    path = wd / "Snakefile"
    sets = [f"s{i:03d}" for i in range(n_sets)]
    path.write_text(TRIVIAL.format(sets=sets, trials=trials, aggregates=aggregates, others=others))
    return path


def trivial_workflow(by_rule: dict, trials: int) -> dict:
    """The trivial workflow's shape from a study's finished jobs per rule: one set per ``trials``
    simulate jobs, a head job per set (its gains), the per-set IP jobs as aggregates, the rest as
    other jobs, so that the total equals the study's."""
    total = sum(by_rule.values())
    n_sets = by_rule.get("simulate", 0) // trials
    per_set_analyses = by_rule.get("ip", 0) + by_rule.get("spectral", 0)
    aggregates = max(1, round(per_set_analyses / n_sets)) if n_sets else 0
    others = max(0, total - 1 - n_sets * (1 + trials + aggregates))
    return {"n_sets": n_sets, "trials": trials, "aggregates": aggregates, "others": others}
