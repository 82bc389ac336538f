"""Where the time of a SLURM job goes (tests/slurm/run.sh prints this after its SLURM steps).

Reads ``squeue -h --states=all -o '%i|%k|%V|%S|%e'`` (id, comment, submit, start and end times; 1-s
resolution) and the job logs the jobstep plugin keeps (``--slurm-keep-successful-logs``), whose
Snakemake lines carry timestamps, and prints per SLURM job: the wait from submission to start (the
controller's scheduling interval), the start of Snakemake inside the job (interpreter, imports, parse,
DAG) up to its first job, the job's own work, and the step's end after it.
"""

from __future__ import annotations

import re
import statistics
import sys
from datetime import datetime
from pathlib import Path

STAMP = re.compile(r"^\[(\w{3} \w{3} +\d+ \d\d:\d\d:\d\d \d{4})\]$")


def _t(text: str) -> datetime:
    return datetime.fromisoformat(text)


def job_log_times(log: Path) -> tuple[datetime, datetime] | None:
    """The first and the last timestamp of a job log (its first job's start, its last job's end)."""
    stamps = [
        datetime.strptime(m.group(1), "%a %b %d %H:%M:%S %Y")
        for m in map(STAMP.match, log.read_text(errors="replace").splitlines())
        if m
    ]
    return (stamps[0], stamps[-1]) if stamps else None


def main(squeue: str, logs_dir: str) -> int:
    logs = {}
    for p in Path(logs_dir).rglob("*.log"):
        m = re.search(r"(\d+)\.log$", p.name)
        if m:
            logs[m.group(1)] = p
    rows = []
    for line in Path(squeue).read_text().splitlines():
        jid, comment, submit, start, end = line.split("|")
        sub, st, en = _t(submit), _t(start), _t(end)
        row = {"wait": (st - sub).total_seconds(), "run": (en - st).total_seconds(), "rule": comment}
        times = job_log_times(logs[jid]) if jid in logs else None
        if times:
            row["startup"] = (times[0] - st).total_seconds()
            row["work"] = (times[1] - times[0]).total_seconds()
            row["exit"] = (en - times[1]).total_seconds()
        rows.append(row)
    if not rows:
        print("no SLURM jobs")
        return 0

    def med(key):
        vals = [r[key] for r in rows if key in r]
        return f"{statistics.median(vals):.1f} s (mean {statistics.mean(vals):.1f})" if vals else "n/a"

    print(
        f"{len(rows)} SLURM jobs, {sum('startup' in r for r in rows)} with a job log; median per job (1-s resolution):"
    )
    print(f"  submitted -> started (queue, scheduler interval):       {med('wait')}")
    print(f"  started -> first job in the step (srun, Snakemake start): {med('startup')}")
    print(f"  the step's jobs (work, incl. Snakemake's per-job cost):   {med('work')}")
    print(f"  last job done -> SLURM job ended (step exit):             {med('exit')}")
    print(f"  started -> ended:                                         {med('run')}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
