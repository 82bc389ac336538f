"""The figure rules (``workflow/rules/figures.smk``, ``fig_fit`` and ``fig_tornado`` of ``fit.smk``).

Each ``render_*`` function reads the rule's artifacts (its job's inputs) with :mod:`dipbalance.io`,
draws the figure with :mod:`dipbalance.plots` (``params.figures``: the config's ``figures``,
``params.comparison``: its ``comparison``) and writes it once per path of ``output.figures``
(format from the suffix) with :func:`dipbalance.plots.style.save_figure`; it returns the figure.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from ..io import read_json, read_metadata, read_table
from ..plots.fit import heat_map, tornado
from ..plots.paper import plot_fig4, plot_fig5, plot_fig6, plot_figA1
from ..plots.style import save_figure
from .job import Job

__all__ = ["render_fig4", "render_fig5", "render_fig6", "render_figA1", "render_heat_map", "render_tornado"]


def _saved(fig, outputs: Sequence):
    save_figure(fig, outputs)
    return fig


def _concat(paths: Sequence) -> pd.DataFrame:
    return pd.concat([read_table(p) for p in paths], ignore_index=True)


def render_fig4(job: Job):
    """Rule ``fig4``: :func:`~dipbalance.plots.paper.plot_fig4` of ``input.summary`` (``ip_summary.parquet``),
    ``input.comparison`` (``human_comparison.csv``), ``input.curves`` (``ip_curves.parquet``) and ``input.human``
    (the human CSV)."""
    i, p = job.input, job.params
    tables = [read_table(i.summary), read_table(i.comparison), read_table(i.curves), read_table(i.human)]
    return _saved(plot_fig4(*tables, p.figures, p.comparison), job.output.figures)


def render_fig5(job: Job):
    """Rule ``fig5``: :func:`~dipbalance.plots.paper.plot_fig5`; the inputs of :func:`render_fig4` without
    ``human``."""
    i, p = job.input, job.params
    tables = [read_table(i.summary), read_table(i.comparison), read_table(i.curves)]
    return _saved(plot_fig5(*tables, p.figures, p.comparison), job.output.figures)


def render_fig6(job: Job):
    """Rule ``fig6``: :func:`~dipbalance.plots.paper.plot_fig6` of the closed-form curves ``input.curves``
    (``input.summary``, ``ip_summary.parquet``, if given: to leave out failed sets)."""
    summary = job.input.get("summary")
    summary = None if summary is None else read_table(summary)
    return _saved(plot_fig6(read_table(job.input.curves), job.params.figures, summary), job.output.figures)


def render_figA1(job: Job):
    """Rule ``figA1``: :func:`~dipbalance.plots.paper.plot_figA1` of the Appendix 1 table ``input.table`` and its
    metadata."""
    table = job.input.table
    return _saved(plot_figA1(read_table(table), read_metadata(table), job.params.figures), job.output.figures)


def render_heat_map(job: Job):
    """Rule ``fig_fit``: :func:`~dipbalance.plots.fit.heat_map` of the grids ``input.grid`` and optimum JSONs
    ``input.optimum`` of rule ``fit_grid`` (one per body model), with ``params.comparison`` if given."""
    optima = [read_json(p) for p in job.input.optimum]
    fig = heat_map(_concat(job.input.grid), optima, comparison=job.params.get("comparison"))
    return _saved(fig, job.output.figures)


def render_tornado(job: Job):
    """Rule ``fig_tornado``: :func:`~dipbalance.plots.fit.tornado` of the tables ``input.sensitivity`` of rule
    ``sensitivity``."""
    return _saved(tornado(_concat(job.input.sensitivity)), job.output.figures)
