"""Figures of the systematic (beta, sigma_r) fit and of the parameter sensitivity.

- :func:`heat_map` -- rmse of the band-weighted closed form (App. 4) against
  the human curve over the (beta, sigma_r) grid of :func:`dipbalance.fit.grid.grid_table`,
  with the zero contours of the two average differences of "Comparison of
  Simulation and Human Experimental Results" (3-8 Hz and 1.2-2.6 Hz), the
  optima of :mod:`dipbalance.fit.grid` and the paper's best fit (beta 0.3,
  sigma_r 0.9, "Best-Fit Model Parameter Set"); below, the IP/CoM curves of
  these sets with the human curve.
- :func:`tornado` -- changes of the crossing frequency and of the 3-8 Hz
  asymptote under +/- ``rel`` changes of each Table 1 parameter
  (:func:`dipbalance.fit.sensitivity.sensitivity`), one row of panels per body
  model; with a refit, a third panel shows where the refitted optima move.

Both take DataFrames / mappings and return a :class:`matplotlib.figure.Figure`;
they read and write nothing (:mod:`dipbalance.pipeline.figures` does).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib import rc_context
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..formatting import format_number
from .style import FREQ_LABEL, IP_LABEL, fixed_ticks, light_grid, new_figure, rc_params

__all__ = ["heat_map", "tornado", "MARKERS", "PAPER_BEST_FIT"]

#: Marker, colour and label of each optimum key of :func:`dipbalance.pipeline.fit.run_fit_grid`.
MARKERS = {
    "paper_procedure": ("*", "tab:red", "paper procedure (grid)"),
    "paper_procedure_iterated": ("^", "tab:orange", "paper procedure, iterated (grid)"),
    "paper_procedure_refined": ("*", "none", "paper procedure (off grid)"),
    "rmse": ("D", "tab:blue", "min rmse (grid)"),
    "rmse_refined": ("D", "none", "min rmse (off grid)"),
    "paper_best_fit": ("X", "magenta", "paper best fit"),
}
#: ``(beta, sigma_r)`` of the paper's best fit ("Best-Fit Model Parameter Set"), marked in the heat map.
PAPER_BEST_FIT = (0.3, 0.9)
_EDGE = {"paper_procedure_refined": "tab:red", "rmse_refined": "tab:blue"}
_RC = rc_params(8.0, title_size=8.5, legend_size=6.8)
_DPI = 200
_WINDOWS = {"low_window": [1.2, 2.6], "high_window": [3.0, 8.0]}  # without a ``comparison`` config
_LETTERS = "abcdefghijkl"
_CB_TICKS = (0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0)


def _pair(beta, sigma_r) -> str:
    """``beta, sigma_r`` of a legend entry, 3 significant digits each."""
    return f"{format_number(beta, '.3g')}, {format_number(sigma_r, '.3g')}"


def _edges(v) -> np.ndarray:
    """Cell edges of sorted positive values on a log axis (geometric midpoints)."""
    lv = np.log(np.asarray(v, dtype=float))
    if lv.size == 1:
        return np.exp(lv[0] + np.array([-0.05, 0.05]))
    mid = (lv[:-1] + lv[1:]) / 2
    return np.exp(np.concatenate([[2 * lv[0] - mid[0]], mid, [2 * lv[-1] - mid[-1]]]))


def _by_body(optima) -> dict:
    """``{body_model: optimum mapping}`` from a mapping keyed by body or a sequence of optimum JSONs."""
    if optima is None:
        return {}
    if isinstance(optima, Mapping):
        if "body_model" in optima and "paper_procedure" in optima:
            return {str(optima["body_model"]): optima}
        return {str(k): v for k, v in optima.items()}
    return {str(o["body_model"]): o for o in optima}


def _log_ticks(axis, values) -> None:
    """Ticks at round values (0.1, 0.2, 0.3, 0.5, 1, ...) within ``values``, if there are two or more."""
    v = np.asarray(values, dtype=float)
    nice = np.array([0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0])
    t = nice[(nice >= v.min() * 0.999) & (nice <= v.max() * 1.001)]
    if t.size >= 2:
        fixed_ticks(axis, t, format_number, minor=True)


# ============================================================================ heat map
def heat_map(
    grid_df,
    optima=None,
    human=None,
    *,
    paper_best_fit=PAPER_BEST_FIT,
    comparison: Mapping | None = None,
    show_curves: bool = True,
) -> Figure:
    """rmse over (beta, sigma_r) per body model, with the optima marked.

    Parameters
    ----------
    grid_df : pandas.DataFrame
        :func:`dipbalance.fit.grid.grid_table` output; several body models
        (column ``body_model``) give one column of panels each.
    optima : mapping or sequence, optional
        Optimum JSON(s) of :func:`dipbalance.pipeline.fit.run_fit_grid` (keys of
        :data:`MARKERS` with ``beta`` / ``sigma_r``, and ``curves``), either
        ``{body_model: json}`` or a list of JSONs with ``body_model``.
    human : array_like, optional
        Human IP/CoM per band for the curve row (default: the human curve
        stored in ``optima[...]["curves"]``).
    paper_best_fit : (float, float)
        ``(beta, sigma_r)`` marked with a cross.
    comparison : mapping, optional
        The config's ``comparison``; its windows are shaded in the curve row.
    show_curves : bool
        Draw the row of IP/CoM curves (needs ``curves`` in ``optima``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    opt = _by_body(optima)
    bodies = list(dict.fromkeys(grid_df["body_model"].astype(str)))
    have_curves = show_curves and any("curves" in opt.get(b, {}) for b in bodies)
    nrow, ncol = (2 if have_curves else 1), max(1, len(bodies))
    vmin = float(np.nanmin(grid_df["rmse"])) if len(grid_df) else 0.01
    vmax = float(np.nanmax(grid_df["rmse"])) if len(grid_df) else 1.0
    norm = LogNorm(vmin=max(vmin, 1e-4), vmax=max(vmax, vmin * 1.01))
    comp = comparison or _WINDOWS
    with rc_context(_RC):
        fig = new_figure(4.3 * ncol + 0.6, 3.6 * nrow + 0.3, _DPI)
        axs = np.atleast_2d(fig.subplots(nrow, ncol, squeeze=False))
        mesh = None
        for k, body in enumerate(bodies):
            o = opt.get(body, {})
            g = grid_df[grid_df["body_model"].astype(str) == body]
            mesh = _rmse_panel(axs[0, k], g, norm, o, paper_best_fit, f"{_LETTERS[k]}  {body}")
            if have_curves:
                _curve_panel(axs[1, k], o, human, comp, body, _LETTERS[ncol + k])
        if mesh is not None:
            _colorbar(fig, list(axs[0]), mesh, norm)
    return fig


def _rmse_panel(ax, g, norm, o: Mapping, paper_best_fit, title: str):
    """rmse of one body model over its (beta, sigma_r) grid ``g``, zero contours, optima ``o``. Returns the mesh."""
    b = np.unique(g["beta"].to_numpy(float))
    s = np.unique(g["sigma_r"].to_numpy(float))
    piv = {
        c: g.pivot_table(index="sigma_r", columns="beta", values=c).reindex(index=s, columns=b).to_numpy()
        for c in ("rmse", "diff_low_mean", "diff_high_mean")
    }
    mesh = ax.pcolormesh(
        _edges(b), _edges(s), piv["rmse"], norm=norm, cmap="viridis_r", shading="flat", rasterized=True
    )
    handles = []
    if len(b) > 1 and len(s) > 1:
        for col, ls, lab in (
            ("diff_high_mean", "-", "3–8 Hz difference = 0"),
            ("diff_low_mean", "--", "1.2–2.6 Hz difference = 0"),
        ):
            z = piv[col]
            if np.nanmin(z) < 0 < np.nanmax(z):
                ax.contour(b, s, z, levels=[0.0], colors="white", linestyles=ls, linewidths=1.1)
                handles.append(Line2D([], [], color="0.35", ls=ls, lw=1.1, label=lab))
    ax.set_xscale("log")
    ax.set_yscale("log")
    _log_ticks(ax.xaxis, b)
    _log_ticks(ax.yaxis, s)
    ax.set_xlabel(r"$\beta$ (ankle / hip torque cost, eq. 7)")
    ax.set_ylabel(r"$\sigma_r = \sigma_1/\sigma_2$ (ankle / hip noise)")
    alpha = float(g["alpha"].iloc[0]) if len(g) else float("nan")
    ax.set_title(f"{title}: rmse of IP/CoM vs. human (α = {alpha:.0e})")
    handles += _optimum_markers(ax, o, paper_best_fit)
    ax.set_xlim(_edges(b)[0], _edges(b)[-1])
    ax.set_ylim(_edges(s)[0], _edges(s)[-1])
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.16),
        frameon=False,
        ncol=1,
        handletextpad=0.4,
        borderaxespad=0.0,
    )
    return mesh


