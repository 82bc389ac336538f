"""Tests of dipbalance.pipeline.persistence: params are serialised as by Snakemake's own
serialiser, and serialising plain values no longer imports pandas."""

from __future__ import annotations

import subprocess
import sys
import types

import numpy as np
import pandas as pd
import pytest
from snakemake.persistence import PersistenceBase

from dipbalance.pipeline.persistence import lazy_pandas_params

VALUES = [
    None,
    3,
    0.1,
    True,
    "table1",
    [1.0, 2.0],
    (1, "a"),
    {"fs": 1000.0, "nested": {"k": [1, 2]}},
    {1, 2},
    b"x",
    np.float64(0.5),  # not a builtin: UNREPRESENTABLE, dropped from the record
    pd.DataFrame({"a": [1.0, 2.0], "b": [3, 4]}),
    pd.Series([1.0, 2.5]),
    pd.Index(["x", "y"]),
]


class _Holder:
    """Hashable (Snakemake caches ``_serialize_param`` per instance)."""


def _stand_in(cls):
    """An object with Snakemake's two serialisers bound, and the ``_serialize_param`` of ``cls``."""
    s = _Holder()
    s._serialize_param_builtin = types.MethodType(PersistenceBase._serialize_param_builtin, s)
    s._serialize_param_pandas = types.MethodType(PersistenceBase._serialize_param_pandas, s)
    s._serialize_param = cls._serialize_param.fget(s)
    return s


def test_snakemake_uses_the_pandas_serialiser_when_pandas_is_installed():
    """The behaviour the patch replaces (else it would be needless)."""
    s = _stand_in(PersistenceBase)
    assert s._serialize_param.__func__ is PersistenceBase._serialize_param_pandas


@pytest.mark.parametrize("value", VALUES, ids=lambda v: type(v).__name__)
def test_every_value_serialised_as_before(value):
    patched = type("Patched", (PersistenceBase,), {})
    assert lazy_pandas_params(patched)
    assert _stand_in(patched)._serialize_param(value) == PersistenceBase._serialize_param_pandas(
        _stand_in(PersistenceBase), value
    )


def test_plain_params_do_not_import_pandas():
    """In a fresh interpreter: Snakemake's serialiser imports pandas, the patched one does not,
    and the patched one still hashes a DataFrame once pandas is imported."""
    code = """
import sys, types
from snakemake.persistence import PersistenceBase
from dipbalance.pipeline.persistence import lazy_pandas_params
class Holder:
    pass
def stand_in(cls):
    s = Holder()
    s._serialize_param_builtin = types.MethodType(PersistenceBase._serialize_param_builtin, s)
    s._serialize_param_pandas = types.MethodType(PersistenceBase._serialize_param_pandas, s)
    return cls._serialize_param.fget(s)
patched = type("Patched", (PersistenceBase,), {})
lazy_pandas_params(patched)
assert "pandas" not in sys.modules
assert stand_in(patched)({"fs": 1000.0}) == "{'fs': 1000.0}"
assert "pandas" not in sys.modules, "patched serialiser imported pandas"
stand_in(PersistenceBase)([1, 2])
assert "pandas" in sys.modules, "Snakemake's serialiser no longer imports pandas"
import pandas as pd
assert stand_in(patched)(pd.Series([1.0])).startswith("[")
"""
    subprocess.run([sys.executable, "-c", code], check=True)


def test_params_serialised_while_a_job_imports_pandas():
    """A job thread may be importing pandas while Snakemake's thread compares params: the
    serialiser must wait for that import, not use the half-initialised module."""
    code = """
import sys, threading, types
from snakemake.persistence import PersistenceBase
from dipbalance.pipeline.persistence import lazy_pandas_params
class Holder:
    pass
s = Holder()
s._serialize_param_builtin = types.MethodType(PersistenceBase._serialize_param_builtin, s)
s._serialize_param_pandas = types.MethodType(PersistenceBase._serialize_param_pandas, s)
patched = type("Patched", (PersistenceBase,), {})
lazy_pandas_params(patched)
serialize = patched._serialize_param.fget(s)
assert "pandas" not in sys.modules
job = threading.Thread(target=__import__, args=("pandas",))
job.start()
n = 0
while job.is_alive() or n == 0:
    assert serialize({"fs": 1000.0}) == "{'fs': 1000.0}"
    n += 1
job.join()
print(n)
"""
    r = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert int(r.stdout) > 10  # serialised many times during the import


def test_missing_methods_leave_the_class_alone():
    cls = type("Other", (), {"_serialize_param": property(lambda self: None)})
    assert not lazy_pandas_params(cls)
    assert isinstance(cls.__dict__["_serialize_param"], property)
