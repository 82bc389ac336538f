"""What an edit of a config key or of a library module reruns, read from the workflow itself.

Nothing here is listed by hand. Every rule names the config keys it passes (its params are
:class:`~dipbalance_workflow.keys.ConfigKeys`, also those an input function returns per job), and every
rule's script and stage module name the library modules they import (the ``code`` digest of its ``stage``
param, :mod:`.digest`). This module loads a study's rules through Snakemake's API, lists the study's jobs
with a dry run of all of it (``--forceall``), evaluates each job's per-job params, and so knows, for every
config leaf, the jobs whose params hold it; the rule graph (``--rulegraph``) gives what depends on them.
``python -m dipbalance_workflow reruns`` prints it; ``tests/test_reruns.py`` checks it against what Snakemake
itself reruns after each edit.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import yaml

from .digest import script_modules
from .keys import ConfigKeys
from .script import STAGE_PARAM, stage_target

__all__ = [
    "Study",
    "load_rules",
    "load_study",
    "leaf_paths",
    "key_holds",
    "parse_jobs",
    "parse_rulegraph",
    "planned_jobs",
    "planned_by_rule",
    "describe",
    "describe_edit",
]


def leaf_paths(config: Mapping, prefix: str = "") -> list[str]:
    """Every leaf of ``config`` as a dotted path (a list is one leaf)."""
    out = []
    for k, v in config.items():
        p = f"{prefix}{k}"
        out += leaf_paths(v, p + ".") if isinstance(v, Mapping) and v else [p]
    return out


def key_holds(path: str, leaf: str) -> bool:
    """Whether the config path ``path`` (a mapping's path holds every key below it) holds ``leaf``."""
    return leaf == path or leaf.startswith(path + ".")


def paths_of(value) -> set[str]:
    """The config paths of every :class:`ConfigKeys` in a param value (nested in mappings and lists too)."""
    if isinstance(value, ConfigKeys):
        return set(value.paths)
    if isinstance(value, Mapping):
        return set().union(*(paths_of(v) for v in value.values())) if value else set()
    if isinstance(value, (list, tuple)):
        return set().union(*(paths_of(v) for v in value)) if value else set()
    return set()


_JOB = re.compile(r"^(?:local)?(?:rule|checkpoint) (\w+):$")


def parse_jobs(text: str) -> list[tuple[str, dict[str, str]]]:
    """``(rule, wildcards)`` of every job a dry run lists."""
    out: list[tuple[str, dict[str, str]]] = []
    for line in text.splitlines():
        s = line.strip()
        m = _JOB.match(s)
        if m:
            out.append((m.group(1), {}))
        elif s.startswith("wildcards: ") and out:
            out[-1][1].update(kv.split("=", 1) for kv in s[len("wildcards: ") :].split(", "))
    return [(r, w) for r, w in out if r != "all"]


def parse_rulegraph(dot: str) -> dict[str, set[str]]:
    """Rule -> the rules that consume its outputs, from ``snakemake --rulegraph`` (graphviz dot)."""
    names = dict(re.findall(r'^\s*(\d+)\[label = "(\w+)"', dot, flags=re.M))
    out: dict[str, set[str]] = {n: set() for n in names.values()}
    for a, b in re.findall(r"^\s*(\d+) -> (\d+)", dot, flags=re.M):
        out[names[a]].add(names[b])
    return out


@dataclass
class Study:
    """A study's rules and jobs: for each rule, the config paths its jobs' params hold and the library modules
    its script and stage can load, and which rules consume each rule's outputs."""

    config: dict
    paths: dict[str, dict[tuple, set[str]]]  # rule -> {job wildcards (sorted items): paths}
    modules: dict[str, set[str]]
    consumers: dict[str, set[str]]

    def reruns(self, leaf: str) -> dict[str, int]:
        """Rule -> how many of its jobs hold ``leaf`` in their params (rules holding it in none left out)."""
        out = {}
        for rule, jobs in self.paths.items():
            n = sum(any(key_holds(p, leaf) for p in ps) for ps in jobs.values())
            if n:
                out[rule] = n
        return out

    def downstream(self, rules: Iterable[str]) -> list[str]:
        """Every rule that depends on the outputs of ``rules`` (not themselves), in rule order."""
        seen, todo = set(rules), list(rules)
        while todo:
            for c in self.consumers.get(todo.pop(), ()):
                if c not in seen:
                    seen.add(c)
                    todo.append(c)
        return [r for r in self.paths if r in seen - set(rules)]

    def module_reruns(self, module: str) -> list[str]:
        """The rules whose stage's code digest holds ``module``."""
        return [r for r, mods in self.modules.items() if module in mods]

    def to_json(self) -> str:
        """The study as JSON (:meth:`from_json` reads it back)."""
        return json.dumps(
            {
                "config": self.config,
                "paths": {
                    r: [[list(map(list, k)), sorted(v)] for k, v in jobs.items()] for r, jobs in self.paths.items()
                },
                "modules": {r: sorted(v) for r, v in self.modules.items()},
                "consumers": {r: sorted(v) for r, v in self.consumers.items()},
            }
        )

    @classmethod
    def from_json(cls, text: str) -> Study:
        d = json.loads(text)
        paths = {r: {tuple(map(tuple, k)): set(v) for k, v in jobs} for r, jobs in d["paths"].items()}
        modules = {r: set(v) for r, v in d["modules"].items()}
        return cls(d["config"], paths, modules, {r: set(v) for r, v in d["consumers"].items()})


def _snakemake(workdir: Path, configfile: Path, *args: str) -> str:
    cmd = [sys.executable, "-m", "snakemake", "--configfile", str(configfile), "--cores", "1", "--nolock", *args]
    r = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr[-3000:]}")
    return r.stdout + r.stderr


