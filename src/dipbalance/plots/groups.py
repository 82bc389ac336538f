"""Figures of the per-group and per-subject fits and of the estimators' bias (beyond the paper).

- :func:`plot_group_fits` -- in the style of Fig. 4: each human group's curve, its fitted closed-form
  model and the Monte Carlo confirmation of the fitted set, one panel per group, and all groups
  overlaid;
- :func:`plot_subject_fits` -- the distribution of the per-subject beta and sigma_r per group, with the
  two-sample test, and beta against sigma_r;
- :func:`plot_estimator_bias` -- Monte Carlo mean minus closed form per frequency for each estimator.

Data in, :class:`matplotlib.figure.Figure` out (:mod:`dipbalance.pipeline.groups` reads and writes).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib import rc_context
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from ..formatting import format_window
from .style import FREQ_LABEL, IP_LABEL, interval_errorbar, light_grid, new_figure, rc_params, style

__all__ = ["plot_group_fits", "plot_subject_fits", "plot_estimator_bias", "VARIANT_LABELS", "series_label"]

#: How each variant of an estimator in ``estimator_bias.csv`` reads in a legend (in the table's order).
VARIANT_LABELS = {
    "hamming": "Hamming window (paper)",
    "hann": "Hann window",
    "per_trial": "per trial",
    "pooled": "pooled spectra",
}


def series_label(estimator: str, variant: str) -> str:
    """The legend name of one estimator and variant of ``estimator_bias.csv``, e.g. ``bpf_pca, Hann window``."""
    return f"{estimator}, {VARIANT_LABELS.get(variant, variant)}"


_LETTERS = "abcdefghijklmnopqrstuvwxyz"


def _figure(st: Mapping, ncols: float, nrows: float):
    w, h = st["panel_size"]
    return new_figure(w * ncols, h * nrows, st["dpi"])


def _color(i: int, st: Mapping):
    cols = st["body_colors"]
    return cols[i % len(cols)]


def _com_line(ax, label: str | None = "CoM height") -> None:
    ax.axhline(1.0, color="0.3", ls="--", lw=0.9, zorder=1, label=label)


def _box(ax, lines: Sequence[str], loc: str = "upper right") -> None:
    x, ha = (0.97, "right") if loc.endswith("right") else (0.03, "left")
    y, va = (0.97, "top") if loc.startswith("upper") else (0.03, "bottom")
    ax.text(x, y, "\n".join(lines), transform=ax.transAxes, ha=ha, va=va, bbox=dict(fc="white", ec="0.7", lw=0.5))


def _failed(fig, notes: Sequence[str], st: Mapping) -> None:
    if notes:
        fig.suptitle("\n".join(notes), x=0.005, ha="left", color=st["failed_color"], fontsize=st["font_size"])


def _kind(curves, group: str, kind: str):
    r = curves[(curves["group"].astype(str) == group) & (curves["kind"].astype(str) == kind)].sort_values("f_hz")
    return r if len(r) else None


# ============================================================================ group fits
def _human_and_model(ax, hum, mod, color, st: Mapping) -> None:
    """A group's human curve (+/- SD across subjects if given) and its fitted closed form."""
    if hum is not None:
        if np.isfinite(hum["lo"]).any():
            ax.fill_between(
                hum["f_hz"],
                hum["lo"],
                hum["hi"],
                color="0.6",
                alpha=st["ci_alpha"],
                lw=0,
                zorder=1,
                label="human ± SD across subjects",
            )
        ax.plot(
            hum["f_hz"],
            hum["ip_ratio"],
            color=st["human_color"],
            lw=st["sim_linewidth"],
            marker="o",
            ms=st["marker_size"],
            zorder=3,
            label="human",
        )
    if mod is not None:
        ax.plot(
            mod["f_hz"],
            mod["ip_ratio"],
            color=color,
            lw=st["sim_linewidth"] + 0.4,
            zorder=4,
            label="fitted closed form",
        )


