"""A Snakemake logger plugin (``--logger progress``, the profiles' default): what a person sees while a study runs
and when a job fails.

- **Progress.** On a terminal, one line redrawn in place: the steps (jobs) done of all, the rules running, the
  time elapsed and an estimate of the time left (:mod:`._run`, :mod:`._console`); elsewhere (a pipe, a file) the
  same text as plain lines, one per 5 % of the jobs and one when a rule starts its first job.
- **Errors in one line.** A job that failed on bad input (the library's expected errors, which
  ``dipbalance_workflow.script.job_log`` ends the job's log with, after their traceback) is
  ``rule <rule> (<wildcards>): <message>``; any other failed job is one line with Snakemake's message and the job's
  log, after the traceback that the executor reports; a config error found while the workflow is parsed (the
  library's error raised by ``workflow/rules/common.smk``) is its message alone, without Snakemake's location
  line and traceback.
- **A closing line**: the steps done and the time, the jobs that failed with their logs, and Snakemake's own
  full log of the run (``.snakemake/log/``, which keeps every message left out here).

Snakemake's routine messages (a block per job, ``Select jobs to execute...``, the header) are left out; every
other message is printed as it is, and so is everything under ``--dryrun``, ``--verbose`` or ``--debug-dag``
(but a config error, which is one line there too). ``--quiet progress`` leaves out the progress (and the closing
line its step count: Snakemake then sends no job or progress events), ``--quiet all`` everything but warnings and
errors. ``--logger-progress-console snakemake`` gives the console back to Snakemake's own handler (its text as it
ships, written by the thread that logs it, where this handler, as every logger plugin, writes from Snakemake's
queue of records a moment later).

The published ``snakemake-logger-plugin-rich`` was evaluated first (docs/architecture.md, *Console*): it draws a
panel of one bar per rule, without a time left, prints nothing of the progress when stderr is not a terminal,
and prints each failed job's whole log (its traceback too).
"""

from __future__ import annotations

import os
import re
import sys
import time
from dataclasses import dataclass, field

from dipbalance_workflow.script import ERRORS_ENV, EXPECTED, job_label, logged_error
from snakemake.logging import DefaultFilter, DefaultFormatter
from snakemake.settings.enums import Quietness
from snakemake_interface_logger_plugins.base import LogHandlerBase
from snakemake_interface_logger_plugins.common import LogEvent
from snakemake_interface_logger_plugins.settings import LogHandlerSettingsBase

from ._console import Console
from ._run import Job, Run, clock

__all__ = ["LogHandler", "LogHandlerSettings", "exception_message"]

#: Snakemake's messages that the progress line and the closing line say instead, or that name each file and rule
#: in turn (``--report``).
ROUTINE = re.compile(
    r"Assuming unrestricted shared filesystem usage|Building DAG of jobs|Using shell:|Select jobs to execute"
    r"|Complete log\(s\):|Elapsed time:|Group jobs: inactive|host:|Exiting because a job execution failed"
    r"|Loading script code for rule \w+$|Adding .+ \(\d+(\.\d+)? [KMGT]?B\)\.$"
)
#: Events whose content the progress line holds, or that a person need not see.
QUIET_EVENTS = {
    LogEvent.WORKFLOW_STARTED,
    LogEvent.JOB_STARTED,
    LogEvent.GROUP_INFO,
    LogEvent.RESOURCES_INFO,
    LogEvent.DEBUG_DAG,
    LogEvent.RULEGRAPH,
}
#: The library's expected errors, by name (an ``error`` event names the exception's class).
EXPECTED_NAMES = {e.__name__ for e in EXPECTED}
#: Snakemake's last word on a run with a failed job; the closing line says it.
RUN_FAILED = "At least one job did not complete successfully."
# the first line of Snakemake's text of an exception: its class, where it was raised, a colon
_WHERE = re.compile(r'^\w+( in (rule \S+ in )?file ".*", line \d+)?:$')


def lock_message(text: str) -> str:
    """Snakemake's multi-line text of its ``LockException`` as one line naming the directory and what to do."""
    lines = [ln.strip() for ln in text.split("\n") if ln.strip()]
    i = next((k for k, ln in enumerate(lines) if ln.endswith("in the following directory:")), None)
    where = f" {lines[i + 1]}" if i is not None and i + 1 < len(lines) else ""
    return (
        f"Error: Directory cannot be locked:{where} is locked by another Snakemake run. Wait for it to end; if none"
        " runs (a killed run leaves its lock behind), remove the lock with --unlock (the same command with"
        " --unlock added), then run again."
    )