def load_rules(workdir: Path, configfile: Path):
    """The parsed workflow (its validated config and rules), through Snakemake's API."""
    from snakemake.api import SnakemakeApi
    from snakemake.settings.enums import Quietness
    from snakemake.settings.types import ConfigSettings, OutputSettings, ResourceSettings

    cwd = os.getcwd()  # the API changes into the workdir
    try:
        with SnakemakeApi(OutputSettings(quiet={Quietness.ALL})) as api:
            wapi = api.workflow(
                resource_settings=ResourceSettings(cores=1),
                config_settings=ConfigSettings(configfiles=[configfile]),
                snakefile=workdir / "Snakefile",
                workdir=workdir,
            )
            wf = wapi._workflow  # the parsed workflow (the API's own loader)
            return dict(wf.config), list(wf.rules)
    finally:
        os.chdir(cwd)


def _job_paths(rule, wildcards: dict) -> set[str]:
    from snakemake.iocontainers import Wildcards

    w = Wildcards(fromdict=wildcards)
    out: set[str] = set()
    for value in rule.params:
        out |= paths_of(value(w) if callable(value) else value)
    return out


def load_study(workdir, configfile) -> Study:
    """The :class:`Study` of ``configfile`` run by the workflow in ``workdir`` (its Snakefile)."""
    workdir, configfile = Path(workdir).resolve(), Path(configfile).resolve()
    config, rules = load_rules(workdir, configfile)
    by_name = {r.name: r for r in rules if r.name != "all"}
    jobs = parse_jobs(_snakemake(workdir, configfile, "-n", "-F"))
    paths: dict[str, dict[tuple, set[str]]] = {name: {} for name in by_name}
    for rule, wc in jobs:
        paths[rule][tuple(sorted(wc.items()))] = _job_paths(by_name[rule], wc)
    modules = {}
    for name, r in by_name.items():
        script = getattr(r, "script", None)
        modules[name] = set()
        if isinstance(script, str) and script.endswith(".py"):
            stage = getattr(r.params, STAGE_PARAM, None)
            named = [stage_target(stage)[0]] if isinstance(stage, Mapping) else []
            modules[name] = script_modules(Path(r.basedir.get_path_or_uri(secret_free=True)) / script, named)
    consumers = parse_rulegraph(_snakemake(workdir, configfile, "--rulegraph", "-F"))
    return Study(config=config, paths=paths, modules=modules, consumers=consumers)


