"""Figures of Shiozawa et al. (2021): Figs. 4, 5 and 6 and the Appendix 1 figure.

``plot_fig4``, ``plot_fig5``, ``plot_fig6`` and ``plot_figA1`` take DataFrames
(and the config mappings) and return a :class:`matplotlib.figure.Figure`; they
read and write nothing (:mod:`dipbalance.pipeline.figures` reads the artifacts
and writes the files with :func:`dipbalance.plots.style.save_figure`).

Every number that selects what is shown comes from the config (``figures``:
``body_model``, ``best_fit``; ``comparison``: ``low_window``, ``high_window``,
``sign``) or from the data. Presentation constants are collected in
:data:`~dipbalance.plots.style.DEFAULT_STYLE`; an optional ``figures["style"]``
mapping overrides any of them.

Failed sets (``status != "ok"``) are never drawn; a figure that would show one
carries a red note ``failed: <pset>`` (see :func:`~dipbalance.plots.style.figure_texts`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from matplotlib import colormaps, rc_context
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from scipy.stats import norm

from ..core.model import SingleParams
from ..formatting import PARAMETER, format_number, format_window
from .style import FREQ_LABEL, IP_LABEL, fixed_ticks, light_grid, new_figure, rc_params, style

__all__ = ["plot_fig4", "plot_fig5", "plot_fig6", "plot_figA1"]

# Roles and kinds of results/closed_form/ip_curves.parquet (dipbalance.pipeline.closed_form).
_ROLE_SET, _ROLE_B0, _ROLE_BINF = "set", "bound_sigma_r_0", "bound_sigma_r_inf"
_SYM = {"alpha": r"$\alpha$", "beta": r"$\beta$", "sigma_r": r"$\sigma_r$"}
_ALPHA_BETA = {"alpha": "α", "beta": "β"}


# ============================================================================ helpers
@dataclass
class _Ctx:
    """What the panels of one figure share: style, ``comparison`` config, best-fit set, closed-form curves,
    and the failed sets met while drawing (for :func:`_failed_note`)."""

    st: dict
    comp: dict
    bf: Mapping
    curves: object = None
    failed: list = field(default_factory=list)


def _context(figures: Mapping, comparison_cfg: Mapping | None = None, curves=None) -> _Ctx:
    return _Ctx(style(figures), dict(comparison_cfg or {}), figures["best_fit"], curves)


def _figure(st: dict, ncols: float, nrows: float) -> Figure:
    w, h = st["panel_size"]
    return new_figure(w * ncols, h * nrows, st["dpi"])


def _rc(st: dict) -> dict:
    return rc_params(st["font_size"])


def _same(values, target) -> np.ndarray:
    """Float equality as used to match config values with table values (inf-safe)."""
    v = np.asarray(values, dtype=float)
    t = float(target)
    if math.isinf(t):
        return np.isinf(v) & (np.sign(v) == np.sign(t))
    return np.isclose(v, t, rtol=1e-9, atol=0.0)


def _select(df, **params):
    """Rows of ``df`` whose columns equal ``params`` (floats compared with a relative tolerance)."""
    mask = np.ones(len(df), dtype=bool)
    for k, v in params.items():
        if v is None:
            continue
        mask &= (df[k].astype(str).to_numpy() == v) if isinstance(v, str) else _same(df[k], v)
    return df[mask]


def _is_ok(status) -> bool:
    return str(status) == "ok"


def _set_status(summary) -> dict:
    """``{pset: status}`` of every set in ``summary`` (first row per set)."""
    if summary is None or len(summary) == 0:
        return {}
    return summary.groupby("pset", sort=False)["status"].first().astype(str).to_dict()


def _ok_sets(rows, var: str, status: Mapping, failed: list) -> Iterator[tuple[float, str, object]]:
    """``(value, pset, rows)`` per set of ``rows``, by increasing ``var``; sets whose
    ``status`` is not ok (a set missing from ``status`` is ok) go to ``failed`` instead."""
    for v in sorted(rows[var].unique()):
        for pset, r in _select(rows, **{var: v}).groupby("pset", sort=False):
            if _is_ok(status.get(pset, "ok")):
                yield v, pset, r
            else:
                failed.append(pset)


def _body_order(body_models, figures: Mapping) -> list[str]:
    """Body models in table order, the configured ``figures.body_model`` first."""
    bodies = list(dict.fromkeys(body_models.astype(str))) if len(body_models) else []
    bodies.sort(key=lambda b: b != figures["body_model"])
    return bodies


def _value_label(var: str, v: float, bf: Mapping) -> str:
    """``<symbol> = <value>``, marked ``(best fit)`` at the best-fit value."""
    return f"{_SYM[var]} = {format_number(v, style=PARAMETER)}" + (" (best fit)" if _same([v], bf[var])[0] else "")


def _fixed_text(fixed: Mapping) -> str:
    return _values_text(fixed, {k: _SYM[k] for k in fixed})


def _values_text(values: Mapping, symbols: Mapping) -> str:
    """``<symbol> = <value>, ...`` of the ``symbols``' keys of ``values``, in the order of ``symbols``."""
    return ", ".join(f"{sym} = {format_number(values[k], style=PARAMETER)}" for k, sym in symbols.items())


