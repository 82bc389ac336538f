"""Figure of the test-retest reliability of the IP (beyond the paper): :func:`plot_reliability`.

One row per leg. One panel per trial length: ICC(A,1) of a single trial per band of the first IP definition of the
tables (the per-record fits') with its percentile bootstrap interval (shaded) and ICC(C,1) (dashed); the last
panel: the whole-curve ICC(A,1) of each definition against the trial length with its interval (one colour each,
offset in length to be seen apart), beside the ICC(A,1) of the mean CoP velocity of the same cuts (the reference
measure, grey squares). Dotted lines: the target reliabilities. Data in, :class:`matplotlib.figure.Figure` out
(:mod:`dipbalance.pipeline.reliability` reads and writes).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib import rc_context

from ..formatting import format_number
from .style import FREQ_LABEL, interval_errorbar, light_grid, new_figure, rc_params, style

__all__ = ["plot_reliability", "ICC_LABEL"]

ICC_LABEL = "ICC(A,1), single trial"


def _targets(ax, targets) -> None:
    for t in targets:
        ax.axhline(t, color="0.5", lw=0.6, ls=":", zorder=0)


def _band_panel(ax, bands: pd.DataFrame, color, st: Mapping, title: str) -> None:
    d = bands.sort_values("f_hz")
    ax.fill_between(d["f_hz"], d["icc_a1_lo"], d["icc_a1_hi"], color=color, alpha=st["ci_alpha"], lw=0)
    ax.plot(d["f_hz"], d["icc_a1"], color=color, lw=st["sim_linewidth"], label="ICC(A,1)")
    ax.plot(d["f_hz"], d["icc_c1"], color=color, lw=st["closed_form_linewidth"], ls="--", label="ICC(C,1)")
    ax.set(xlabel=FREQ_LABEL, title=title)
    light_grid(ax)


def _length_panel(ax, curve: pd.DataFrame, cop: pd.DataFrame, colors: Sequence, st: Mapping, title: str) -> None:
    definitions = list(dict.fromkeys(curve["estimator"]))
    span = float(curve["length_s"].max() - curve["length_s"].min()) or 10.0
    step = 0.02 * span
    for i, est in enumerate(definitions):
        d = curve[curve["estimator"] == est].sort_values("length_s")
        x = d["length_s"].to_numpy(float) + i * step
        interval_errorbar(ax, x, d["icc_a1"], d["icc_a1_lo"], d["icc_a1_hi"], colors[i], st, marker="o", label=est)
        ax.plot(x, d["icc_a1"], color=colors[i], lw=0.8)
    v = cop.sort_values("length_s")
    x = v["length_s"] + len(definitions) * step
    interval_errorbar(ax, x, v["icc_a1"], v["icc_a1_lo"], v["icc_a1_hi"], "0.4", st, marker="s")
    ax.plot(x, v["icc_a1"], color="0.4", lw=0.8, ls="--", label="mean CoP velocity")
    ax.set(xlabel="trial length (s)", title=title)
    light_grid(ax)


def plot_reliability(bands: pd.DataFrame, curve: pd.DataFrame, measures: pd.DataFrame, figures, targets=()):
    """The reliability figure (module docstring).

    Parameters
    ----------
    bands, curve, measures : DataFrame
        The study tables ``reliability.csv``, ``reliability_curve.csv`` and ``reliability_measures.csv``
        (:func:`dipbalance.fit.reliability.reliability_tables`).
    figures : mapping or None
        The config's ``figures`` section (its ``style``).
    targets : sequence of float
        Reliabilities drawn as dotted lines.
    """
    st = style(figures)
    w, h = st["panel_size"]
    definitions = list(dict.fromkeys(bands["estimator"]))
    colors = [st["body_colors"][i % len(st["body_colors"])] for i in range(len(definitions))]
    legs = list(dict.fromkeys(bands["leg"]))
    lengths = sorted({float(v) for v in bands["length_s"]})
    cop = measures[measures["measure"] == "cop_velocity"]
    fig = new_figure(0.6 * w * (len(lengths) + 1.5), 0.75 * h * len(legs), st["dpi"])
    with rc_context(rc_params(st["font_size"])):
        grid = fig.add_gridspec(len(legs), len(lengths) + 1, width_ratios=[1] * len(lengths) + [1.5])
        first = None
        for r, leg in enumerate(legs):
            b = bands[(bands["estimator"] == definitions[0]) & (bands["leg"] == leg)]
            for c, length in enumerate(lengths):
                ax = fig.add_subplot(grid[r, c], sharey=first)
                first = first or ax
                _band_panel(ax, b[b["length_s"] == length], colors[0], st, f"{leg}, {format_number(length)} s")
                if c:
                    ax.tick_params(labelleft=False)
                else:
                    ax.set_ylabel(f"{definitions[0]}: {ICC_LABEL}")
                _targets(ax, targets)
            ax = fig.add_subplot(grid[r, -1], sharey=first)
            _length_panel(ax, curve[curve["leg"] == leg], cop[cop["leg"] == leg], colors, st, f"{leg}: whole curve")
            _targets(ax, targets)
            if r == 0:
                fig.axes[0].legend(loc="lower left")
                ax.legend(loc="lower right", fontsize="small")
        first.set_ylim(min(-0.1, float(np.nanmin(bands["icc_a1_lo"])) - 0.05), 1.0)
    return fig