def _jobs(n: int, what: str = "") -> str:
    return f"{n} {what}{'job' if n == 1 else 'jobs'}"


def planned_jobs(text: str) -> dict[str, tuple[str, str]]:
    """Output -> (rule, ``"new"`` if its outputs are missing else ``"rerun"``) of every job a dry run lists."""
    out: dict[str, tuple[str, str]] = {}
    rule = output = None
    for line in text.splitlines():
        s = line.strip()
        m = _JOB.match(s)
        if m:
            rule, output = (None if m.group(1) == "all" else m.group(1)), None
        elif rule and s.startswith("output: "):
            output = s[len("output: ") :]
        elif rule and output and s.startswith("reason: "):
            out[output] = (rule, "new" if s.startswith("reason: Missing output files") else "rerun")
            rule = None
    return out


def planned_by_rule(jobs: Mapping[str, tuple[str, str]]) -> dict[str, dict[str, int]]:
    """Rule -> {"new": n, "rerun": n} of :func:`planned_jobs`."""
    out: dict[str, dict[str, int]] = {}
    for rule, kind in jobs.values():
        out.setdefault(rule, {"new": 0, "rerun": 0})[kind] += 1
    return out


def describe_edit(leaf: str, value, planned: Mapping[str, Mapping[str, int]], pending: int = 0) -> str:
    """What a dry run of the study with ``leaf`` set to ``value`` plans beyond the ``pending`` jobs a dry run of
    the unedited study plans, in words."""
    before = f" (beyond the {_jobs(pending)} the study has pending without it)" if pending else ""
    if not planned:
        return f"editing {leaf} (e.g. to {value!r}) reruns nothing{before}"
    parts = []
    for rule, c in planned.items():
        what = [_jobs(c["new"], "new ")] if c["new"] else []
        what += [_jobs(c["rerun"], "rerun ")] if c["rerun"] else []
        parts.append(f"{rule} ({', '.join(what)})")
    return f"editing {leaf} (e.g. to {value!r}) runs{before}: {', '.join(parts)}"


def describe(study: Study, leaf: str, workdir=None, configfile=None) -> str:
    """``editing KEY reruns: rule (n jobs), ...; then what depends on them: ...`` in words. A key that no job's
    params hold decides which jobs exist: with ``workdir`` and ``configfile`` its edit is dry-run
    (:func:`dipbalance_workflow.edits.edited` picks the new value) and the planned jobs are named by rule."""
    direct = study.reruns(leaf)
    if direct:
        first = ", ".join(f"{r} ({_jobs(n)})" for r, n in direct.items())
        after = study.downstream(direct)
        return f"editing {leaf} reruns: {first}" + (f"; then what depends on them: {', '.join(after)}" if after else "")
    if workdir is None:
        return f"editing {leaf} reruns no job through its params (it may add or remove jobs: a dry run shows which)"
    from .edits import CannotEditAlone, edited

    try:
        new = edited(study.config, leaf, workdir, bodies=list(study.config.get("body_models", {})))
    except CannotEditAlone as why:
        return f"editing {leaf} reruns no job through its params; it cannot be changed on its own ({why})"
    value = new
    for part in leaf.split("."):
        value = value[part]
    base = planned_jobs(_snakemake(Path(workdir), Path(configfile), "-n"))
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", dir=workdir, delete=False) as f:
        yaml.safe_dump(new, f, sort_keys=False)
    try:
        jobs = planned_jobs(_snakemake(Path(workdir), Path(f.name), "-n"))
    finally:
        os.unlink(f.name)
    extra = {o: j for o, j in jobs.items() if base.get(o) != j}
    return describe_edit(leaf, value, planned_by_rule(extra), len(base))