def _window_text(win) -> str:
    return format_window(win) if win else ""


def _colors(values: Sequence[float], st: dict) -> dict:
    """A colour per sorted unique value, from ``st["cmap"]`` restricted to ``st["cmap_range"]``."""
    vals = sorted({float(v) for v in values})
    cmap = colormaps[st["cmap"]]
    lo, hi = st["cmap_range"]
    pos = np.linspace(lo, hi, len(vals)) if len(vals) > 1 else [lo]
    return {v: cmap(p) for v, p in zip(vals, pos, strict=False)}  # no value: pos is [lo], unused


def _body_color(i: int, st: dict):
    cols = st["body_colors"]
    return cols[i % len(cols)]


def _com_line(ax, label: bool = True) -> None:
    ax.axhline(1.0, color="0.3", ls="--", lw=0.9, zorder=1, label="CoM height" if label else None)


def _low_window(ax, comp: Mapping | None, st: dict, label: bool = True) -> None:
    if comp and comp.get("low_window"):
        lo, hi = comp["low_window"]
        ax.axvspan(
            lo,
            hi,
            color=st["window_color"],
            zorder=0,
            lw=0,
            label=f"{format_window((lo, hi))} (human IP ≈ CoM)" if label else None,
        )


def _freq_axes(ax, ylabel: str = IP_LABEL) -> None:
    ax.set_xlabel(FREQ_LABEL)
    ax.set_ylabel(ylabel)
    light_grid(ax, zorder=0)


def _freq_panels(axs, ctx: _Ctx) -> None:
    """Low window, CoM line and axis labels of a row of IP/CoM-over-frequency panels (legend labels and
    the y label on the first one only)."""
    for k, ax in enumerate(axs):
        _low_window(ax, ctx.comp, ctx.st, label=(k == 0))
        _com_line(ax, label=(k == 0))
        _freq_axes(ax, ylabel=IP_LABEL if k == 0 else "")


def _freq_limits(ax, freqs: Iterable[np.ndarray]) -> None:
    f = np.concatenate([np.asarray(x, dtype=float) for x in freqs if len(x)] or [np.array([0.0, 1.0])])
    f = np.unique(f[np.isfinite(f)])
    pad = float(np.min(np.diff(f))) if f.size > 1 else 0.5
    ax.set_xlim(max(0.0, f.min() - pad), f.max() + pad)


def _ylim_from(ax, values, floor: float | None = 0.0) -> None:
    """y limits that show the plotted mean curves (not the CI whiskers, which
    with few trials can be orders of magnitude wider), padded by 8 %."""
    v = np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in values] or [np.array([0.0, 1.0])])
    v = v[np.isfinite(v)]
    if v.size == 0:
        return
    lo, hi = float(min(v.min(), 1.0)), float(max(v.max(), 1.0))
    pad = 0.08 * (hi - lo)
    lo = floor if (floor is not None and lo >= floor) else lo - pad
    ax.set_ylim(lo, hi + pad)


def _log_ticks(ax, xs) -> None:
    """Ticks at the tested parameter values of a log x axis (few values), default ticks otherwise."""
    xs = np.unique(np.asarray(xs, dtype=float))
    xs = xs[np.isfinite(xs) & (xs > 0)]
    if xs.size == 0:
        return
    span = np.log10(xs.max() / xs.min()) if xs.size > 1 else 0.0
    pad = 10 ** max(0.08, 0.06 * span)
    ax.set_xlim(xs.min() / pad, xs.max() * pad)
    if xs.size <= 12:
        fixed_ticks(ax.xaxis, xs, PARAMETER)


def _failed_note(fig, failed: Sequence[str], st: dict) -> None:
    """Red note ``failed: <pset>`` (one line per set) above the panels (the
    figure's suptitle, for which the constrained layout makes room)."""
    failed = list(dict.fromkeys(failed))
    if failed:
        fig.suptitle(
            "\n".join(f"failed: {p} (not plotted)" for p in failed),
            x=0.005,
            ha="left",
            color=st["failed_color"],
            fontsize=st["font_size"],
        )


