"""A local Snakemake executor that runs the Python ``script:`` jobs in warm worker processes.

Snakemake's own local executor starts a new Python interpreter for every ``script:`` job, which then imports
its libraries again (numpy, scipy, pandas, matplotlib: seconds per job). This executor (``--executor warm``, the
profiles' default) runs each such job in one of ``--cores`` long-lived worker processes forked from a forkserver
that has imported those libraries once (:mod:`._pool`); the script sees the same ``snakemake`` object as under
Snakemake's ``script:`` and runs unchanged. Every other job (``shell:``, ``run:``, a group, a shadow rule, a
job with a benchmark, a conda or container environment, or a cached rule) goes to Snakemake's local executor
as it ships. Without this plugin (``--executor local``) the workflow runs the same jobs, more slowly.

Differences from ``script:`` under the local executor: a worker has one BLAS thread whatever the job's
``threads`` (a job that wants more starts processes of its own), and the job's ``resources.tmpdir`` is not
exported as ``TMPDIR``.

What the forkserver imports is derived, not listed: every module the workflow's Python scripts import at their
top level, and ``--warm-preload`` modules besides. ``--warm-trace DIR`` records every job it runs (script,
``snakemake`` object, inputs, outputs), so that the same jobs can be run again without Snakemake.
"""

from __future__ import annotations

import ast
import pickle
from dataclasses import dataclass, field
from pathlib import Path

from dipbalance_workflow.script import job_name
from snakemake_interface_executor_plugins.executors.base import SubmittedJobInfo
from snakemake_interface_executor_plugins.executors.real import RealExecutor
from snakemake_interface_executor_plugins.registry import ExecutorPluginRegistry
from snakemake_interface_executor_plugins.settings import CommonSettings, ExecMode, ExecutorSettingsBase

from ._pool import Outcome, Pool

__all__ = ["Executor", "ExecutorSettings", "common_settings"]

common_settings = CommonSettings(
    non_local_exec=False,
    implies_no_shared_fs=False,
    job_deploy_sources=False,
    pass_envvar_declarations_to_cmd=True,
    auto_deploy_default_storage_provider=False,
)


@dataclass
class ExecutorSettings(ExecutorSettingsBase):
    preload: list[str] | None = field(
        default=None,
        metadata={
            "help": "Modules the workers import before their first job, besides the scripts' imports.",
            "nargs": "+",
            "type": str,
            # without parse_func, the plugin interface applies "type" to the whole list (its repr: one character
            # a module name); parse_func gets the list itself
            "parse_func": list,
            "unparse_func": " ".join,
        },
    )
    trace: str | None = field(
        default=None,
        metadata={
            "help": "A directory to record each job in (its script, snakemake object, inputs and outputs, pickled)"
            " so that it can be run again without Snakemake (make bench's floor of the whole study).",
            "type": str,
        },
    )


def script_imports(path: Path) -> list[str]:
    """The modules a Python script imports at its top level (``import a.b``, ``from a.b import c``)."""
    try:
        tree = ast.parse(path.read_text(), filename=str(path))
    except (OSError, SyntaxError):
        return []
    out = []
    for node in tree.body:
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append(node.module)
    return out


def rule_script(rule) -> Path | None:
    """The Python script of a ``script:`` rule (resolved as Snakemake resolves it: relative to the file that
    defines the rule), else None."""
    script = getattr(rule, "script", None)
    if not isinstance(script, str) or not script.endswith(".py") or "{" in script:
        return None
    path = Path(script)
    if not path.is_absolute():
        path = Path(rule.basedir.get_path_or_uri(secret_free=True)) / path
    return path.resolve()


def _runs_warm(job, caching: bool) -> bool:
    """Whether this executor runs ``job`` (a single job of a Python script, with nothing that Snakemake's own
    executor sets up around it: a shadow directory, a benchmark, a software environment, the output cache
    when ``caching``)."""
    if job.is_group() or rule_script(job.rule) is None:
        return False
    env = job.conda_env or job.env_modules or job.is_containerized
    cached = caching and bool(job.rule.cache and job.rule.cache.output)
    return not (job.is_shadow or job.benchmark or env or cached)


class Executor(RealExecutor):
    def __post_init__(self):
        self._local = ExecutorPluginRegistry().get_plugin("local").executor(self.workflow, self.logger)
        settings = self.workflow.executor_settings
        scripts = {p for r in self.workflow.rules if (p := rule_script(r)) is not None and p.exists()}
        preload = [m for p in sorted(scripts) for m in script_imports(p)]
        preload += list(getattr(settings, "preload", None) or [])
        self._pool = Pool(self.cores, list(dict.fromkeys(preload)))
        self._caching = getattr(getattr(self.workflow, "workflow_settings", None), "cache", None) is not None
        self._trace = Path(settings.trace) if getattr(settings, "trace", None) else None

    @property
    def cores(self):
        return self.workflow.resource_settings.cores

    def get_exec_mode(self):
        return ExecMode.SUBPROCESS

    def get_python_executable(self):
        return self._local.get_python_executable()

    def run_job(self, job):
        if not _runs_warm(job, self._caching):
            return self._local.run_job(job)
        path = rule_script(job.rule)
        from snakemake.iocontainers import Snakemake

        self.workflow.async_run(job.prepare())
        smk = Snakemake(
            job.input,
            job.output,
            job.params,
            job.wildcards,
            job.threads,
            job.resources,
            job.log,
            self.workflow.config,
            job.rule.name,
            None,
            str(path.parent),
        )
        info = SubmittedJobInfo(job=job)
        if self._trace is not None:
            self._record(job, path, smk)
        name = job_name(smk)
        self._pool.submit(str(path), smk, lambda outcome: self._done(info, outcome, name))
        self.report_job_submission(info)

    def _record(self, job, path: Path, smk) -> None:
        self._trace.mkdir(parents=True, exist_ok=True)
        record = {"rule": job.rule.name, "script": str(path), "snakemake": smk}
        record.update(input=[str(f) for f in job.input], output=[str(f) for f in job.output])
        with open(self._trace / f"job_{job.jobid:06d}.pkl", "wb") as f:
            pickle.dump(record, f)

    def _done(self, info: SubmittedJobInfo, outcome: Outcome, name: str) -> None:
        """Report a job's ``outcome`` to Snakemake; a job whose worker died (``lost``) in one line that names the
        job (``name``, :func:`dipbalance_workflow.script.job_name`), as a script's own expected error does."""
        if outcome.status == "ok":
            self.report_job_success(info)
            return
        if outcome.traceback:
            self.logger.error(outcome.traceback.rstrip())
        msg = f"{name}: {outcome.message}" if outcome.status == "lost" else outcome.message
        self.report_job_error(info, msg=msg)

    def handle_job_success(self, job):
        pass

    def handle_job_error(self, job):
        pass

    def shutdown(self):
        self._pool.shutdown()
        self._local.shutdown()

    def cancel(self):
        self._pool.shutdown(kill=True)
        self._local.cancel()
