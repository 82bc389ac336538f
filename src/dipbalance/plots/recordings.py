"""Figures of recordings (beyond the paper): the post-stroke study, :func:`plot_poststroke`, each recording
group's leg-records and mean ± SD curve, :func:`plot_records`, and the curves of a folder of one's own recordings,
:func:`plot_ip_curve` (``python -m dipbalance ip``).

Panel a: each recording group's mean IP ratio ± SD across its kept leg-records (the 3-SD rule) with the
fitted closed form of the cross-weighted controller and, where given, its simulated confirmation (the
fitted set's trials through the recordings' estimator: mean ± 95 % CI); panels b-d: the per-subject
beta, sigma_r and omega of each group, with the group fit (black bar) and its bootstrap interval over subjects
(black line) marked, as the legend below them says. :func:`plot_records`: one panel per group, each leg-record's
curve and the group mean ± SD (the 3-SD rule) over them. Data in, :class:`matplotlib.figure.Figure` out
(:mod:`dipbalance.pipeline.poststroke` reads and writes).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
import pandas as pd
from matplotlib import rc_context
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from ..formatting import format_number
from .style import FREQ_LABEL, IP_LABEL, light_grid, new_figure, rc_params, style

__all__ = ["plot_poststroke", "plot_records", "plot_ip_curve", "PARAM_LABELS"]

#: Axis labels of the three fitted parameters.
PARAM_LABELS = {"beta": "β", "sigma_r": "$σ_r$", "omega": "ω"}


class _Marker(NamedTuple):
    """Colour, marker and size of a group's points."""

    color: str
    marker: str
    size: float


def _points(ax, f, mean, err, mark: _Marker, label: str, st: Mapping) -> None:
    ax.errorbar(
        f,
        mean,
        yerr=err,
        color=mark.color,
        ls="none",
        marker=mark.marker,
        ms=mark.size,
        capsize=st["capsize"],
        elinewidth=st["errorbar_linewidth"],
        label=label,
    )


def _curves_panel(
    ax, curves: pd.DataFrame, models: pd.DataFrame, fits: pd.DataFrame, st: Mapping, sims: pd.DataFrame | None
) -> None:
    for i, fit in enumerate(fits.to_dict("records")):
        g, col = str(fit["group"]), st["body_colors"][i % len(st["body_colors"])]
        c = curves[curves["group"].astype(str) == g].sort_values("f_hz")
        dx = 0.03 * (i - 1)
        _points(
            ax, c["f_hz"] + dx, c["mean"], c["sd"], _Marker(col, "o", st["marker_size"] + 0.5), f"{g}: mean ± SD", st
        )
        m = models[(models["group"].astype(str) == g) & ~models["at_data"].astype(bool)].sort_values("f_hz")
        label = f"fit β {fit['beta']:.2g}, $σ_r$ {fit['sigma_r']:.2g}, ω {fit['omega']:.2g}"
        ax.plot(m["f_hz"], m["ip_ratio"], color=col, lw=st["sim_linewidth"], label=label)
        s = sims[sims["group"].astype(str) == g].sort_values("f_hz") if sims is not None else sims
        if s is not None and len(s):  # the simulated confirmation, beside the data's points
            err = [s["mean"] - s["lo"], s["hi"] - s["mean"]]
            lo, hi = int(s["n"].min()), int(s["n"].max())  # trials the 3-SD rule keeps per band
            label = f"{g}: simulated, mean ± 95 % CI ({lo if lo == hi else f'{lo}–{hi}'} trials kept)"
            _points(ax, s["f_hz"] + dx + 0.09, s["mean"], err, _Marker(col, "x", st["marker_size"] + 1), label, st)
    ax.axhline(1.0, color="0.3", ls="--", lw=0.9, zorder=1, label="IP at the CoM height")
    ax.set_xlabel(FREQ_LABEL)
    ax.set_ylabel(IP_LABEL)
    ax.set_title("a  group curves, fitted closed forms, simulations")
    # below the axes, where it covers neither the curves nor the CoM line
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    light_grid(ax)


