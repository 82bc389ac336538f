"""Minimal reproducer of Snakemake 9.27's re-evaluation timers that multiply
(``python bench/repro_reevaluation.py [N] [REPEATS]``).

With the job rate limiter that Snakemake's command line always sets (``--max-jobs-per-timespan``, 100/1s by
default), every scheduling round of ``JobScheduler.schedule`` ends with ``_schedule_reevalutation`` (sic): a
``threading.Timer`` that wakes the scheduler for another round a timespan later, and that round starts
another timer. Every finished job wakes a round of its own too, so every finished job starts one more such
chain: the rounds, and the timer threads alive at once, grow with the jobs finished so far, long after
the rate limiter has anything to re-check.

The reproducer is a Snakefile of N trivial ``run:`` jobs (each sleeps 10 ms and writes an empty file), run
with ``--cores 2 --scheduler greedy --force-use-threads`` (the jobs on Snakemake's threads, so that the
scheduler is what the run costs). Its ``onstart`` counts the scheduling rounds (the scheduler's waits on its
``_open_jobs`` semaphore, one per round), the re-evaluation requests and the most threads alive at a request,
and its ``onsuccess`` writes them out. Runs alternate between Snakemake as it ships and the same Snakefile
with ``dipbalance_workflow.workarounds.one_pending_reevaluation`` installed in ``onstart`` first (at most one
timer pending; the workflow's workaround ``reevaluation``), REPEATS runs of each (default N 1000, REPEATS 2).
Prints every run's rounds, requests, peak threads and wall time, and the medians.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SNAKEFILE = """
import json
import threading
import time

COUNTS = {{"rounds": 0, "requests": 0, "peak_threads": 0}}


rule all:
    input:
        expand("out/{{i}}.txt", i=range({n})),


rule job:
    output:
        "out/{{i}}.txt",
    run:
        time.sleep(0.01)
        open(output[0], "w").close()


onstart:
{fix}
    scheduler = workflow.scheduler
    wait, request = scheduler._open_jobs.acquire, scheduler._schedule_reevalutation

    def counted_wait(*args, **kwargs):
        COUNTS["rounds"] += 1
        return wait(*args, **kwargs)

    def counted_request(delay):
        COUNTS["requests"] += 1
        COUNTS["peak_threads"] = max(COUNTS["peak_threads"], threading.active_count())
        request(delay)

    scheduler._open_jobs.acquire = counted_wait
    scheduler._schedule_reevalutation = counted_request


onsuccess:
    open("counts.json", "w").write(json.dumps(COUNTS))
"""

FIX = """    from dipbalance_workflow.workarounds import one_pending_reevaluation

    one_pending_reevaluation(workflow.scheduler)
"""
CMD = ("--cores", "2", "--scheduler", "greedy", "--force-use-threads", "--quiet")


def attempt(wd: Path, n: int, fixed: bool) -> dict:
    """One run of the Snakefile of ``n`` jobs in a new directory ``wd``: its counts and wall time."""
    wd.mkdir(parents=True)
    (wd / "Snakefile").write_text(SNAKEFILE.format(n=n, fix=FIX if fixed else ""))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "snakemake", *CMD], cwd=wd, check=True, capture_output=True)
    return {**json.loads((wd / "counts.json").read_text()), "wall_s": time.perf_counter() - t0}


def main(argv: list[str]) -> int:
    n = int(argv[0]) if argv else 1000
    repeats = int(argv[1]) if len(argv) > 1 else 2
    out: dict[bool, list[dict]] = {False: [], True: []}
    with tempfile.TemporaryDirectory(prefix="repro-reevaluation-") as tmp:
        for k in range(2 * repeats):
            fixed = bool(k % 2)
            out[fixed].append(attempt(Path(tmp) / str(k), n, fixed))
    print(f"{n} jobs (+ rule all), {' '.join(CMD)}")
    for fixed, name in ((False, "Snakemake as shipped"), (True, "with one_pending_reevaluation")):
        runs = out[fixed]
        each = "; ".join(
            f"{r['rounds']} rounds, {r['requests']} requests, {r['peak_threads']} threads, {r['wall_s']:.2f} s"
            for r in runs
        )
        med = {k: statistics.median(r[k] for r in runs) for k in ("rounds", "requests", "peak_threads", "wall_s")}
        print(
            f"{name}: median {med['rounds']:g} rounds, {med['requests']:g} re-evaluation requests, "
            f"{med['peak_threads']:g} threads at most, {med['wall_s']:.2f} s wall  ({each})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
