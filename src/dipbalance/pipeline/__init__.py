"""Workflow stages: the only layer that reads and writes artifacts.

One module per stage of the workflow (``workflow/rules/<stage>.smk``); each
public function reads its inputs, calls the science in :mod:`dipbalance.core`,
:mod:`dipbalance.fit`, :mod:`dipbalance.claims` or :mod:`dipbalance.plots`, or
the text of :mod:`dipbalance.report`, and writes its outputs through
:mod:`dipbalance.io`; it writes no text of its own. Rule scripts and ``run:``
blocks are thin adapters to these functions.

- :mod:`~dipbalance.pipeline.config` -- config validation (before any job runs)
- :mod:`~dipbalance.pipeline.gains` -- rule ``gains``
- :mod:`~dipbalance.pipeline.trials` -- rule ``simulate`` (one seeded trial)
- :mod:`~dipbalance.pipeline.analysis` -- rules ``ip`` and ``tables``
- :mod:`~dipbalance.pipeline.closed_form` -- rule ``closed_form``
- :mod:`~dipbalance.pipeline.appendix1` -- rule ``appendix1``
- :mod:`~dipbalance.pipeline.fit` -- rules ``fit_grid`` and ``sensitivity``
- :mod:`~dipbalance.pipeline.figures` -- the figure rules
- :mod:`~dipbalance.pipeline.recordings` -- force-plate recordings: per-leg IP, three-parameter fits (no rules yet)
- :mod:`~dipbalance.pipeline.report` -- rule ``reproduction``
- :mod:`~dipbalance.pipeline.scheduler` -- two workarounds for Snakemake's scheduler (``onstart``)
- :mod:`~dipbalance.pipeline.runner` -- rule scripts in processes forked from a warm server
"""
