"""Floor (c): every job of a study run again without Snakemake (``python bench/replay.py TRACE --workers N``).

Run in the study's directory after the study ran with ``--warm-trace TRACE`` (one pickle per job: its rule,
script, ``snakemake`` object, inputs and outputs; ``snakemake_executor_plugin_warm``) and its ``results/`` and
``logs/`` were emptied. Every recorded job is one task of a ``concurrent.futures.ProcessPoolExecutor`` of N
workers, forked from a forkserver that has imported what the recorded scripts import (as the warm executor's
is) with one BLAS thread (the warm workers' environment); a job is submitted as soon as every job that produces
one of its inputs has finished. A worker makes the job's output and log directories (what Snakemake's job
preparation does) and runs its script as a warm worker does (``snakemake_executor_plugin_warm._pool._run``:
``runpy`` with ``snakemake`` = the recorded object). A job that fails, or that leaves one of its outputs
missing, fails the replay. Prints one JSON line: ``jobs``, ``pool_wall_s`` (first submission to last
result) and ``jobs_cpu_s`` (the scripts' CPU, summed).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import multiprocessing
import os
import pickle
import sys
import time
from pathlib import Path

from snakemake_executor_plugin_warm import script_imports
from snakemake_executor_plugin_warm._env import ENV
from snakemake_executor_plugin_warm._pool import _run

__all__ = ["dependencies", "load_trace", "replay"]


def load_trace(trace: Path) -> list[dict]:
    """The recorded jobs of ``trace`` in job-id order, each with its record file as ``record``."""
    jobs = []
    for path in sorted(trace.glob("job_*.pkl")):
        with open(path, "rb") as f:
            jobs.append({**pickle.load(f), "record": str(path)})
    return jobs


def dependencies(jobs: list[dict]) -> list[set[int]]:
    """Per job, the jobs (indices) that produce one of its inputs; inputs no job produces are sources."""
    producer = {out: i for i, job in enumerate(jobs) for out in job["output"]}
    return [{producer[f] for f in job["input"] if f in producer} for job in jobs]


def _job(record: str) -> float:
    """Run one recorded job in this worker; its script's CPU time (s)."""
    with open(record, "rb") as f:
        job = pickle.load(f)
    smk = job["snakemake"]
    for path in (*smk.output, *smk.log):
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    outcome = _run(job["script"], smk)
    missing = [p for p in job["output"] if not os.path.exists(p)]
    if outcome.status != "ok" or missing:
        why = outcome.message if outcome.status != "ok" else f"outputs missing: {missing}"
        raise RuntimeError(f"rule {job['rule']} ({record}): {why}\n{outcome.traceback}")
    return outcome.cpu_s


def replay(jobs: list[dict], workers: int) -> dict:
    """Run ``jobs`` (:func:`load_trace`) in dependency order in a pool of ``workers`` (module docstring)."""
    needs = dependencies(jobs)
    users: list[list[int]] = [[] for _ in jobs]
    for i, deps in enumerate(needs):
        for d in deps:
            users[d].append(i)
    left = [len(deps) for deps in needs]
    ctx = multiprocessing.get_context("forkserver")
    scripts = sorted({job["script"] for job in jobs})
    ctx.set_forkserver_preload(["__main__", *dict.fromkeys(m for s in scripts for m in script_imports(Path(s)))])
    cpu, t0 = 0.0, time.perf_counter()
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        pending = {pool.submit(_job, jobs[i]["record"]): i for i in range(len(jobs)) if not left[i]}
        while pending:
            done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for f in done:
                cpu += f.result()
                for u in users[pending.pop(f)]:
                    left[u] -= 1
                    if not left[u]:
                        pending[pool.submit(_job, jobs[u]["record"])] = u
    finally:
        pool.shutdown(cancel_futures=True)
    if any(left):
        raise RuntimeError(f"{sum(map(bool, left))} jobs never became ready (a dependency cycle in the trace)")
    return {"jobs": len(jobs), "pool_wall_s": time.perf_counter() - t0, "jobs_cpu_s": cpu}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trace", type=Path, help="the --warm-trace directory of the study run in this directory")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    os.environ.update(ENV)  # before the forkserver starts: it and every worker get one BLAS thread
    print(json.dumps(replay(load_trace(a.trace), a.workers)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
