"""Editing one config key or one library module of a finished study, and what a dry run then plans.

Used by tests/test_stages.py to check the rerun matrix of :mod:`dipbalance.pipeline.stages` against
Snakemake itself: a job whose reason is changed params (a setting or a ``code`` digest) is one that
the edit reruns directly; one whose inputs are "updated by another job" follows from those.
"""

from __future__ import annotations

import base64
import copy
import json
import re
import subprocess
import sys
from pathlib import Path

import yaml
from workflow_helpers import ROOT, env, snakemake, write_config

from dipbalance.core.errors import ConfigError
from dipbalance.pipeline.config import _leaves as schema_leaves
from dipbalance.pipeline.config import check_config, load_schema

SCHEMA = load_schema(ROOT / "workflow/schemas/config.schema.yaml")

#: Reasons of a job that the edit itself reruns (not one that follows from another job's rerun).
DIRECT = ("Params have changed", "Code has changed", "Set of input files has changed", "Missing output files")


class CannotEditAlone(Exception):
    """The key cannot be changed on its own into another valid config (the message says why)."""


# Keys whose every other value breaks another part of the config, with the reason (a test checks that
# the config check really rejects the edit the generic rule below would make).
NOT_ALONE = {
    "analysis.f_min": "the band centres must be those of the human curves",
    "analysis.f_max": "the band centres must be those of the human curves",
    "analysis.f_step": "the band centres must be those of the human curves",
    "analysis.spectral.fs": "the spectral bins must be those of the human curves",
    "analysis.spectral.window_s": "the spectral bins must be those of the human curves",
    "analysis.spectral.nfft_factor": "the spectral bins must be those of the human curves",
    "analysis.spectral.f_min": "the spectral bins must be those of the human curves",
    "analysis.spectral.f_max": "the spectral bins must be those of the human curves",
}


def _get(cfg, path):
    node = cfg
    for p in path.split("."):
        node = node[p]
    return node


def _set(cfg, path, value):
    parts = path.split(".")
    node = cfg
    for p in parts[:-1]:
        node = node[p]
    node[parts[-1]] = value


def _schema_at(path: str) -> list[dict]:
    from dipbalance.pipeline.config import _property_schemas

    leaves = schema_leaves(SCHEMA, SCHEMA)
    for part in path.split("."):
        leaves = [x for s in _property_schemas(leaves, part) for x in schema_leaves(SCHEMA, s)]
    return leaves


def _enum(path: str) -> list:
    for s in _schema_at(path):
        if s.get("enum"):
            return list(s["enum"])
    return []


def edited(cfg: dict, path: str, bodies=()) -> dict:
    """``cfg`` with the leaf ``path`` given another value that the config check accepts (a number is
    tried 5 % up, then down; an enum's other values in order), or :class:`CannotEditAlone` with the reason."""
    if path in NOT_ALONE:
        raise CannotEditAlone(NOT_ALONE[path])
    errors = []
    v = _get(cfg, path)
    n_choices = len([c for c in _enum(path) if c != v and not isinstance(v, list)])
    tries = [(1.05, k) for k in range(n_choices)] if n_choices else [(1.05, 0), (0.95, 0)]
    for factor, choice in tries:
        new = _edited(cfg, path, bodies, factor, choice)
        try:
            check_config(new, ROOT / "workflow/schemas/config.schema.yaml", ROOT)
            return new
        except ConfigError as e:
            errors.append(str(e))
    raise CannotEditAlone("; ".join(dict.fromkeys(errors)))


def _edited(cfg: dict, path: str, bodies, factor: float, choice: int = 0) -> dict:
    new = copy.deepcopy(cfg)
    v = _get(cfg, path)
    choices = [c for c in _enum(path) if c != v and not isinstance(v, list)]
    if choices:
        out = choices[choice]
    elif path.endswith(".body_model") and isinstance(v, str):
        out = next(b for b in cfg["body_models"] if b != v)
    elif isinstance(v, bool):
        out = not v
    elif v is None:
        out = 3.0 if factor > 1 else 0.5  # analysis.outlier_sd; a fraction (recordings.estimator.min_gof)
    elif isinstance(v, int):
        out = v + 1
    elif isinstance(v, float):
        out = v * factor
    elif isinstance(v, str):
        if path.endswith((".file", ".subjects")):
            raise CannotEditAlone("a path of an input file: its content is the input")
        out = v + " (edited)"
    elif isinstance(v, list) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        out = [v[0] * factor if isinstance(v[0], float) else v[0] + 1, *v[1:]]
        out = sorted(out) if v == sorted(v) else out
    elif isinstance(v, list) and v and all(isinstance(x, str) for x in v):
        extra = [c for c in (_enum(path + ".0") or _items_enum(path) or list(bodies)) if c not in v]
        if not extra:
            raise CannotEditAlone("every allowed value is already in the list")
        out = [*v, extra[0]]
    elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
        out = [copy.deepcopy(v[0]), *copy.deepcopy(v[1:])]
        k = next(iter(out[0]))
        out[0][k] = out[0][k] * factor if isinstance(out[0][k], float) else out[0][k]
        if out == v:
            raise CannotEditAlone("no number to change in the first item")
    elif isinstance(v, list) and not v:
        raise CannotEditAlone("an empty list (adding an item is a structural edit)")
    else:
        raise CannotEditAlone(f"no rule for a value like {v!r}")
    _set(new, path, out)
    return new


def _items_enum(path: str) -> list:
    for s in _schema_at(path):
        items = s.get("items")
        if isinstance(items, dict) and items.get("enum"):
            return list(items["enum"])
    return []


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
