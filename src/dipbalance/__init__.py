"""Reproduction library for Shiozawa, Lee, Russo, Sternad & Hogan (2021),
"Frequency-Dependent Force Direction Elucidates Neural Control of Balance",
J NeuroEngineering Rehabil 18:75.

Layers, each importing only from the layers below it (checked by the
import-linter contract in ``pyproject.toml``, run by the test suite):

0. :mod:`dipbalance.formatting` -- the one number formatter of report text and
   figure labels;
1. :mod:`dipbalance.core` -- the science: model, LQR, noise, simulation, IP
   estimator, closed form, statistics (numpy/scipy; no files);
2. :mod:`dipbalance.fit`, :mod:`dipbalance.claims`, :mod:`dipbalance.plots` --
   the fit of the model to human curves, the paper's claims, the figures
   (data in, results out; no files);
2b. :mod:`dipbalance.report` -- every text of the reports (data in, Markdown
    out; no files);
3. :mod:`dipbalance.io` -- atomic writes, JSON, Parquet, human data;
3b. :mod:`dipbalance.recordings_io` -- force-plate recordings in (text, Parquet,
    C3D), manifests and heights;
3c. :mod:`dipbalance.api` -- the public API, exported here: ``read_recording``,
    ``ip_curve`` (an ``IPCurve``), ``predict_ip``, ``fit_ip_curve``,
    ``body_from_mass_height`` and ``METHODS``;
4. :mod:`dipbalance.pipeline` -- one module per workflow stage, the only layer
   that reads and writes artifacts;
4b. :mod:`dipbalance.own` -- the analysis of ``python -m dipbalance ip``: a folder
    of one's own recordings to tables and a figure, without the workflow;
5. :mod:`dipbalance.cli` -- ``python -m dipbalance`` (run by ``__main__``).

The workflow's own machinery (the warm executor, the rules' helpers) lives beside
the workflow in ``workflow/engine``; this package imports nothing of it, nor of
Snakemake.

Submodules are imported on demand, the API's names too (``import dipbalance`` imports
nothing of numpy or scipy until one is used).
"""

import importlib

__version__ = "0.2.0"

# The public API (dipbalance.api), imported on first use: not an ``__all__``, which documentation tools resolve
# by importing each name as a submodule.
_API = ("read_recording", "ip_curve", "IPCurve", "predict_ip", "fit_ip_curve", "body_from_mass_height", "METHODS")


def __getattr__(name: str):
    if name in _API:
        # on first use, so that importing the package stays cheap; by importlib, so that the rules' code digests
        # (workflow/engine, found from the import statements) do not take the API into every rule
        return getattr(importlib.import_module("dipbalance.api"), name)
    raise AttributeError(f"module 'dipbalance' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
