"""The config keys a rule passes to its stage, named in the rule.

A rule's params name the keys its stage reads (``params: analysis=keys(config, "analysis", "f_min f_max")``
in ``workflow/rules/*.smk``, through the ``keys`` of ``common.smk``), so that a reader of the rule sees them,
an edit of any other key does not rerun it, and the stage cannot read a key it was not given (the
restricted mapping has none: a ``KeyError`` in the tests' runs). The value is a :class:`ConfigKeys`, a plain
``dict`` of the selected values that also knows the config paths it holds (:attr:`ConfigKeys.paths`), which
``python -m dipbalance_workflow reruns`` reads from the jobs of a study.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["ConfigKeys", "keys", "restrict"]


class ConfigKeys(dict):
    """A selection of the config: the values (a plain nested ``dict``) and the dotted config paths they
    come from (``paths``; a path naming a mapping holds every key below it)."""

    def __init__(self, values: Mapping, paths: Iterable[str]):
        super().__init__(values)
        self.paths = tuple(paths)

    def __reduce__(self):  # pickles (for the scripts) as a plain dict with its paths
        return (ConfigKeys, (dict(self), self.paths))


def restrict(node: Mapping, names: Iterable[str]) -> dict:
    """``node`` restricted to ``names`` (dotted paths below it; a path to a mapping keeps all of it), as a new
    nested plain dict. A path absent from ``node`` (an optional key without a default) is left out."""
    out: dict = {}
    for path in names:
        parts = path.split(".")
        value: Any = node
        for p in parts:
            if not isinstance(value, Mapping) or p not in value:
                break
            value = value[p]
        else:
            target = out
            for p in parts[:-1]:
                target = target.setdefault(p, {})
            target[parts[-1]] = copy.deepcopy(value)
    return out


def _at(config: Mapping, section: str) -> Mapping:
    node: Any = config
    for p in section.split("."):
        node = node[p] if isinstance(node, Mapping) and p in node else {}
    return node


def keys(config: Mapping, section: str, names: str | Iterable[str] | None = None) -> ConfigKeys:
    """The keys ``names`` (space-separated or a list; dotted below ``section``) of the config section
    ``section`` (dotted: ``"analysis.spectral"``), or the whole section when ``names`` is None."""
    node = _at(config, section)
    if names is None:
        return ConfigKeys(copy.deepcopy(dict(node)), [section])
    names = names.split() if isinstance(names, str) else list(names)
    return ConfigKeys(restrict(node, names), [f"{section}.{n}" for n in names])
