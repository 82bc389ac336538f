"""Rules ``delay_closed_form``, ``delay_effect``, ``fig_delay`` and ``delay_report``: the delay and
sensory-noise study.

Beyond the paper: its Limitations name the neural transmission delay of the
feedback and sensory noise as left out of the model. For every body model,
feedback delay and sensory-noise level of the config's ``delay_study``
(:class:`dipbalance.core.study.DelayStudy`) at one set (the paper's best fit):

- the stability of the delayed loop (generalised Nyquist,
  :func:`dipbalance.core.stability.delay_stability`) and the gain's delay
  margin (:func:`dipbalance.core.stability.delay_margin`);
- the band-weighted closed form of Appendix 4 with the exact delay and the
  sensory noise (:func:`dipbalance.core.closed_form.ip_band_weighted`), its
  crossing frequency, 3-8 Hz asymptote and average differences from the human
  curve ("Comparison of Simulation and Human Experimental Results");
- the grid refit of (beta, sigma_r) with the delay (:func:`dipbalance.fit.delay.refit`; the study's
  science is :mod:`dipbalance.fit.delay`);
- for the simulated cells, the same metrics of the Monte Carlo mean
  (``results/ip/{set}/summary.parquet``) and its largest deviation from the
  closed form in SE at bands >= ``fit.rmse_f_min``.
"""

from __future__ import annotations

import pandas as pd

from ..fit.delay import (
    CLOSED_FORM_COLUMNS,
    DELAY_COLUMNS,
    DelaySettings,
    SimulatedCheck,
    delay_closed_form,
    delay_effect,
)
from ..fit.model import ModelSettings
from ..io import atomic_path, read_human_curve, read_table, write_table
from ..plots.delay import plot_delay_effect
from ..plots.style import save_figure
from ..report.delay import delay_report
from .job import Job

__all__ = [
    "DELAY_COLUMNS",
    "CLOSED_FORM_COLUMNS",
    "run_delay_closed_form",
    "run_delay_effect",
    "render_delay_figure",
    "write_delay_report",
]


def run_delay_closed_form(job: Job) -> pd.DataFrame:
    """Rule ``delay_closed_form``: :func:`~dipbalance.fit.delay.delay_closed_form` of the study
    (:class:`~dipbalance.fit.delay.DelaySettings` and :class:`~dipbalance.fit.model.ModelSettings` of the params),
    the human curve ``input.human`` read at the analysis band centres -> ``output.cells``
    (:data:`~dipbalance.fit.delay.CLOSED_FORM_COLUMNS`), ``output.curves`` (the closed-form curves) and
    ``output.margins`` (the delay margins per beta).
    """
    p, out = job.params, job.output
    settings = DelaySettings.from_config(p.delay_study, p.bodies, p.fit, p.simulation, p.closed_form)
    model = ModelSettings.from_config(p.simulation, p.analysis, p.controller)
    human = read_human_curve(job.input.human, model.bands.centers())
    table, curves, margins = delay_closed_form(settings, model, p.comparison, human)
    write_table(table, out["cells"])
    write_table(curves, out["curves"])
    write_table(margins, out["margins"])
    return table


def run_delay_effect(job: Job) -> pd.DataFrame:
    """Rule ``delay_effect``: the closed-form cells and curves of :func:`run_delay_closed_form`
    (``input.cells``, ``input.curves``) with the simulated cells' metrics
    (:func:`~dipbalance.fit.delay.delay_effect`) -> ``output.csv``/``output.parquet``
    (:data:`~dipbalance.fit.delay.DELAY_COLUMNS`), and every curve (closed form, simulated means with CI,
    the human curve ``input.human``; ``kind`` says which) -> ``output.curves``.

    ``input.summaries``: the ``summary.parquet`` of every simulated cell (each names its set in column ``pset``);
    the params: the band centres, comparison windows and ``fit.rmse_f_min`` (the simulated mean's largest z is
    taken over bands from there up; :class:`~dipbalance.fit.delay.SimulatedCheck`).
    """
    inputs, out, p = job.input, job.output, job.params
    check = SimulatedCheck.from_config(p.analysis, p.comparison, p.fit)
    human = read_human_curve(inputs["human"], check.centers)
    tables = {t["pset"].iloc[0]: t for t in map(read_table, inputs.summaries)}
    table, curves = delay_effect(read_table(inputs["cells"]), read_table(inputs["curves"]), tables, check, human)
    write_table(table, out["csv"])
    write_table(table, out["parquet"])
    write_table(curves, out["curves"])
    return table


def render_delay_figure(job: Job):
    """Rule ``fig_delay``: :func:`~dipbalance.plots.delay.plot_delay_effect` of the study's table and curves
    (``input.table``, ``input.curves``) in the style of ``params.figures``, to ``output.figures``."""
    fig = plot_delay_effect(read_table(job.input.table), read_table(job.input.curves), job.params.figures)
    save_figure(fig, job.output.figures)
    return fig


# ============================================================================ report section
def write_delay_report(job: Job) -> str:
    """Rule ``delay_report``: :func:`dipbalance.report.delay.delay_report` of the study's tables (``input.table``,
    ``input.margins``) -> the Markdown section ``output.md``."""
    text = delay_report(read_table(job.input.table), read_table(job.input.margins))
    with atomic_path(job.output.md) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return text
