"""How every rule's script runs its stage: :func:`run_stage`, under the job's log and its errors.

.. code-block:: python

    run_stage(snakemake)  # workflow/scripts/stage.py, the script of every rule

A rule names its stage function in its ``stage`` param (``stage=stage("trials.simulate")`` in the rule,
``common.smk``); :func:`run_stage` imports that function's module and calls it with the job
(:class:`dipbalance.pipeline.job.Job`: the named inputs, outputs, params and wildcards, and the threads), under
:func:`job_log`.

The job's messages (its stderr) go to its log (``log:`` of the rule). An expected failure (a corrupted
artifact, a bad config value or recording, a diverged simulation: the library's own exceptions,
:mod:`dipbalance.core.errors`) ends the log with its traceback and the line ``error: <message>``
(:func:`logged_error` reads it back), is one line on the terminal naming the rule and its wildcards
(:func:`job_label`), and the job exits with status 1; any other exception (a bug) is re-raised with its
traceback, which the log gets too. The terminal's line is left to the logger plugin when it reports job errors
itself (``snakemake_logger_plugin_progress`` sets :data:`ERRORS_ENV`): it prints the same line, from the log, in
its place on the console. A job that succeeds ends its log with ``cpu_s: <CPU time of the call>`` (``make bench``
sums them). The same under Snakemake's own executor (a new interpreter per job) and in a warm worker
(``snakemake_executor_plugin_warm``), where stderr is restored after the job.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
import time
import traceback
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

from dipbalance.core.errors import ArtifactError, ConfigError, RecordingError, SimulationError
from dipbalance.pipeline.job import Job

__all__ = [
    "ERRORS_ENV",
    "EXPECTED",
    "STAGE_PARAM",
    "job_label",
    "job_log",
    "job_name",
    "job_of",
    "logged_error",
    "one_line",
    "run_stage",
    "stage_target",
]

#: The library's expected failures: reported in one line, their traceback in the job's log only.
EXPECTED = (ArtifactError, ConfigError, RecordingError, SimulationError)
#: Set (to ``logger``) by a logger plugin that prints a failed job's line itself, from the job's log.
ERRORS_ENV = "DIPBALANCE_JOB_ERRORS"
#: How the log's last entry of an expected failure begins.
ERROR_PREFIX = "error: "
#: The param that names a rule's stage function (``function``: ``module.name``) and its code digest (``code``).
STAGE_PARAM = "stage"


def job_label(rule: str, wildcards: Mapping) -> str:
    """``rule simulate (pset=..., trial=03)``: a rule and its wildcards."""
    named = ", ".join(f"{k}={v}" for k, v in wildcards.items())
    return f"rule {rule}" + (f" ({named})" if named else "")


def job_name(snakemake) -> str:
    """:func:`job_label` of a job's ``snakemake`` object: the rule and its wildcards, which begin each one-line
    failure of a job (a script's expected error, :func:`job_log`; a job whose warm worker died,
    ``snakemake_executor_plugin_warm``)."""
    return job_label(snakemake.rule, snakemake.wildcards)


def one_line(error: BaseException) -> str:
    """An error's message on one line (the library's messages are one line; a longer one is joined)."""
    return " ".join(str(error).split("\n"))


def logged_error(logs: Iterable) -> str | None:
    """The message of the expected failure that ended one of the logs ``logs`` (paths): their last line, when
    it is ``error: <message>``; else None (a success, a bug, a log that was not written)."""
    for path in logs:
        try:
            lines = Path(path).read_text(errors="replace").rstrip("\n").rsplit("\n", 1)
        except OSError:
            continue
        if lines[-1].startswith(ERROR_PREFIX):
            return lines[-1][len(ERROR_PREFIX) :]
    return None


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
            traceback.print_exc(file=log)
            print(f"{ERROR_PREFIX}{one_line(e)}", file=log)
            if os.environ.get(ERRORS_ENV) != "logger":
                # one write, so that the lines of jobs that fail at once (warm workers share Snakemake's stderr) do
                # not run into each other where stderr is unbuffered (PYTHONUNBUFFERED): print writes the end apart
                terminal.write(f"{job_name(snakemake)}: {one_line(e)}\n")
                terminal.flush()
            raise SystemExit(1) from None
        except Exception:
            traceback.print_exc(file=log)  # the log has the traceback too, not only the terminal
            raise
        finally:
            sys.stderr = terminal


def _named(values) -> dict:
    """The named entries of one of Snakemake's lists (inputs, outputs, params, wildcards) as a plain dict, a
    named range of files as a list."""
    return {k: list(v) if isinstance(v, list) else v for k, v in values.items()}


def job_of(snakemake) -> Job:
    """The :class:`Job` of a job's ``snakemake`` object; its inputs and outputs must all be named (a stage function
    reads them by name)."""
    files = {}
    for kind in ("input", "output"):
        given = getattr(snakemake, kind)
        files[kind] = _named(given)
        named = sum(len(v) if isinstance(v, list) else 1 for v in files[kind].values())
        if named != len(given):
            raise ValueError(f"rule {snakemake.rule}: every {kind} must be named ({named} of {len(given)} are)")
    params = {k: v for k, v in _named(snakemake.params).items() if k != STAGE_PARAM}
    return Job(files["input"], files["output"], params, _named(snakemake.wildcards), snakemake.threads)


def stage_target(stage: Mapping) -> tuple[str, str]:
    """The module and the name of the stage function a rule's ``stage`` param names."""
    module, name = stage["function"].rsplit(".", 1)
    return module, name


def run_stage(snakemake) -> None:
    """Run the stage function the rule names (its ``stage`` param) on the job, under :func:`job_log`."""
    with job_log(snakemake):
        module, name = stage_target(getattr(snakemake.params, STAGE_PARAM))
        getattr(importlib.import_module(module), name)(job_of(snakemake))