def _optimum_markers(ax, o: Mapping, paper_best_fit) -> list:
    """Mark the optima of ``o`` and the paper's best fit; returns their legend handles."""
    pts = {key: (o[key]["beta"], o[key]["sigma_r"]) for key in MARKERS if key in o and key != "paper_best_fit"}
    pts["paper_best_fit"] = tuple(paper_best_fit)
    handles = []
    for key, (xb, ys) in pts.items():
        mk, c, lab = MARKERS[key]
        edge = _EDGE.get(key, "white")
        size = 11 if mk == "*" else 7
        ax.plot([xb], [ys], ls="none", marker=mk, ms=size, mfc=c, mec=edge, mew=1.2 if c == "none" else 0.7, zorder=5)
        val = o.get(key, {}).get("rmse")
        txt = f" (rmse {val:.3f})" if val is not None else ""
        handles.append(
            Line2D(
                [],
                [],
                ls="none",
                marker=mk,
                ms=size * 0.8,
                mfc=c,
                mec=edge if c == "none" else "0.2",
                mew=1.0,
                label=f"{lab}: {_pair(xb, ys)}{txt}",
            )
        )
    return handles


def _colorbar(fig, axs, mesh, norm) -> None:
    cb = fig.colorbar(mesh, ax=axs, shrink=0.9, pad=0.01)
    cb.set_label("rmse, bands ≥ 1.1 Hz (IP/CoM)")
    ticks = [t for t in _CB_TICKS if norm.vmin <= t <= norm.vmax]
    if len(ticks) >= 2:
        fixed_ticks(cb.ax.yaxis, ticks, format_number)