def _group_panel(ax, curves, fit: Mapping, color, st: Mapping) -> str | None:
    """One group: human curve (+/- SD if given), fitted model, simulated mean +/- 95 % CI. Returns a
    failure note if the simulation is not ok."""
    g = str(fit["group"])
    hum, mod, sim = (_kind(curves, g, k) for k in ("human", "model", "simulation"))
    _human_and_model(ax, hum, mod, color, st)
    note = None
    if sim is not None and str(fit.get("sim_status", "ok")) == "ok":
        interval_errorbar(
            ax,
            sim["f_hz"],
            sim["ip_ratio"],
            sim["lo"],
            sim["hi"],
            color,
            st,
            marker="s",
            mfc="white",
            zorder=5,
            label="simulated (mean ± 95% CI)",
        )
    elif sim is not None or fit.get("sim_status") not in (None, "ok"):
        note = f"{g}: simulation of {fit.get('pset', '?')} {fit.get('sim_status', 'missing')} (not plotted)"
    _box(
        ax,
        [
            f"β = {fit['beta']:.3g}, $σ_r$ = {fit['sigma_r']:.3g}",
            f"RMSE closed form {fit['rmse']:.3f}",
            f"RMSE simulated {fit['sim_rmse']:.3f}"
            if np.isfinite(fit.get("sim_rmse", np.nan))
            else "RMSE simulated n/a",
        ],
    )
    return note


def _overlay_panel(ax, curves, fits, st: Mapping) -> None:
    for i, fit in enumerate(fits):
        g, col = str(fit["group"]), _color(i, st)
        hum, mod = _kind(curves, g, "human"), _kind(curves, g, "model")
        if hum is not None:
            ax.plot(hum["f_hz"], hum["ip_ratio"], ls="none", marker="o", ms=st["marker_size"], color=col, label=g)
        if mod is not None:
            ax.plot(mod["f_hz"], mod["ip_ratio"], color=col, lw=st["sim_linewidth"])


def plot_group_fits(curves, fits, figures: Mapping | None = None):
    """Fig. 4 style figure of the per-group fits.

    Parameters
    ----------
    curves : pandas.DataFrame
        Columns ``group``, ``kind`` (``human`` | ``model`` | ``simulation``), ``f_hz``, ``ip_ratio``,
        ``lo``, ``hi`` (human: +/- SD across subjects, NaN if unknown; simulation: 95 % CI).
    fits : pandas.DataFrame
        ``results/tables/group_fits.csv``: ``group``, ``body_model``, ``estimator``, ``beta``,
        ``sigma_r``, ``rmse``, ``sim_rmse``, ``sim_status``, ``pset``.
    figures : mapping, optional
        The config's ``figures`` (``style``).
    """
    st = style(figures)
    rows = list(fits.to_dict("records"))
    n = len(rows) + (1 if len(rows) > 1 else 0)
    with rc_context(rc_params(st["font_size"])):
        fig = _figure(st, max(n, 1), 1.15)
        axs = np.atleast_1d(fig.subplots(1, max(n, 1), sharey=True))
        notes = []
        for k, (ax, fit) in enumerate(zip(axs, rows)):
            note = _group_panel(ax, curves, fit, _color(k, st), st)
            notes += [note] if note else []
            ax.set_title(f"{_LETTERS[k]}  {fit['group']} ({fit['estimator']}, {fit['body_model']})")
        if len(rows) > 1:
            _overlay_panel(axs[-1], curves, rows, st)
            axs[-1].set_title(f"{_LETTERS[len(rows)]}  all groups: data (dots), fits (lines)")
            axs[-1].legend(loc="upper right", frameon=False)
        for k, ax in enumerate(axs):
            _com_line(ax, "CoM height" if k == 0 else None)
            ax.set_xlabel(FREQ_LABEL)
            light_grid(ax, zorder=0)
        axs[0].set_ylabel(IP_LABEL)
        h, lab = axs[0].get_legend_handles_labels()
        fig.legend(h, lab, loc="outside lower center", ncols=max(len(lab), 1), frameon=False)
        _ylim(axs[0], curves[curves["kind"].isin(["human", "model"])]["ip_ratio"])
        _failed(fig, notes, st)
    return fig