def _param_panel(ax, param: str, subjects: pd.DataFrame, fits: pd.DataFrame, st: Mapping, letter: str) -> None:
    rng = np.random.default_rng(0)  # horizontal jitter of the points only
    names = [str(g) for g in fits["group"]]
    for i, g in enumerate(names):
        col = st["body_colors"][i % len(st["body_colors"])]
        v = subjects.loc[subjects["group"].astype(str) == g, param].to_numpy(float)
        ax.scatter(i + rng.uniform(-0.15, 0.15, len(v)), v, s=9, color=col, alpha=0.75, lw=0)
        fit = fits[fits["group"].astype(str) == g].iloc[0]
        ax.plot([i - 0.3, i + 0.3], [fit[param]] * 2, color="k", lw=1.4)
        if f"{param}_boot_lo" in fit and np.isfinite(fit[f"{param}_boot_lo"]):
            ax.plot([i, i], [fit[f"{param}_boot_lo"], fit[f"{param}_boot_hi"]], color="k", lw=0.8)
    ax.set_xticks(range(len(names)), names)
    if param in ("beta", "sigma_r"):
        ax.set_yscale("log")
        # labels at 1, 2 and 5 of each decade, so that a narrow range still has several
        ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: format_number(v)))
        ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_ylabel(PARAM_LABELS[param])
    ax.set_title(f"{letter}  per subject {PARAM_LABELS[param]}")
    light_grid(ax, axis="y")


def plot_poststroke(
    curves: pd.DataFrame,
    models: pd.DataFrame,
    fits: pd.DataFrame,
    subjects: pd.DataFrame,
    figures,
    sims: pd.DataFrame | None = None,
):
    """The post-stroke figure (module docstring).

    Parameters
    ----------
    curves : DataFrame
        ``group, f_hz, mean, sd`` of each group's curve.
    models : DataFrame
        ``group, f_hz, ip_ratio, at_data``: each group's fitted closed form (``at_data`` False: the fine grid).
    fits, subjects : DataFrame
        The group fits (``group, beta, sigma_r, omega`` and optional ``*_boot_lo/hi``) and per-subject fits.
    figures : mapping or None
        The config's ``figures`` section (its ``style``).
    sims : DataFrame, optional
        ``group, f_hz, mean, lo, hi, n``: the simulated confirmation of each group's fitted set (crosses).
    """
    st = style(figures)
    w, h = st["panel_size"]
    fig = new_figure(w * 1.6 + 3 * w * 0.7, h * 1.45, st["dpi"])  # taller: the legends go below the panels
    with rc_context(rc_params(st["font_size"])):
        grid = fig.add_gridspec(1, 4, width_ratios=[1.6, 0.7, 0.7, 0.7])
        _curves_panel(fig.add_subplot(grid[0]), curves, models, fits, st, sims)
        for k, p in enumerate(("beta", "sigma_r", "omega")):
            _param_panel(fig.add_subplot(grid[k + 1]), p, subjects, fits, st, "bcd"[k])
        # what the black marks of panels b-d are, once, below them
        keys = [
            Line2D([], [], color="k", lw=1.4, label="b-d: group fit (panel a's curve)"),
            Line2D([], [], color="k", lw=0.8, label="its 95 % bootstrap interval over subjects"),
            Line2D([], [], color="0.5", marker="o", ls="none", ms=3, label="one subject's fit"),
        ]
        fig.legend(handles=keys, loc="outside lower right", ncol=3, frameon=False)
    return fig


