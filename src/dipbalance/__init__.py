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
4. :mod:`dipbalance.pipeline` -- one module per workflow stage, the only layer
   that reads and writes artifacts;
5. :mod:`dipbalance.cli` -- ``python -m dipbalance`` (run by ``__main__``).

The workflow's own machinery (the warm executor, the rules' helpers) lives beside
the workflow in ``workflow/engine``; this package imports nothing of it, nor of
Snakemake.

Submodules are imported on demand.
"""

__version__ = "0.2.0"
