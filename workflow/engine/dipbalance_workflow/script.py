"""What every rule script runs its one library call under: the job's log and its errors.

.. code-block:: python

    with job_log(snakemake):
        simulate_to_file(...)

The job's messages (its stderr) go to its log (``log:`` of the rule). An expected failure (a corrupted
artifact, a bad config value or recording, a diverged simulation: the library's own exceptions,
:mod:`dipbalance.core.errors`) is written as one line to the log and to the terminal, naming the rule and
its wildcards, and the job exits with status 1; any other exception (a bug) is re-raised with its traceback,
which the log gets too. A job that succeeds ends its log with ``cpu_s: <CPU time of the call>`` (``make bench``
sums them). The same under Snakemake's own executor (a new interpreter per job) and in a warm worker
(``snakemake_executor_plugin_warm``), where stderr is restored after the job.
"""

from __future__ import annotations

import contextlib
import sys
import time
import traceback
from collections.abc import Iterator
from pathlib import Path

from dipbalance.core.errors import ArtifactError, ConfigError, RecordingError, SimulationError

__all__ = ["EXPECTED", "job_log", "job_name"]

#: The library's expected failures: reported in one line, without a traceback.
EXPECTED = (ArtifactError, ConfigError, RecordingError, SimulationError)


def job_name(snakemake) -> str:
    """``rule simulate (pset=..., trial=03)``: the rule and its wildcards, which begin each one-line failure of
    a job: a script's expected error (:func:`job_log`) and a job whose warm worker died
    (``snakemake_executor_plugin_warm``)."""
    wildcards = ", ".join(f"{k}={v}" for k, v in snakemake.wildcards.items())
    return f"rule {snakemake.rule}" + (f" ({wildcards})" if wildcards else "")


@contextlib.contextmanager
def job_log(snakemake) -> Iterator:
    """Run a job's body with its log (module docstring); yields the open log file."""
    log_path = Path(snakemake.log[0])
    log_path.parent.mkdir(parents=True, exist_ok=True)
    terminal = sys.stderr
    with open(log_path, "w") as log:
        sys.stderr = log
        t0 = time.process_time()
        try:
            yield log
            print(f"cpu_s: {time.process_time() - t0:.4f}", file=log)
        except EXPECTED as e:
            print(f"error: {e}", file=log)
            # one write, so that the lines of jobs that fail at once (warm workers share Snakemake's stderr) do
            # not run into each other where stderr is unbuffered (PYTHONUNBUFFERED): print writes the end apart
            terminal.write(f"{job_name(snakemake)}: {e}\n")
            terminal.flush()
            raise SystemExit(1) from None
        except Exception:
            traceback.print_exc(file=log)  # the log has the traceback too, not only the terminal
            raise
        finally:
            sys.stderr = terminal
