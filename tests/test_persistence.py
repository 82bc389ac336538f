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

from dipbalance.core.errors import ConfigError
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


@pytest.mark.parametrize("value", VALUES[:11], ids=lambda v: type(v).__name__)
def test_builtin_serialiser_agrees_for_every_value_but_pandas_objects(value):
    """Before pandas is imported the patch uses Snakemake's builtin serialiser: for any value that
    is not a pandas object it must give what the pandas serialiser gives."""
    s = _stand_in(PersistenceBase)
    assert not isinstance(value, pd.DataFrame | pd.Series | pd.Index)
    assert PersistenceBase._serialize_param_builtin(s, value) == PersistenceBase._serialize_param_pandas(s, value)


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
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_params_serialised_while_a_job_imports_pandas():
    """A job thread may be importing pandas while Snakemake's thread compares params: the
    serialiser must wait for that import, not use the half-initialised module. In a fresh
    interpreter, a stand-in "pandas" whose import is held half-way by an event: a serialisation
    started meanwhile must still be waiting when the import is let go, and then succeed."""
    code = """
import importlib.abc, importlib.util, sys, threading, time, types
from snakemake.persistence import PersistenceBase
from dipbalance.pipeline.persistence import lazy_pandas_params

started, release = threading.Event(), threading.Event()

class SlowPandas(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, name, path=None, target=None):
        return importlib.util.spec_from_loader(name, self) if name == "pandas" else None
    def create_module(self, spec):
        return None
    def exec_module(self, module):
        started.set()
        release.wait()
        module.DataFrame, module.Series, module.Index = (type(n, (), {}) for n in ("DataFrame", "Series", "Index"))

assert "pandas" not in sys.modules
sys.meta_path.insert(0, SlowPandas())
class Holder:
    pass
s = Holder()
s._serialize_param_builtin = types.MethodType(PersistenceBase._serialize_param_builtin, s)
s._serialize_param_pandas = types.MethodType(PersistenceBase._serialize_param_pandas, s)
patched = type("Patched", (PersistenceBase,), {})
lazy_pandas_params(patched)
serialize = patched._serialize_param.fget(s)

job = threading.Thread(target=__import__, args=("pandas",), daemon=True)
job.start()
assert started.wait(30)  # "pandas" is in sys.modules now, without DataFrame
out, calling = {}, threading.Event()
def compare():
    calling.set()
    try:
        out["value"] = serialize({"fs": 1000.0})
    except Exception as e:
        out["error"] = repr(e)
snake = threading.Thread(target=compare, daemon=True)
snake.start()
assert calling.wait(30)
time.sleep(0.3)
assert snake.is_alive() and not out, f"did not wait for the import: {out}"
release.set()
job.join(); snake.join()
assert out == {"value": "{'fs': 1000.0}"}, out
"""
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_missing_methods_stop_instead_of_a_silent_no_op():
    cls = type("Other", (), {"_serialize_param": property(lambda self: None)})
    with pytest.raises(ConfigError, match="lazy_pandas: Other has no _serialize_param_pandas"):
        lazy_pandas_params(cls)
    assert isinstance(cls.__dict__["_serialize_param"], property)