def plot_ip_curve(records: pd.DataFrame, curve: pd.DataFrame, model: pd.DataFrame | None = None, title: str = ""):
    """Each leg-record's IP ratio (thin grey lines; the values the 3-SD rule excludes as crosses) and the group's
    mean ± SD, with the fitted closed form if given.

    Parameters
    ----------
    records : DataFrame
        ``record, leg, f_hz, ip_ratio, excluded`` (:meth:`dipbalance.api.IPCurve.table`).
    curve : DataFrame
        ``f_hz, ip_ratio, sd, n`` (:meth:`dipbalance.api.IPCurve.summary`).
    model : DataFrame, optional
        ``f_hz, ip_ratio`` of the fitted closed form, with its label in ``model.attrs["label"]``.
    """
    st = style(None)
    w, h = st["panel_size"]
    fig = new_figure(w * 1.3, h * 1.2, st["dpi"])
    with rc_context(rc_params(st["font_size"])):
        ax = fig.add_subplot()
        for k, (_, r) in enumerate(records.groupby(["record", "leg"], sort=False)):
            ax.plot(r["f_hz"], r["ip_ratio"], color="0.7", lw=0.6, label="one leg-record" if k == 0 else None)
        out = records[records["excluded"].astype(bool)]
        if len(out):
            ax.plot(out["f_hz"], out["ip_ratio"], "x", color="0.4", ms=3, label="excluded (3 SD, or masked)")
        n = f"{int(curve['n'].min())}" if curve["n"].nunique() == 1 else f"{curve['n'].min()}–{curve['n'].max()}"
        mark = _Marker(st["body_colors"][0], "o", st["marker_size"] + 0.5)
        _points(ax, curve["f_hz"], curve["ip_ratio"], curve["sd"], mark, f"mean ± SD ({n} leg-records)", st)
        if model is not None:
            ax.plot(model["f_hz"], model["ip_ratio"], color="k", lw=st["sim_linewidth"], label=model.attrs["label"])
        ax.axhline(1.0, color="0.3", ls="--", lw=0.9, zorder=1, label="IP at the CoM height")
        ax.set_xlabel(FREQ_LABEL)
        ax.set_ylabel(IP_LABEL)
        ax.set_title(title)
        ax.legend(loc="upper right", frameon=False)
        light_grid(ax)
    return fig


def _records_panel(ax, ip: pd.DataFrame, curve: pd.DataFrame, st: Mapping, color: str) -> None:
    """One group: each leg-record's curve (thin, its masked values left out), the values the 3-SD rule excludes
    (open circles), and the group mean ± SD (thick line, band)."""
    for _, r in ip.groupby(["record", "leg"], sort=False):
        r = r.sort_values("f_hz")
        ax.plot(r["f_hz"], r["ip_ratio"].where(~r["masked"].astype(bool)), color="0.55", lw=0.6, zorder=2)
    out = ip[ip["excluded"].astype(bool) & ~ip["masked"].astype(bool)]
    ax.plot(out["f_hz"], out["ip_ratio"], ls="none", marker="o", mfc="none", mec="0.3", ms=st["marker_size"])
    c = curve.sort_values("f_hz")
    ax.fill_between(c["f_hz"], c["mean"] - c["sd"], c["mean"] + c["sd"], color=color, alpha=0.25, lw=0, zorder=3)
    ax.plot(c["f_hz"], c["mean"], color=color, lw=1.6, zorder=4)
    ax.axhline(1.0, color="0.3", ls="--", lw=0.9, zorder=1)
    ax.set_xlabel(FREQ_LABEL)
    light_grid(ax)


def plot_records(ip: pd.DataFrame, curve: pd.DataFrame, figures):
    """Each recording group's leg-records and its mean ± SD curve, a panel per group (module docstring).

    Parameters
    ----------
    ip : DataFrame
        ``group, record, leg, f_hz, ip_ratio, masked, excluded``: every leg-record's curve (``recording_ip.csv``).
    curve : DataFrame
        ``group, f_hz, mean, sd, n``: each group's curve after the 3-SD rule (``recording_curve.csv``).
    figures : mapping or None
        The config's ``figures`` section (its ``style``).
    """
    st = style(figures)
    w, h = st["panel_size"]
    groups = list(dict.fromkeys(ip["group"].astype(str)))
    fig = new_figure(w * len(groups), h * 1.2, st["dpi"])
    with rc_context(rc_params(st["font_size"])):
        axes = fig.subplots(1, len(groups), sharey=True, squeeze=False)[0]
        for i, (g, ax) in enumerate(zip(groups, axes)):
            rows = ip[ip["group"].astype(str) == g]
            n = rows.groupby(["record", "leg"]).ngroups
            _records_panel(
                ax, rows, curve[curve["group"].astype(str) == g], st, st["body_colors"][i % len(st["body_colors"])]
            )
            ax.set_title(f"{'abcdefghijklmnopqrstuvwxyz'[i % 26]}  {g}: {n} leg-record{'s' if n != 1 else ''}")
        axes[0].set_ylabel(IP_LABEL)
        keys = [
            Line2D([], [], color="0.55", lw=0.6, label="one leg-record"),
            Line2D([], [], color="0.3", marker="o", mfc="none", ls="none", label="excluded by the 3-SD rule"),
            Line2D([], [], color="k", lw=1.6, label="group mean ± SD (band)"),
        ]
        fig.legend(handles=keys, loc="outside lower center", ncol=3, frameon=False)
    return fig