def exception_message(text: str) -> str:
    """The message of an exception as Snakemake formats it (``<Class> in file "<f>", line <n>:``, the message,
    then the traceback's ``  File`` lines): the message alone."""
    lines = text.split("\n")
    if _WHERE.match(lines[0]) and len(lines) > 1:
        lines = lines[1:]
    end = next((i for i, ln in enumerate(lines) if ln.startswith('  File "')), len(lines))
    return "\n".join(lines[:end]).strip() or text


@dataclass
class LogHandlerSettings(LogHandlerSettingsBase):
    console: str = field(
        default="progress",
        metadata={
            "help": "progress: the progress line and errors in one line; snakemake: Snakemake's own console output",
            "choices": ["progress", "snakemake"],
            "type": str,  # the annotation is text here (postponed annotations); argparse needs the type itself
        },
    )


class LogHandler(LogHandlerBase):
    def __post_init__(self) -> None:
        self.passive = getattr(self.settings, "console", "progress") == "snakemake"  # Snakemake's handler writes
        s = self.common_settings
        self.stream = sys.stdout if s.stdout else sys.stderr
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.console = Console(self.stream, tty, color=not s.nocolor and os.environ.get("TERM") != "dumb")
        self.own = not (s.dryrun or s.verbose or s.debug_dag)  # else Snakemake's own text
        quiet = set(s.quiet or ())
        self.silent, self.no_progress = Quietness.ALL in quiet, bool(quiet & {Quietness.ALL, Quietness.PROGRESS})
        self._formatter = DefaultFormatter(s.quiet, s.show_failed_logs)
        self._filter = DefaultFilter(s.quiet, s.debug_dag, s.verbose, s.dryrun, s.printshellcmds)
        self.run: Run | None = None
        self.logfile: str | None = None
        self._held: str | None = None  # an executor's exception text, until the job_error event that follows it
        self._closed = False
        if self.own and not self.passive:  # job_log then leaves a failed job's line to this handler
            os.environ[ERRORS_ENV] = "logger"

    @property
    def writes_to_stream(self) -> bool:
        return not self.passive  # else Snakemake adds its own stream handler

    @property
    def writes_to_file(self) -> bool:
        return False

    @property
    def has_filter(self) -> bool:
        return True

    @property
    def has_formatter(self) -> bool:
        return True

    @property
    def needs_rulegraph(self) -> bool:
        return False

    def emit(self, record) -> None:
        if self.passive:
            return
        try:
            with self.console.lock:
                self._emit(record, getattr(record, "event", None))
        except Exception:  # noqa: BLE001 - the logging module's way: report the record that failed, go on
            self.handleError(record)

    def _emit(self, record, event) -> None:
        if self._held is not None and event not in (LogEvent.JOB_ERROR, LogEvent.ERROR):
            self._flush_held()
        if event == LogEvent.ERROR:
            self._error(record)
        elif not self.own or event == LogEvent.GROUP_ERROR:
            self._snakemake(record)
        elif event is None:
            self._message(record)
        elif event == LogEvent.RUN_INFO:
            self._plan(record)
        elif event == LogEvent.JOB_INFO:
            if self.run is not None:
                job = Job(record.rule_name, dict(record.wildcards or {}), list(record.log or []), time.monotonic())
                self.run.started(record.jobid, job)
                self._progress()
        elif event == LogEvent.JOB_FINISHED:
            if self.run is not None:
                self.run.ended(record.job_id, time.monotonic())
        elif event == LogEvent.PROGRESS:
            if self.run is not None:
                self.run.done, self.run.total = int(record.done), int(record.total)
                self._progress()
        elif event == LogEvent.JOB_ERROR:
            self._job_error(record)
        elif event == LogEvent.SHELLCMD:
            if self.common_settings.printshellcmds and getattr(record, "shellcmd", None):
                self.console.print(record.shellcmd)
        elif event not in QUIET_EVENTS:
            self._snakemake(record)

    def _snakemake(self, record) -> None:
        """The record as Snakemake's own console handler prints it."""
        if self._filter.filter(record):
            text = self._formatter.format(record)
            if text and text != "None":
                self.console.print(text, _kind(record))

    def _message(self, record) -> None:
        text = record.getMessage()
        if not text or text == "None":
            return
        if text.startswith("Complete log(s):"):
            self.logfile = os.path.relpath(text.split(":", 1)[1].strip())
        if text.startswith("Building DAG of jobs") and not self.no_progress:
            self.console.status(lambda: "building the DAG of jobs")
        if ROUTINE.match(text) or (self.silent and record.levelno < 30):
            return
        self.console.print(text, _kind(record))

    def _plan(self, record) -> None:
        self.run = Run(start=time.monotonic())
        self.run.plan(getattr(record, "stats", None) or {}, time.monotonic())
        self.console.status(None)
        if self.no_progress:
            return
        self.console.print(record.getMessage().rstrip("\n"))
        if self.console.tty:
            self.console.status(lambda: self.run.line(time.monotonic()))
        else:
            self.console.print(self.run.line(time.monotonic()))

    def _progress(self) -> None:
        if self.no_progress:
            return
        if self.console.tty:
            self.console.refresh()
        elif self.run.milestone():
            self.console.print(self.run.line(time.monotonic()))

    def _job_error(self, record) -> None:
        """One line: the rule, its wildcards and the expected error that ended its log; for any other failure
        Snakemake's message (after the exception an executor reported, held until now) and the job's log."""
        job = self.run.ended(record.jobid, time.monotonic(), ok=False) if self.run is not None else None
        logs = list(getattr(record, "log", None) or [])
        label = job_label(record.rule_name, job.wildcards if job is not None else {})
        message = logged_error(logs)
        if message is not None:
            self._held = None
            self.console.print(f"{label}: {message}", "error")
            return
        self._flush_held()
        where = f" (log: {', '.join(logs)})" if logs else ""
        text = getattr(record, "rule_msg", None) or "failed"
        # an executor's message may name the job already (the warm executor's "rule r (w): its worker ...")
        line = text if text.startswith(f"{label}: ") else f"{label}: {text}"
        self.console.print(f"{line}{where}", "error")

    def _error(self, record) -> None:
        """An exception Snakemake reports: the library's expected errors as their message alone; in this
        handler's own mode, the end of a run with a failed job left to the closing line, and an executor's
        exception of a job held until its job_error event."""
        text, name = record.getMessage(), getattr(record, "exception", None)
        if name in EXPECTED_NAMES:
            self.console.print(exception_message(text), "error")
        elif not self.own:
            self.console.print(text, "error")
        elif name == "LockException":
            self.console.print(lock_message(text), "error")
        elif name == "WorkflowError" and exception_message(text) == RUN_FAILED:
            return
        elif name == "RuleException":
            self._flush_held()
            self._held = text
        else:
            self.console.print(text, "error")

    def _flush_held(self) -> None:
        if self._held is not None:
            text, self._held = self._held, None
            self.console.print(text, "error")

    def close(self) -> None:
        """The closing line of a run (once: Snakemake may close a handler twice)."""
        if not self._closed and not self.passive:
            self._closed = True
            with self.console.lock:
                self._flush_held()
                self.console.status(None)
                if self.own and self.run is not None and not self.silent:
                    for line in self._closing(time.monotonic()):
                        self.console.print(line, "error" if line.startswith(("failed", "stopped")) else "")
            self.console.close()
        super().close()

    def _closing(self, now: float) -> list[str]:
        run, lines = self.run, []
        if run.failed:
            named = [f"{job_label(j.rule, j.wildcards)} (log: {', '.join(j.log) or '-'})" for j in run.failed[:5]]
            more = f"; and {len(run.failed) - 5} more" if len(run.failed) > 5 else ""
            lines.append(f"failed: {len(run.failed)} job{'s' * (len(run.failed) > 1)}: {'; '.join(named)}{more}")
        where = f"; Snakemake's full log: {self.logfile}" if self.logfile else ""
        if self.no_progress and not run.failed:  # Snakemake sends no job or progress events under --quiet progress
            lines.append(f"ended after {clock(now - run.start)}{where}")
            return lines
        state = "finished" if run.done >= run.total and not run.failed else "stopped after"
        lines.append(f"{state} {run.done} of {run.total} steps in {clock(now - run.start)}{where}")
        return lines


def _kind(record) -> str:
    return "error" if record.levelno >= 40 else "warning" if record.levelno >= 30 else ""