def _curve_panel(ax, o: Mapping, human, comp: Mapping, body: str, letter: str) -> None:
    """IP/CoM curves of the optima of ``o`` (band-weighted closed form) and the human curve."""
    cv = o.get("curves", {})
    f = np.asarray(cv.get("f_center_hz", []), dtype=float)
    h = np.asarray(human if human is not None else cv.get("human", []), dtype=float)
    lo, hi = comp["low_window"], comp["high_window"]
    ax.axvspan(*lo, color="0.9", lw=0, zorder=0)
    ax.axvspan(*hi, color="0.96", lw=0, zorder=0)
    ax.axhline(1.0, color="0.4", ls="--", lw=0.8, zorder=1)
    if h.size == f.size and f.size:
        ax.plot(f, h, color="black", marker="o", ms=2.2, lw=1.2, label="human (median)", zorder=4)
    for key in ("paper_procedure", "paper_procedure_iterated", "rmse", "paper_best_fit"):
        if key in cv and key in o:
            _mk, c, lab = MARKERS[key]
            b, s = (format_number(o[key][p], ".3g") for p in ("beta", "sigma_r"))
            ax.plot(
                f,
                cv[key],
                color=c if c != "none" else _EDGE[key],
                ls="-",
                lw=1.1,
                zorder=3,
                label=f"{lab.split(' (')[0]}: β {b}, σr {s}",
            )
    ax.set_xlabel(FREQ_LABEL)
    ax.set_ylabel(IP_LABEL)
    ax.set_title(f"{letter}  {body}: band-weighted closed form (App. 4) vs. human")
    light_grid(ax)
    if f.size:
        ax.set_xlim(0, f.max() + 0.3)
        top = np.nanmax(
            np.concatenate(
                [h[f >= 0.9]] + [np.asarray(cv[k], float)[f >= 0.9] for k in cv if k not in ("f_center_hz", "human")]
            )
        )
        ax.set_ylim(0, min(top * 1.1, 3.0))
    ax.legend(loc="upper right", frameon=False)


