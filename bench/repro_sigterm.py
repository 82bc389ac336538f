"""Minimal reproducer of Snakemake 9.27's SIGTERM hang (``python bench/repro_sigterm.py [ATTEMPTS]``).

Snakemake's SIGTERM handler (``JobScheduler.exit_gracefully``) runs on the main thread and takes the
scheduler's ``threading.Lock``; when the signal lands while the main thread holds that lock (it selects
or records jobs under it), the process waits on itself for ever. The reproducer is a Snakefile of 1,000
``run:`` jobs that each sleep 10 ms, under ``--cores 2 --force-use-threads --scheduler greedy``: every
attempt starts it, sends SIGTERM after a random 1-4 s, and counts a hang when the process has not exited
20 s later (it is then killed). Attempts alternate between Snakemake as it ships and the same Snakefile
with ``dipbalance_workflow.workarounds.graceful_sigterm`` installed in ``onstart`` (the handler on a thread
of its own; the workflow's workaround ``sigterm``). Prints the hangs of each, and the exit statuses.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SNAKEFILE = """
rule all:
    input:
        expand("out/{{i}}.txt", i=range(1000)),


rule job:
    output:
        "out/{{i}}.txt",
    run:
        import time

        time.sleep(0.01)
        open(output[0], "w").close()
{onstart}"""

FIX = """

onstart:
    from dipbalance_workflow.workarounds import graceful_sigterm

    graceful_sigterm(workflow.scheduler)
"""
HANG_S = 20.0


def attempt(wd: Path, fixed: bool, rng: random.Random) -> tuple[bool, int | None]:
    """One run, SIGTERM after 1-4 s; (hung, exit status or None when killed)."""
    wd.mkdir(parents=True)
    (wd / "Snakefile").write_text(SNAKEFILE.format(onstart=FIX if fixed else ""))
    cmd = [sys.executable, "-m", "snakemake", "--cores", "2", "--force-use-threads", "--scheduler", "greedy"]
    p = subprocess.Popen(cmd, cwd=wd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(rng.uniform(1.0, 4.0))
    p.send_signal(signal.SIGTERM)
    try:
        return False, p.wait(HANG_S)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        return True, None


def main(argv: list[str]) -> int:
    n = int(argv[0]) if argv else 10
    rng = random.Random(0)
    out = {False: [], True: []}
    with tempfile.TemporaryDirectory(prefix="repro-sigterm-") as tmp:
        for k in range(2 * n):
            fixed = bool(k % 2)
            out[fixed].append(attempt(Path(tmp) / str(k), fixed, rng))
    for fixed, name in ((False, "Snakemake as shipped"), (True, "with graceful_sigterm")):
        hangs = sum(h for h, _ in out[fixed])
        print(f"{name}: {hangs} of {n} attempts hung; exit statuses {[s for _, s in out[fixed]]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
