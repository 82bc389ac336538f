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
the class, because the persistence object does not exist yet when the Snakefile is parsed, and
it is a no-op when the class lacks the methods it uses.
"""

from __future__ import annotations

import sys

from snakemake.persistence import PersistenceBase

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
    params imports pandas only if it is already imported. Returns whether it patched."""
    needed = ("_serialize_param", "_serialize_param_pandas", "_serialize_param_builtin")
    if not all(hasattr(persistence_class, name) for name in needed):
        return False
    persistence_class._serialize_param = property(_lazy_serializer)
    return True
