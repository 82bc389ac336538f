"""A workaround for Snakemake 9's job metadata, installed by ``workflow/rules/common.smk``.

To compare a job's params with those recorded for its outputs, Snakemake 9 serialises each param
with ``PersistenceBase._serialize_param``. Whenever pandas is installed that is
``_serialize_param_pandas``, which starts with ``import pandas`` so that DataFrames, Series and
Indexes can be hashed. A workflow whose params are plain Python values (as ours are) thereby
imports pandas in every Snakemake run, 0.3 s of a 3-s no-op rerun (``python -X importtime -m
snakemake``, ``docs/speed.md``).

:func:`lazy_pandas_params` replaces the property by one that uses Snakemake's serialiser only
once pandas has been imported (by a job, say) and the builtin one before: a value cannot be a
pandas object otherwise. Every value
is serialised exactly as before (``tests/test_persistence.py`` compares the serialisers). The patch is on
the class, because the persistence object does not exist yet when the Snakefile is parsed. It was
written for Snakemake 9.27.1 (:data:`.workarounds.WRITTEN_FOR`) and raises if the class lacks a
method it uses; ``DIPBALANCE_WITHOUT=lazy_pandas`` switches it off (``make bench`` measures both).
"""

from __future__ import annotations

import sys

from snakemake.persistence import PersistenceBase

from ..core.errors import ConfigError
from .workarounds import WRITTEN_FOR

__all__ = ["lazy_pandas_params"]


def _lazy_serializer(persistence):
    """The serialiser of ``persistence``'s params: Snakemake's once pandas is imported, else the
    builtin one (a value cannot be a pandas object before pandas starts to be imported)."""

    def serialize(value):
        if "pandas" in sys.modules:
            # Snakemake's own; its ``import pandas`` waits for an import another thread (a job)
            # has begun, where the module would still lack ``DataFrame``
            return persistence._serialize_param_pandas(value)
        return persistence._serialize_param_builtin(value)

    return serialize


def lazy_pandas_params(persistence_class: type = PersistenceBase) -> bool:
    """Patch ``persistence_class`` (default: Snakemake's ``PersistenceBase``) so that serialising
    params imports pandas only if it is already imported.

    Raises
    ------
    ConfigError
        If the class lacks one of the methods the patch uses (not Snakemake :data:`WRITTEN_FOR`'s).
    """
    needed = ("_serialize_param", "_serialize_param_pandas", "_serialize_param_builtin")
    missing = [name for name in needed if not hasattr(persistence_class, name)]
    if missing:
        raise ConfigError(
            f"workaround lazy_pandas: {persistence_class.__name__} has no {', '.join(missing)}; it was written"
            f" for Snakemake {WRITTEN_FOR} (docs/speed.md)"
        )
    persistence_class._serialize_param = property(_lazy_serializer)
    return True
