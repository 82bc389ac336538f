"""Editing one config key (dipbalance_workflow.edits) or one library module of a finished study, and what a dry
run then plans.

Used by tests/test_contract.py to check what the rules name against Snakemake itself: a job whose reason is
changed params (a setting or a ``code`` digest) is one that the edit reruns directly; one whose inputs are
"updated by another job" follows from those.
"""

from __future__ import annotations

import base64
import json
import re
import subprocess
import sys
from pathlib import Path

import yaml
from dipbalance_workflow.edits import CannotEditAlone, edited  # noqa: F401 - the edits the CLI makes too
from workflow_helpers import env, snakemake, write_config

#: Reasons of a job that the edit itself reruns (not one that follows from another job's rerun).
DIRECT = ("Params have changed", "Code has changed", "Set of input files has changed", "Missing output files")


_JOB = re.compile(r"^(?:local)?(?:rule|checkpoint) (\w+):$")


def planned(text: str) -> dict[str, set[str]]:
    """Rule -> the reasons of its planned jobs, from a dry run's job listing."""
    out: dict[str, set[str]] = {}
    rule = None
    for line in text.splitlines():
        m = _JOB.match(line.strip())
        if m:
            rule = m.group(1)
        elif rule and line.strip().startswith("reason:"):
            out.setdefault(rule, set()).add(line.strip()[len("reason: ") :])
            rule = None
    out.pop("all", None)
    return out


def direct_rules(text: str) -> set[str]:
    """The rules with a job that the edit reruns itself (:data:`DIRECT` reasons)."""
    return {r for r, reasons in planned(text).items() if any(any(d in x for d in DIRECT) for x in reasons)}


def dry_run(workdir: Path, cfg: dict, name: str = "edited.yaml") -> str:
    path = write_config(workdir, cfg, name)
    r = snakemake(workdir, "--configfile", str(path), "-n", "--nolock", "--cores", "1")
    return r.stdout + r.stderr


def _output_rules(workdir: Path) -> dict[str, str]:
    """Output path -> the rule that wrote it, from Snakemake's job metadata (``.snakemake/metadata``:
    one file per output, named by its base64-encoded path, split into folders when long)."""
    root = Path(workdir) / ".snakemake/metadata"
    out = {}
    for f in root.rglob("*"):
        if f.is_file():
            name = "".join(f.relative_to(root).parts)
            out[base64.b64decode(name).decode()] = json.loads(f.read_text())["rule"]
    return out


def param_changes(workdir: Path, cfgfile: Path) -> set[str]:
    """The rules whose recorded params (settings or ``code``) differ from what the workflow would now
    pass: Snakemake's own ``--list-changes params`` (tests/list_param_changes.py), for every job of the
    study, downstream ones too (a dry run names one reason per job: downstream of a rerun, "input updated")."""
    cmd = [sys.executable, str(Path(__file__).parent / "list_param_changes.py")]
    cmd += ["--configfile", str(cfgfile), "--list-changes", "params", "--nolock", "--cores", "1"]
    r = subprocess.run(cmd, cwd=workdir, env=env(workdir), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    rules = _output_rules(workdir)
    paths = [ln.strip() for ln in r.stdout.splitlines() if ln.strip().startswith("results/")]
    unknown = [p for p in paths if p not in rules]
    assert not unknown, f"outputs without job metadata: {unknown[:3]}"
    return {rules[p] for p in paths}


def config_param_changes(workdir: Path, cfg: dict, name: str) -> set[str]:
    return param_changes(workdir, write_config(workdir, cfg, name))


def module_param_changes(workdir: Path, module_file: Path, cfgfile: Path) -> set[str]:
    """Append a statement (a comment to C) to ``module_file`` (a file of the copy's library), list the param
    changes, restore it."""
    original = module_file.read_bytes()
    comment = b"\n/* an edit */\n" if module_file.suffix == ".c" else b"\n_AN_EDIT = 1\n"
    try:
        module_file.write_bytes(original + comment)
        return param_changes(workdir, cfgfile)
    finally:
        module_file.write_bytes(original)


def load(path: Path) -> dict:
    return yaml.safe_load(Path(path).read_text())