def _empty_note(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4", wrap=True)


def _text_box(ax, lines: Sequence[str]) -> None:
    """A white box of text lines in the upper right corner."""
    ax.text(
        0.97,
        0.97,
        "\n".join(lines),
        transform=ax.transAxes,
        ha="right",
        va="top",
        bbox=dict(fc="white", ec="0.7", lw=0.5),
    )


def _closed_form_of(curves, pset: str):
    """(f, IP/CoM) of the set's closed-form curve: band-weighted if present, else pointwise; None if absent."""
    if curves is None or len(curves) == 0:
        return None
    rows = curves[(curves["role"].astype(str) == _ROLE_SET) & (curves["pset"].astype(str) == pset)]
    for kind in ("band_weighted", "pointwise"):
        r = rows[rows["kind"].astype(str) == kind].sort_values("f_hz")
        if len(r):
            return r["f_hz"].to_numpy(float), r["ip_ratio"].to_numpy(float)
    return None


def _sim_curve(ax, rows, curves, color, label, st, errorbars: bool = True, shade: bool = False):
    """Mean +/- CI of one set (error bars or a shaded band), its closed form as a thin line.

    Returns the band centres and the plotted curve values (mean, closed form) for axis limits."""
    r = rows.sort_values("f_center_hz")
    f = r["f_center_hz"].to_numpy(float)
    m = r["ip_ratio_mean"].to_numpy(float)
    lo = r["ip_ratio_ci95_low"].to_numpy(float)
    hi = r["ip_ratio_ci95_high"].to_numpy(float)
    if errorbars:
        ax.errorbar(
            f,
            m,
            yerr=[m - lo, hi - m],
            color=color,
            lw=st["sim_linewidth"],
            marker="o",
            ms=st["marker_size"],
            capsize=st["capsize"],
            elinewidth=st["errorbar_linewidth"],
            label=label,
            zorder=3,
        )
    else:
        ax.plot(f, m, color=color, lw=st["sim_linewidth"], marker="o", ms=st["marker_size"], label=label, zorder=3)
    if shade:
        ax.fill_between(f, lo, hi, color=color, alpha=st["ci_alpha"], lw=0, zorder=2)
    cf = _closed_form_of(curves, str(r["pset"].iloc[0]))
    if cf is not None:
        ax.plot(
            *cf,
            color=color,
            lw=st["closed_form_linewidth"],
            alpha=st["closed_form_alpha"],
            ls="-",
            zorder=4,
            solid_capstyle="butt",
        )
    return f, [m] + ([cf[1]] if cf is not None else [])


def _closed_form_handle(st):
    """Legend entry that explains the thin closed-form lines."""
    return Line2D([], [], color="0.4", lw=st["closed_form_linewidth"]), "thin: closed form (App. 4)"


def _closed_form_legend(ax, st, **kw) -> None:
    """Legend of ``ax`` with an extra grey entry for the thin closed-form lines."""
    h, lab = ax.get_legend_handles_labels()
    ch, cl = _closed_form_handle(st)
    ax.legend(h + [ch], lab + [cl], **kw)


def _asym_band(ax, mean, ci, window, color, st) -> None:
    """Asymptote mean over the high window, drawn across it with its CI as a band."""
    if window is None or not np.isfinite(mean):
        return
    lo, hi = window
    ci = ci if np.isfinite(ci) else 0.0
    ax.fill_between([lo, hi], [mean - ci] * 2, [mean + ci] * 2, color=color, alpha=st["ci_alpha"], lw=0, zorder=2)
    ax.plot([lo, hi], [mean, mean], color=color, lw=0.8, ls=":", zorder=2)


def _pm(mean, ci) -> str:
    return f"{mean:.3f} ± {ci:.3f}" if np.isfinite(mean) else "n/a"


def _row(comparison, pset):
    if comparison is None or len(comparison) == 0:
        return None
    r = comparison[comparison["pset"].astype(str) == pset]
    return None if r.empty else r.iloc[0]


# ============================================================================ Fig. 4
class _Human(NamedTuple):
    """The human curve of Fig. 4, its per-band SD across subjects (NaN where the file has none) and its
    high-window asymptote (mean, CI) from ``human_comparison.csv``."""

    f: np.ndarray
    v: np.ndarray
    sd: np.ndarray
    asym: tuple[float, float]
    header: str  # first line of the asymptote boxes

    @classmethod
    def of(cls, human, comparison, hw) -> _Human:
        hf = human.sort_values("f_center_hz")
        row = _row(comparison, "human")
        asym = (row["asymptote_mean"], row["asymptote_ci95"]) if row is not None else (np.nan, np.nan)
        header = f"{format_window(hw)} asymptote:" if hw else "asymptote:"
        sd = hf["ip_ratio_sd"].to_numpy(float) if "ip_ratio_sd" in hf else np.full(len(hf), np.nan)
        return cls(hf["f_center_hz"].to_numpy(float), hf["ip_ratio"].to_numpy(float), sd, asym, header)

    @property
    def spread_note(self) -> str:
        """What panel a says of the curve's uncertainty."""
        if np.isfinite(self.sd).any():
            return "human: shaded ± SD across subjects"
        return "human: no per-band spread in the source"

    def draw(self, ax, ctx: _Ctx, label: str | None, zorder: float) -> None:
        """The curve, its ± SD band where the file has one, and its asymptote band."""
        st = ctx.st
        if np.isfinite(self.sd).any():
            ax.fill_between(
                self.f, self.v - self.sd, self.v + self.sd, color=st["human_color"], alpha=0.15, lw=0, zorder=zorder
            )
        ax.plot(
            self.f,
            self.v,
            color=st["human_color"],
            lw=st["sim_linewidth"],
            marker="o",
            ms=st["marker_size"],
            label=label,
            zorder=zorder,
        )
        _asym_band(ax, *self.asym, ctx.comp.get("high_window"), st["human_color"], st)


def _best_sets(summary, figures) -> tuple[list, list]:
    """Best-fit sets per body model: ``[(body_model, pset, rows)]`` for ok sets and the failed psets.

    The configured ``figures.body_model`` comes first, the others follow in table order.
    """
    bf = figures["best_fit"]
    rows = _select(summary, alpha=bf["alpha"], beta=bf["beta"], sigma_r=bf["sigma_r"])
    ok, failed = [], []
    for b in _body_order(rows["body_model"], figures):
        for pset, r in rows[rows["body_model"].astype(str) == b].groupby("pset", sort=False):
            (ok if _is_ok(r["status"].iloc[0]) else failed).append((b, pset, r))
    return ok, [p for _, p, _ in failed]


def plot_fig4(summary, comparison, curves, human, figures: Mapping, comparison_cfg: Mapping | None = None) -> Figure:
    """Fig. 4 of Shiozawa et al. (2021): human vs. best-fit simulated IP/CoM over frequency.

    Panels: **a** the human curve; **b** the best-fit set (``figures.best_fit``)
    of every body model that has it: mean IP/CoM with its 95 % CI per band and,
    as a thin line of the same colour, the closed-form (App. 4) band-weighted
    curve; **c** the simulated means (shaded CI) overlaid on the human curve.
    All panels: dashed CoM line (IP/CoM = 1), shaded ``comparison.low_window``
    and the 3-8 Hz asymptote (``comparison.high_window``) +/- CI from
    ``human_comparison.csv``, drawn across the window and written in a box.

    Parameters
    ----------
    summary : pandas.DataFrame
        ``results/tables/ip_summary.parquet`` (one row per set x band).
    comparison : pandas.DataFrame
        ``results/tables/human_comparison.csv`` (one row per set, plus ``pset == "human"``).
    curves : pandas.DataFrame
        ``results/closed_form/ip_curves.parquet``.
    human : pandas.DataFrame
        Human curve, columns ``f_center_hz``, ``ip_ratio``.
    figures : mapping
        The config's ``figures`` (``body_model``, ``best_fit``, optional ``style``).
    comparison_cfg : mapping, optional
        The config's ``comparison`` (``low_window``, ``high_window``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    ctx = _context(figures, comparison_cfg, curves)
    ok, failed = _best_sets(summary, figures)
    hum = _Human.of(human, comparison, ctx.comp.get("high_window"))
    with rc_context(_rc(ctx.st)):
        fig = _figure(ctx.st, 3, 1.15)
        axs = fig.subplots(1, 3, sharey=True)
        _freq_panels(axs, ctx)
        hum.draw(axs[0], ctx, "human", zorder=3)
        axs[0].set_title("a  human")
        _text_box(axs[0], [hum.header, f"human {_pm(*hum.asym)}", hum.spread_note])
        freqs, yvals = _fig4_simulations(axs[1], axs[2], ok, comparison, hum, ctx)
        _fig4_legend(fig, axs[:2], ctx.st, closed_form=bool(ok))
        for ax in axs:
            _freq_limits(ax, freqs)
        _ylim_from(axs[0], yvals)
        _failed_note(fig, failed, ctx.st)
    return fig


def _fig4_simulations(ax_b, ax_c, ok: list, comparison, hum: _Human, ctx: _Ctx) -> tuple[list, list]:
    """Panels b (best-fit sets, error bars) and c (shaded, over the human curve).

    Returns the frequencies and curve values drawn (human included), for the axis limits."""
    st, bf, hw = ctx.st, ctx.bf, ctx.comp.get("high_window")
    params = _values_text(bf, {"alpha": "α", "beta": "β", "sigma_r": "$σ_r$"})
    ax_b.set_title(f"b  simulation ({params})")
    ax_c.set_title("c  simulation overlaid on human")
    hum.draw(ax_c, ctx, None, zorder=5)
    box_b, box_c = [hum.header], [hum.header, f"human {_pm(*hum.asym)}"]
    freqs, yvals = [hum.f], [hum.v]
    for i, (body, pset, rows) in enumerate(ok):
        col = _body_color(i, st)
        f_, v_ = _sim_curve(ax_b, rows, ctx.curves, col, f"{body} (mean ± 95% CI)", st)
        freqs.append(f_)
        yvals += v_
        _sim_curve(ax_c, rows, ctx.curves, col, None, st, errorbars=False, shade=True)
        r = _row(comparison, pset)
        if r is not None and _is_ok(r["status"]):
            for ax in (ax_b, ax_c):
                _asym_band(ax, r["asymptote_mean"], r["asymptote_ci95"], hw, col, st)
            line = f"{body} {_pm(r['asymptote_mean'], r['asymptote_ci95'])}"
            box_b.append(line)
            box_c.append(line)
    if not ok:
        _empty_note(ax_b, "no best-fit set to show")
    for ax, box in ((ax_b, box_b), (ax_c, box_c)):
        if len(box) > 1:
            _text_box(ax, box)
    return freqs, yvals


def _fig4_legend(fig, axs, st: dict, closed_form: bool) -> None:
    """One legend for the three panels, under them: the entries of ``axs``, once each."""
    handles = {}
    for ax in axs:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    if closed_form:
        ch, cl = _closed_form_handle(st)
        handles[cl] = ch
    fig.legend(
        list(handles.values()), list(handles), loc="outside lower center", ncols=min(len(handles), 6), frameon=False
    )


# ============================================================================ Fig. 5
def plot_fig5(summary, comparison, curves, figures: Mapping, comparison_cfg: Mapping | None = None) -> Figure:
    """Fig. 5 of Shiozawa et al. (2021): effect of alpha, beta and sigma_r on the IP curve.

    All panels use ``figures.body_model``; the fixed parameters are those of
    ``figures.best_fit``. **a** alpha sweep (beta, sigma_r fixed); **b** beta
    sweep (alpha, sigma_r fixed); **c** sigma_r sweep (alpha, beta fixed):
    mean IP/CoM with 95 % CI error bars, the closed-form band-weighted curve as
    a thin line of the same colour, dashed CoM line and shaded low window.
    **d** mean difference (simulation - human, ``human_comparison.csv``) over
    the low window vs. beta, one line per alpha, at the best-fit sigma_r;
    **e** mean difference over the high window vs. sigma_r, one line per alpha,
    at the best-fit beta; error bars: CI of the mean difference. A sweep with
    one set or none draws what exists.

    Parameters
    ----------
    summary, comparison, curves : pandas.DataFrame
        ``ip_summary.parquet``, ``human_comparison.csv``, ``ip_curves.parquet``.
    figures : mapping
        The config's ``figures`` (``body_model``, ``best_fit``, optional ``style``).
    comparison_cfg : mapping, optional
        The config's ``comparison`` (``low_window``, ``high_window``, ``sign``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    ctx = _context(figures, comparison_cfg, curves)
    bf = ctx.bf
    body = figures["body_model"]
    summ = _select(summary, body_model=body)
    sims = (
        _select(comparison[comparison["pset"].astype(str) != "human"], body_model=body)
        if comparison is not None and len(comparison)
        else comparison
    )
    alpha_colors = _colors(summ["alpha"], ctx.st)
    with rc_context(_rc(ctx.st)):
        fig = _figure(ctx.st, 3, 2.05)
        axd = fig.subplot_mosaic([["a", "a", "b", "b", "c", "c"], ["d", "d", "d", "e", "e", "e"]])
        _freq_panels([axd[k] for k in "abc"], ctx)
        status = _set_status(summ)
        freqs, yvals = [], []
        for key, var, fixed in (
            ("a", "alpha", {"beta": bf["beta"], "sigma_r": bf["sigma_r"]}),
            ("b", "beta", {"alpha": bf["alpha"], "sigma_r": bf["sigma_r"]}),
            ("c", "sigma_r", {"alpha": bf["alpha"], "beta": bf["beta"]}),
        ):
            colors = alpha_colors if var == "alpha" else None
            f_, v_ = _sweep_panel(axd[key], key, var, _select(summ, **fixed), fixed, status, colors, ctx)
            freqs += f_
            yvals += v_
        for key in "abc":
            _freq_limits(axd[key], freqs)
            _ylim_from(axd[key], yvals)
        for panel in (
            _DiffPanel("d", "beta", "diff_low", {"sigma_r": bf["sigma_r"]}, "low_window"),
            _DiffPanel("e", "sigma_r", "diff_high", {"beta": bf["beta"]}, "high_window"),
        ):
            rows = _select(sims, **panel.fixed) if sims is not None and len(sims) else sims
            _difference_panel(axd[panel.key], panel, rows, alpha_colors, ctx)
        _failed_note(fig, ctx.failed, ctx.st)
    return fig


def _sweep_panel(
    ax, key: str, var: str, rows, fixed: Mapping, status: Mapping, colors: Mapping | None, ctx: _Ctx
) -> tuple[list, list]:
    """Fig. 5a-c: one curve per value of ``var`` among ``rows`` (colours from ``colors``, by default one per value).

    Returns the frequencies and curve values drawn, for the axis limits."""
    st = ctx.st
    colors = colors if colors is not None else _colors(rows[var].unique(), st)
    freqs, yvals = [], []
    for v, _pset, r in _ok_sets(rows, var, status, ctx.failed):
        f_, v_ = _sim_curve(ax, r, ctx.curves, colors[float(v)], _value_label(var, v, ctx.bf), st)
        freqs.append(f_)
        yvals += v_
    ax.set_title(f"{key}  {_SYM[var]} varied ({_fixed_text(fixed)})")
    if freqs:
        _closed_form_legend(ax, st, loc="upper right", frameon=False)
    else:
        _empty_note(ax, "no set in this sweep")
    return freqs, yvals


class _DiffPanel(NamedTuple):
    """Fig. 5d or 5e: its letter, the swept parameter ``var``, the difference column ``col`` of the comparison
    table, the parameters held ``fixed`` and the ``comparison`` key of its window."""

    key: str
    var: str
    col: str
    fixed: Mapping
    window: str


def _difference_panel(ax, panel: _DiffPanel, rows, alpha_colors: Mapping, ctx: _Ctx) -> None:
    """Fig. 5d/e: mean difference from the human curve over the panel's window (its column ``col``) vs. its
    ``var``, one line per alpha."""
    st, bf = ctx.st, ctx.bf
    key, var, col, fixed = panel.key, panel.var, panel.col, panel.fixed
    win = ctx.comp.get(panel.window)
    ax.axhline(0.0, color="0.3", ls="--", lw=0.9, zorder=1)
    ax.axvline(bf[var], color="0.6", ls=":", lw=0.9, zorder=1, label=f"best fit {_SYM[var]}")
    n_ok = 0
    if rows is not None and len(rows):
        alphas = sorted(rows["alpha"].unique())
        for i, a in enumerate(alphas):
            ra = _select(rows, alpha=a)
            bad = ~ra["status"].astype(str).eq("ok")
            ctx.failed += ra.loc[bad, "pset"].astype(str).tolist()
            ra = ra[~bad].sort_values(var)
            if ra.empty:
                continue
            # side-by-side offset on the log axis so that error bars at one value do not overlap
            shift = 10 ** (st["dodge_decades"] * (i - (len(alphas) - 1) / 2))
            ax.errorbar(
                ra[var].to_numpy(float) * shift,
                ra[f"{col}_mean"].to_numpy(float),
                yerr=ra[f"{col}_ci95"].to_numpy(float),
                color=alpha_colors.get(float(a), "k"),
                marker="o",
                ms=st["marker_size"] + 1,
                lw=st["sim_linewidth"],
                capsize=st["capsize"] + 1,
                elinewidth=st["errorbar_linewidth"],
                label=f"α = {format_number(a, style=PARAMETER)}",
                zorder=3,
            )
            n_ok += 1
    ax.set_xscale("log")
    ax.set_xlabel(_SYM[var])
    sign = "human − simulation" if ctx.comp.get("sign") == "human_minus_sim" else "simulation − human"
    ax.set_ylabel(f"mean difference, {_window_text(win)}\n({sign}, IP/CoM)")
    ax.set_title(f"{key}  {_window_text(win)} difference vs. {_SYM[var]} ({_fixed_text(fixed)})")
    light_grid(ax, which="both")
    if n_ok:
        _log_ticks(ax, rows[var].to_numpy(float))
        ax.legend(loc="best", frameon=False)
    else:
        _empty_note(ax, "no set to compare")


# ============================================================================ Fig. 6
def plot_fig6(curves, figures: Mapping, summary=None) -> Figure:
    """Fig. 6 of Shiozawa et al. (2021) (App. 4): closed-form IP/CoM bounds
    sigma_r = 0 (hip noise only) and sigma_r = inf (ankle noise only).

    For ``figures.best_fit`` alpha and beta, one panel per body model that has
    them: the two pointwise bounds (roles ``bound_sigma_r_0`` and
    ``bound_sigma_r_inf``) and, between them, the pointwise closed-form curves
    of every tested sigma_r at that (body model, alpha, beta); dashed CoM line.

    Parameters
    ----------
    curves : pandas.DataFrame
        ``results/closed_form/ip_curves.parquet``.
    figures : mapping
        The config's ``figures`` (``best_fit``, ``body_model``, optional ``style``).
    summary : pandas.DataFrame, optional
        ``ip_summary.parquet``; if given, sets whose simulation failed are
        left out and named in a note.

    Returns
    -------
    matplotlib.figure.Figure
    """
    ctx = _context(figures, curves=curves)
    st, bf = ctx.st, ctx.bf
    rows = _select(curves, alpha=bf["alpha"], beta=bf["beta"]) if len(curves) else curves
    pw = rows[rows["kind"].astype(str) == "pointwise"] if len(rows) else rows
    bodies = _body_order(pw["body_model"] if len(pw) else [], figures)
    with rc_context(_rc(st)):
        n = max(1, len(bodies))
        fig = _figure(st, n, 1.1)
        axs = np.atleast_1d(fig.subplots(1, n, sharey=True, squeeze=False)[0])
        if not bodies:
            _empty_note(axs[0], f"no closed-form curves for {_values_text(bf, _ALPHA_BETA)}")
        # first analysis band centre: the band-weighted rows are at the band centres
        bw = curves[curves["kind"].astype(str) == "band_weighted"]["f_hz"] if len(curves) else []
        f_from = float(np.min(bw)) if len(bw) else float(np.quantile(pw["f_hz"], 0.05)) if len(pw) else 0.0
        set_rows = pw[pw["role"].astype(str) == _ROLE_SET] if len(pw) else pw
        colors = _colors(set_rows["sigma_r"] if len(set_rows) else [], st)  # same colours in every panel
        status = _set_status(summary)
        ymax = []
        for k, (ax, body) in enumerate(zip(axs, bodies, strict=False)):  # no body: one empty axes
            ymax += _bounds_panel(ax, k, body, pw[pw["body_model"].astype(str) == body], colors, status, f_from, ctx)
        if ymax:
            axs[0].set_ylim(min(0.0, float(np.nanmin(pw["ip_ratio"]))), max(ymax))
        _failed_note(fig, ctx.failed, st)
    return fig


def _bounds_panel(ax, k: int, body: str, r, colors: Mapping, status: Mapping, f_from: float, ctx: _Ctx) -> list:
    """Fig. 6, one body model: the closed form of every tested sigma_r between the two bounds.

    Returns the upper y limits that show the bounds from ``f_from`` Hz on."""
    st, bf = ctx.st, ctx.bf
    _com_line(ax)
    _freq_axes(ax, ylabel=IP_LABEL if k == 0 else "")
    for s, _pset, rs in _ok_sets(r[r["role"].astype(str) == _ROLE_SET], "sigma_r", status, ctx.failed):
        rs = rs.sort_values("f_hz")
        ax.plot(
            rs["f_hz"],
            rs["ip_ratio"],
            color=colors[float(s)],
            lw=st["sim_linewidth"] * 0.8,
            label=_value_label("sigma_r", s, bf),
            zorder=3,
        )
    tops = []
    for role, lab, ls in (
        (_ROLE_B0, r"$\sigma_r = 0$ (hip noise only)", "-"),
        (_ROLE_BINF, r"$\sigma_r = \infty$ (ankle noise only)", "-."),
    ):
        rb = r[r["role"].astype(str) == role].sort_values("f_hz")
        if len(rb):
            ax.plot(rb["f_hz"], rb["ip_ratio"], color="black", lw=st["sim_linewidth"] * 1.3, ls=ls, label=lab, zorder=4)
            tops.append(_visible_top(rb, f_from))
    _freq_limits(ax, [r["f_hz"].to_numpy(float)])
    ax.set_title(f"{'abcdefgh'[k % 8]}  {body}: {_values_text(bf, _ALPHA_BETA)}")
    ax.legend(loc="upper right", frameon=False)
    return tops


def _visible_top(rows, f_from: float) -> float:
    """Upper y limit that shows a curve from ``f_from`` Hz on (the pointwise
    closed form rises without bound towards 0 Hz), padded by 8 %."""
    f = rows["f_hz"].to_numpy(float)
    v = rows["ip_ratio"].to_numpy(float)
    sel = f >= f_from - 1e-9
    top = np.nanmax(v[sel]) if sel.any() else np.nanmax(v)
    return float(max(top, 1.0) * 1.08)


# ============================================================================ App. 1
def plot_figA1(table, meta: Mapping, figures: Mapping, confidence: float = 0.95) -> Figure:
    """Appendix 1 of Shiozawa et al. (2021): IP/CoM of the single inverted pendulum.

    Simulated band-wise IP/CoM (mean +/- z * SE, z the normal quantile of
    ``confidence``: 1.96 at 95 %) for each LQR controller alpha, the closed form
    ``(j' W^2 + m g c) / (m c W^2) / c``, its high-frequency asymptote
    ``(c + j / (m c)) / c`` (always > 1) and the dashed CoM line.

    Parameters
    ----------
    table : pandas.DataFrame
        ``results/appendix1/single_pendulum_ip.parquet`` (``kind`` ``simulated`` / ``closed_form``).
    meta : mapping
        Its ``dipbalance`` metadata: ``m``, ``c``, ``j``.
    figures : mapping
        The config's ``figures`` (optional ``style``).
    confidence : float
        Confidence of the error bars.

    Returns
    -------
    matplotlib.figure.Figure
    """
    st = style(figures)
    z = float(norm.ppf(0.5 + confidence / 2))
    c = float(meta["c"])
    asym = SingleParams(m=float(meta["m"]), c=c, j=float(meta["j"])).ip_high_frequency() / c
    sim = table[table["kind"].astype(str) == "simulated"]
    cf = table[table["kind"].astype(str) == "closed_form"].sort_values("f_hz")
    alphas = sorted(sim["alpha"].unique())
    colors = _colors(alphas, st)
    with rc_context(_rc(st)):
        fig = _figure(st, 1.5, 1.25)
        ax = fig.subplots()
        _com_line(ax)
        _freq_axes(ax)
        ax.axhline(asym, color="tab:red", lw=1.0, ls=":", zorder=1, label=f"asymptote (c + j/(mc))/c = {asym:.3f}")
        for a in alphas:
            r = _select(sim, alpha=a).sort_values("f_hz")
            ax.errorbar(
                r["f_hz"],
                r["ip_ratio"],
                yerr=z * r["ip_m_se"].to_numpy(float) / c,
                color=colors[float(a)],
                marker="o",
                ms=st["marker_size"],
                lw=st["sim_linewidth"] * 0.7,
                capsize=st["capsize"],
                elinewidth=st["errorbar_linewidth"],
                label=f"simulated, α = {format_number(a, style=PARAMETER)}",
                zorder=3,
            )
        if len(cf):
            ax.plot(
                cf["f_hz"],
                cf["ip_ratio"],
                color="black",
                lw=st["closed_form_linewidth"] * 1.5,
                zorder=2,
                label=r"closed form $(j'\Omega^2 + mgc)/(mc\Omega^2)$ / c",
            )
        _freq_limits(ax, [sim["f_hz"].to_numpy(float)])
        if len(sim):
            f0 = sim["f_hz"].min()
            vis = np.concatenate(
                [
                    sim["ip_ratio"].to_numpy(float) + z * sim["ip_m_se"].to_numpy(float) / c,
                    cf.loc[cf["f_hz"] >= f0, "ip_ratio"].to_numpy(float),
                    [asym],
                ]
            )
            ax.set_ylim(0.0, float(np.nanmax(vis)) * 1.08)
        ax.set_title(
            f"Single inverted pendulum (App. 1): IP/CoM, mean ± {z:.2f} SE "
            f"({int(sim['n_trials'].max()) if len(sim) else 0} trials)"
        )
        ax.legend(loc="upper right", frameon=False)
    return fig