# ============================================================================ tornado
def tornado(sens_df, *, show_refit: bool = True) -> Figure:
    """Tornado chart of the sensitivity of the crossing frequency and the asymptote.

    Parameters
    ----------
    sens_df : pandas.DataFrame
        :func:`dipbalance.fit.sensitivity.sensitivity` output (one or several body models).
    show_refit : bool
        If the table has refit columns, add a panel with the refitted optima
        (``refined_*`` if present, else the grid ``refit_*``) in the
        (beta, sigma_r) plane.

    Returns
    -------
    matplotlib.figure.Figure
        One row per body model: horizontal bars of ``d_crossing`` (Hz) and
        ``d_asymptote`` (IP/CoM) for the +rel and -rel perturbation of each
        parameter, sorted by the largest ``|d_crossing|``.
    """
    bodies = list(dict.fromkeys(sens_df["body_model"].astype(str)))
    pre = "refined" if "refined_rmse_beta" in sens_df else "refit"
    refit = show_refit and f"{pre}_rmse_beta" in sens_df
    ncol = 3 if refit else 2
    nmax = max(sens_df[sens_df["body_model"].astype(str) == b]["parameter"].nunique() for b in bodies) if bodies else 1
    with rc_context(_RC):
        fig = new_figure(3.4 * ncol + 0.4, (0.22 * nmax + 1.3) * max(1, len(bodies)) + 0.2, _DPI)
        axs = np.atleast_2d(
            fig.subplots(max(1, len(bodies)), ncol, squeeze=False, gridspec_kw={"width_ratios": [1, 1, 1.1][:ncol]})
        )
        for r, body in enumerate(bodies):
            d = sens_df[sens_df["body_model"].astype(str) == body]
            params = list(dict.fromkeys(d["parameter"].astype(str)))
            mag = {p: float(np.nanmax(np.abs(d.loc[d["parameter"] == p, "d_crossing"]))) for p in params}
            params.sort(key=lambda p: mag[p])  # largest on top
            for c, col in enumerate(("d_crossing", "d_asymptote")):
                _bar_panel(axs[r, c], d, params, col, f"{_LETTERS[r * ncol + c]}  {body}")
            if refit:
                _refit_panel(axs[r, 2], d, pre, body, _LETTERS[r * ncol + 2])
        h, lab = axs[0, 0].get_legend_handles_labels()
        fig.legend(h, [f"parameter {x}" for x in lab], loc="upper right", ncol=2, frameon=False)
        first = sens_df.iloc[0]
        fig.suptitle(
            f"Sensitivity at α = {float(first['alpha']):.0e}, β = {float(first['beta']):g},"
            f" σr = {float(first['sigma_r']):g} (band-weighted closed form, App. 4)",
            fontsize=8.5,
            x=0.01,
            ha="left",
        )
    return fig


#: How a body parameter is written on an axis: the symbols of Table 1 and of the mass matrix's constants.
PARAMETER_LABELS = {
    **{f"{k}{i}": f"${k}_{i}$" for k in ("m", "l", "c", "j") for i in (1, 2)},
    **{f"theta{i}": f"$θ_{i}$" for i in (1, 2, 3)},
}


def parameter_label(name: str) -> str:
    """``l1`` -> ``$l_1$``, ``theta1`` -> ``$θ_1$``: a body parameter as the paper writes it (else as named)."""
    return PARAMETER_LABELS.get(name, name)