def _ylim(ax, values, floor: float = 0.0) -> None:
    """y limits of the data and model curves (with 10 % padding, from ``floor``): a simulated mean or CI
    of a few short trials can be orders of magnitude off and is clipped."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size:
        hi = max(float(v.max()), 1.0)
        ax.set_ylim(min(floor, float(v.min())), hi + 0.1 * (hi - floor))


# ============================================================================ subject fits
def _strip(ax, values: np.ndarray, x: float, color, st: Mapping) -> None:
    """Box (median, IQR, whiskers to 1.5 IQR) and the points, jittered across the box."""
    v = np.sort(values[np.isfinite(values)])
    if v.size == 0:
        return
    ax.boxplot(
        [v],
        positions=[x],
        widths=0.5,
        showfliers=False,
        medianprops=dict(color=color, lw=1.5),
        boxprops=dict(color="0.4"),
        whiskerprops=dict(color="0.4"),
        capprops=dict(color="0.4"),
    )
    dx = np.random.default_rng(0).uniform(-0.18, 0.18, v.size)  # fixed jitter: reruns give identical files
    ax.plot(x + dx, v, ls="none", marker="o", ms=st["marker_size"] + 0.5, color=color, alpha=0.7, zorder=3)


def _plain_log(axis) -> None:
    """Log axis labelled with plain numbers at 1, 2, 5 x 10^k."""
    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def _test_line(tests, p: str) -> str:
    if tests is None or len(tests) == 0:
        return ""
    r = tests[tests["parameter"] == p]
    if r.empty:
        return ""
    r = r.iloc[0]
    name = "Welch t (log)" if r["test"] == "welch_t_log" else "Mann–Whitney U"
    return f"\n{name} = {r['statistic']:.3g}, p = {r['p_value']:.2g}"


def plot_subject_fits(subjects, tests=None, group_fits=None, figures: Mapping | None = None):
    """Per-subject beta and sigma_r per group (box and points; the group's own fit as a diamond),
    with the chosen two-sample test in the panel, and beta against sigma_r.

    Parameters
    ----------
    subjects : pandas.DataFrame
        ``results/tables/subject_fits.csv``: ``group``, ``subject``, ``beta``, ``sigma_r``, ``rmse``.
    tests : pandas.DataFrame, optional
        ``results/tables/subject_tests.csv``.
    group_fits : pandas.DataFrame, optional
        ``results/tables/group_fits.csv`` (the fit of each group's mean curve).
    """
    st = style(figures)
    groups = list(dict.fromkeys(subjects["group"].astype(str)))
    gf = {} if group_fits is None else {str(r["group"]): r for r in group_fits.to_dict("records")}
    with rc_context(rc_params(st["font_size"])):
        fig = _figure(st, 3, 1.1)
        axs = fig.subplots(1, 3)
        for k, (p, sym) in enumerate((("beta", "β"), ("sigma_r", "$σ_r$"))):
            ax = axs[k]
            for i, g in enumerate(groups):
                _strip(ax, subjects.loc[subjects["group"] == g, p].to_numpy(float), i, _color(i, st), st)
                if g in gf:
                    ax.plot(
                        i + 0.38,
                        gf[g][p],
                        marker="D",
                        color="black",
                        ms=st["marker_size"] + 2,
                        ls="none",
                        label="fit of the group's mean curve" if i == 0 else None,
                    )
            ax.set_xticks(range(len(groups)), [f"{g}\n(n = {int((subjects['group'] == g).sum())})" for g in groups])
            ax.set_yscale("log")
            _plain_log(ax.yaxis)
            ax.set_xlim(-0.6, len(groups) - 0.4)
            ax.set_ylabel(sym)
            ax.set_title(f"{_LETTERS[k]}  per-subject {sym}{_test_line(tests, p)}", loc="left")
            light_grid(ax)
        if gf:
            fig.legend(*axs[0].get_legend_handles_labels(), loc="outside lower center", frameon=False)
        for i, g in enumerate(groups):
            s = subjects[subjects["group"] == g]
            axs[2].plot(
                s["beta"],
                s["sigma_r"],
                ls="none",
                marker="o",
                ms=st["marker_size"] + 0.5,
                color=_color(i, st),
                alpha=0.7,
                label=g,
            )
        axs[2].set(xscale="log", yscale="log", xlabel="β", ylabel="$σ_r$", title="c  β against $σ_r$ per subject")
        _plain_log(axs[2].xaxis)
        _plain_log(axs[2].yaxis)
        axs[2].legend(frameon=False)
        light_grid(axs[2])
    return fig


# ============================================================================ estimator bias
def plot_estimator_bias(bias, figures: Mapping | None = None, window: Sequence[float] | None = None):
    """Monte Carlo mean minus closed-form expectation per frequency, per set (columns) and estimator.

    Top row: relative bias (%) +/- SE; bottom row: bias / SE with the +/- 4 SE lines. ``window``
    (Hz, the report's bias window) is shaded. The y limits hold the 1st-99th percentile of each row (where the
    closed-form IP is near zero a relative bias explodes and would hide the rest); a point beyond them is drawn
    at the limit as a triangle pointing out, and the legend says so.

    Parameters
    ----------
    bias : pandas.DataFrame
        ``results/tables/estimator_bias.csv``: ``pset``, ``estimator``, ``variant``, ``f_hz``, ``rel_bias``,
        ``rel_se``, ``z``.
    """
    st = style(figures)
    psets = list(dict.fromkeys(bias["pset"].astype(str)))
    series = list(dict.fromkeys(zip(bias["estimator"], bias["variant"])))
    with rc_context(rc_params(st["font_size"])):
        fig = _figure(st, max(len(psets), 1.6), 1.9)
        axs = np.array(fig.subplots(2, max(len(psets), 1), sharex=True, squeeze=False))
        for j, pset in enumerate(psets):
            for i, (e, v) in enumerate(series):
                sel = (bias["pset"].astype(str) == pset) & (bias["estimator"] == e) & (bias["variant"] == v)
                r = bias[sel].sort_values("f_hz")
                if r.empty:
                    continue
                kw = dict(color=_color(i, st), marker="o", ms=st["marker_size"], lw=0.9, label=series_label(e, v))
                axs[0, j].errorbar(
                    r["f_hz"],
                    100 * r["rel_bias"],
                    yerr=100 * r["rel_se"],
                    capsize=st["capsize"],
                    elinewidth=st["errorbar_linewidth"],
                    **kw,
                )
                axs[1, j].plot(r["f_hz"], r["z"], **kw)
            axs[0, j].set_title(f"{_LETTERS[j]}  {pset}")
            _bias_axes(axs[:, j], window, st)
            sel = bias["pset"].astype(str) == pset
            for row, col, scale, include in ((0, "rel_bias", 100.0, (0.0,)), (1, "z", 1.0, (-4.0, 4.0))):
                lim = _robust_ylim(axs[row, j], scale * bias.loc[sel, col], include)
                for i, (e, v) in enumerate(series):
                    r = bias[sel & (bias["estimator"] == e) & (bias["variant"] == v)]
                    _mark_beyond(axs[row, j], r["f_hz"], scale * r[col], lim, _color(i, st))
        axs[0, 0].set_ylabel("(MC mean − closed form) / closed form (%)")
        axs[1, 0].set_ylabel("(MC mean − closed form) / SE")
        h, lab = axs[0, 0].get_legend_handles_labels()
        if window is not None:
            h.append(Patch(color=st["window_color"], lw=0))
            lab.append(f"shaded: {format_window(window)}, the window of the report's bias summary")
        h += [Line2D([], [], color="0.5", ls=":", lw=0.8), Line2D([], [], color="0.4", marker="^", ls="none", ms=4)]
        lab += ["±4 SE", "beyond the axis (drawn at its limit)"]
        fig.legend(h, lab, loc="outside lower center", ncols=3, frameon=False)
    return fig


def _mark_beyond(ax, f, values, lim, color) -> None:
    """Values outside ``lim`` drawn at the limit, as a triangle pointing the way they go."""
    if lim is None:
        return
    f, v = np.asarray(f, dtype=float), np.asarray(values, dtype=float)
    for side, marker, y in ((v > lim[1], "^", lim[1]), (v < lim[0], "v", lim[0])):
        if side.any():
            ax.plot(f[side], np.full(side.sum(), y), ls="none", marker=marker, ms=4, color=color, clip_on=False)


def _robust_ylim(ax, values, include=(0.0,)) -> tuple[float, float] | None:
    """y limits of the 1st-99th percentile of ``values`` (and ``include``), padded by 15 %: where the
    closed-form IP is near zero a relative bias explodes and would hide the rest. Returns the limits."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    lo, hi = np.percentile(v, [1, 99])
    lo, hi = min(lo, *include), max(hi, *include)
    pad = 0.15 * (hi - lo) or 1.0
    ax.set_ylim(lo - pad, hi + pad)
    return lo - pad, hi + pad


def _bias_axes(col, window, st: Mapping) -> None:
    for ax in col:
        ax.axhline(0.0, color="0.3", lw=0.8)
        if window is not None:
            ax.axvspan(*window, color=st["window_color"], lw=0, zorder=0)
        light_grid(ax, zorder=0)
    for z in (-4, 4):
        col[1].axhline(z, color="0.5", ls=":", lw=0.8)
    col[1].set_xlabel(FREQ_LABEL)
