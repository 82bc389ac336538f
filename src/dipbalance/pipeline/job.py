"""A job of a workflow rule as its stage function takes it: named inputs, outputs, params and wildcards.

Every stage function of :mod:`dipbalance.pipeline` takes one :class:`Job`. The workflow builds it from the
job Snakemake runs (``workflow/scripts/stage.py``); a test or another driver builds it by hand:

.. code-block:: python

    analyse_set(Job(input={"trials": trials, "gains": gains}, output={"bands": b, "summary": s},
                    params={"simulation": {"base_seed": 1}, "analysis": analysis}))
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = ["Job", "Named"]


class Named(dict):
    """A job's named values (its inputs, outputs, params or wildcards), by key or as attributes
    (``job.input.trials``); a missing name is an error that lists the names there are."""

    def __getattr__(self, name: str):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"no {name!r} among {sorted(self)}") from None


@dataclass(frozen=True)
class Job:
    """One job: ``input`` and ``output`` (each name a path or a list of paths), ``params`` (the config keys
    the rule passes, and values of its own), ``wildcards`` (strings) and ``threads``."""

    input: Mapping = field(default_factory=Named)
    output: Mapping = field(default_factory=Named)
    params: Mapping = field(default_factory=Named)
    wildcards: Mapping = field(default_factory=Named)
    threads: int = 1

    def __post_init__(self):
        for name in ("input", "output", "params", "wildcards"):
            object.__setattr__(self, name, Named(getattr(self, name)))
