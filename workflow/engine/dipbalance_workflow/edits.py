"""A config edited at one key: another value of that key that the config check accepts.

What ``python -m dipbalance_workflow reruns KEY`` dry-runs for a key that decides which jobs exist, and what
``tests/test_contract.py`` edits to check the rules' keys against Snakemake itself. The value is the key's next
one by a generic rule (another enum value, a number 5 % up or down, a list with one more item, ...), checked by
the study's own config validation.
"""

from __future__ import annotations

import copy
from pathlib import Path

from dipbalance.core.errors import ConfigError
from dipbalance.pipeline.config import _leaves as schema_leaves
from dipbalance.pipeline.config import _property_schemas, check_config, load_schema

__all__ = ["CannotEditAlone", "NOT_ALONE", "edited"]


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


def _schema_at(schema: dict, path: str) -> list[dict]:
    leaves = schema_leaves(schema, schema)
    for part in path.split("."):
        leaves = [x for s in _property_schemas(leaves, part) for x in schema_leaves(schema, s)]
    return leaves


def _enum(schema: dict, path: str) -> list:
    for s in _schema_at(schema, path):
        if s.get("enum"):
            return list(s["enum"])
    return []


def edited(cfg: dict, path: str, workdir, bodies=()) -> dict:
    """``cfg`` with the leaf ``path`` given another value that the config check of the workflow in ``workdir``
    accepts (a number is tried 5 % up, then down, in a list of numbers the first nonzero one; an enum's other
    values in order), or :class:`CannotEditAlone` with the reason."""
    if path in NOT_ALONE:
        raise CannotEditAlone(NOT_ALONE[path])
    schema_path = Path(workdir) / "workflow/schemas/config.schema.yaml"
    schema = load_schema(schema_path)
    errors = []
    v = _get(cfg, path)
    n_choices = len([c for c in _enum(schema, path) if c != v and not isinstance(v, list)])
    tries = [(1.05, k) for k in range(n_choices)] if n_choices else [(1.05, 0), (0.95, 0)]
    for factor, choice in tries:
        new = _edited(schema, cfg, path, bodies, factor, choice)
        try:
            check_config(new, schema_path, workdir)
            return new
        except ConfigError as e:
            errors.append(str(e))
    raise CannotEditAlone("; ".join(dict.fromkeys(errors)))


def _edited(schema: dict, cfg: dict, path: str, bodies, factor: float, choice: int = 0) -> dict:
    new = copy.deepcopy(cfg)
    v = _get(cfg, path)
    choices = [c for c in _enum(schema, path) if c != v and not isinstance(v, list)]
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
        k = next((k for k, x in enumerate(v) if x), 0)  # the first nonzero number (0 scaled is 0)
        out = [*v[:k], v[k] * factor if isinstance(v[k], float) and v[k] else v[k] + 1, *v[k + 1 :]]
        out = sorted(out) if v == sorted(v) else out
    elif isinstance(v, list) and v and all(isinstance(x, str) for x in v):
        extra = [c for c in (_enum(schema, path + ".0") or _items_enum(schema, path) or list(bodies)) if c not in v]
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


def _items_enum(schema: dict, path: str) -> list:
    for s in _schema_at(schema, path):
        items = s.get("items")
        if isinstance(items, dict) and items.get("enum"):
            return list(items["enum"])
    return []