def _bar_panel(ax, d, params: list, col: str, title: str) -> None:
    """Bars of ``col`` (``d_crossing`` or ``d_asymptote``) for the +rel and -rel change of each parameter."""
    y = np.arange(len(params))
    rel = float(d["rel"].iloc[0])
    for sign, off, color in ((+1, 0.2, "tab:red"), (-1, -0.2, "tab:blue")):
        v = [
            float(d.loc[(d["parameter"] == p) & (d["sign"] == sign), col].iloc[0])
            if ((d["parameter"] == p) & (d["sign"] == sign)).any()
            else np.nan
            for p in params
        ]
        ax.barh(y + off, v, height=0.38, color=color, label=f"{'+' if sign > 0 else '−'}{rel:.0%}")
    ax.axvline(0, color="0.3", lw=0.7)
    ax.set_yticks(y, [parameter_label(p) for p in params])
    ax.set_ylim(-0.7, len(params) - 0.3)
    lim = float(np.nanmax(np.abs(d[col]))) if np.any(np.isfinite(d[col])) else 0.0
    lim = lim * 1.15 if lim > 0 else 1e-3
    ax.set_xlim(-lim, lim)
    crossing = col == "d_crossing"
    what, unit = ("crossing frequency", "Hz") if crossing else ("3–8 Hz asymptote", "IP/CoM")
    base = float(d.iloc[0]["base_crossing_interp_hz" if crossing else "base_asymptote"])
    ax.set_xlabel(f"Δ {what} ({unit})")
    ax.set_title(f"{title}: {what} (base {base:.3g}" + (" Hz)" if crossing else ")"))
    for i, p in enumerate(params):
        if np.all(d.loc[d["parameter"] == p, col].to_numpy(float) == 0.0):
            ax.text(0.02 * lim, i, "no effect", va="center", ha="left", fontsize=6, color="0.4")
    light_grid(ax, axis="x")


def _refit_panel(ax, d, pre: str, body: str, letter: str) -> None:
    """Refitted optima of every perturbation in the (beta, sigma_r) plane."""
    for kind, mk, color, lab in (("paper", "*", "tab:red", "paper procedure"), ("rmse", "D", "tab:blue", "min rmse")):
        bcol, scol = f"{pre}_{kind}_beta", f"{pre}_{kind}_sigma_r"
        if bcol not in d:
            continue
        ax.plot(
            d[bcol],
            d[scol],
            ls="none",
            marker=mk,
            ms=5 if mk == "*" else 3.5,
            mfc="none",
            mec=color,
            mew=0.8,
            label=f"{lab}, perturbed body",
        )
        ax.plot(
            [d[f"base_{bcol}"].iloc[0]],
            [d[f"base_{scol}"].iloc[0]],
            ls="none",
            marker=mk,
            ms=10 if mk == "*" else 6,
            mfc=color,
            mec="black",
            mew=0.6,
            label=f"{lab}: {_pair(d[f'base_{bcol}'].iloc[0], d[f'base_{scol}'].iloc[0])}",
        )
        _label_outermost(ax, d, bcol, scol, color)
    ax.plot(
        [float(d["beta"].iloc[0])],
        [float(d["sigma_r"].iloc[0])],
        ls="none",
        marker="X",
        ms=8,
        mfc="black",
        mec="white",
        label=f"evaluated set: {_pair(d['beta'].iloc[0], d['sigma_r'].iloc[0])}",
    )
    ax.margins(0.12)  # room inside the axes for the labels of the outermost optima
    ax.set_xlabel(r"$\beta$")
    ax.set_ylabel(r"$\sigma_r$")
    src = "off grid" if pre == "refined" else "coarse grid"
    ax.set_title(f"{letter}  {body}: refitted optima ({src})")
    light_grid(ax, below=False, which="both")
    ax.legend(loc="best", frameon=False, fontsize=6)


def _label_outermost(ax, d, bcol: str, scol: str, color) -> None:
    """Name the two perturbations that move the optimum most (in log space), each label set off outwards from
    the base optimum with a leader line, so that no label covers a marker."""
    base_b, base_s = float(d[f"base_{bcol}"].iloc[0]), float(d[f"base_{scol}"].iloc[0])
    dist = np.hypot(np.log(d[bcol] / base_b), np.log(d[scol] / base_s))
    for i in np.argsort(-dist.to_numpy())[:2]:
        row = d.iloc[int(i)]
        sx = 1 if row[bcol] >= base_b else -1
        sy = 1 if row[scol] >= base_s else -1
        ax.annotate(
            f"{parameter_label(row['parameter'])} {'+' if row['sign'] > 0 else '−'}",
            (row[bcol], row[scol]),
            fontsize=6,
            color=color,
            xytext=(14 * sx, 10 * sy),
            textcoords="offset points",
            ha="left" if sx > 0 else "right",
            va="center",
            arrowprops={"arrowstyle": "-", "color": color, "lw": 0.5, "shrinkA": 0, "shrinkB": 3},
        )
