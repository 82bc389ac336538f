"""Shared presentation helpers of the figures and the one figure writer, :func:`save_figure`.

Figures are plain :class:`matplotlib.figure.Figure` objects (no pyplot, so no
global figure registry and no dependence on the interactive backend); they are
rendered with the Agg canvas (PNG) or matplotlib's vector backends (PDF, SVG)
chosen from the file suffix.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator

from ..core.errors import writing_artifact

__all__ = [
    "DEFAULT_STYLE",
    "FREQ_LABEL",
    "IP_LABEL",
    "style",
    "rc_params",
    "new_figure",
    "light_grid",
    "fixed_ticks",
    "figure_texts",
    "save_figure",
]

#: Presentation defaults of the paper figures; override any key with ``figures: {style: {...}}``.
DEFAULT_STYLE = {
    "dpi": 200,  # raster resolution of PNG output
    "panel_size": [4.2, 3.3],  # inches (width, height) of one panel
    "font_size": 8.5,
    "cmap": "viridis",  # colour map of swept parameter values
    "cmap_range": [0.0, 0.85],  # part of the map used (the bright end is hard to see on white)
    "body_colors": ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"],
    "human_color": "black",
    "sim_linewidth": 1.4,
    "closed_form_linewidth": 0.8,
    "closed_form_alpha": 0.9,
    "marker_size": 2.5,
    "capsize": 1.5,
    "errorbar_linewidth": 0.7,
    "dodge_decades": 0.012,  # side-by-side offset of alpha lines in Fig. 5d/e (log10 units)
    "ci_alpha": 0.2,  # opacity of shaded CIs
    "window_color": "0.88",  # shading of the low window
    "failed_color": "tab:red",
}

FREQ_LABEL = "frequency (Hz)"
IP_LABEL = "IP height / CoM height"

# Written without a creation date, so that reruns give identical files.
_NO_DATE = {"pdf": {"CreationDate": None, "ModDate": None}, "svg": {"Date": None}}
# Stable SVG element ids (matplotlib draws a random salt otherwise).
_SAVE_RC = {"svg.hashsalt": "dipbalance"}


def style(figures: Mapping | None) -> dict:
    """:data:`DEFAULT_STYLE` updated with the config's ``figures["style"]`` (if any)."""
    st = dict(DEFAULT_STYLE)
    st.update((figures or {}).get("style", {}) or {})
    return st


def rc_params(font_size: float, title_size: float | None = None, legend_size: float | None = None) -> dict:
    """matplotlib rc settings of a figure: font sizes and left-aligned titles.

    Parameters
    ----------
    font_size : float
        Base size (text and axis labels); tick labels are 0.5 pt smaller.
    title_size, legend_size : float, optional
        Axes titles (default ``font_size + 1``) and legends (default ``font_size - 1.5``).

    Returns
    -------
    dict
        For :func:`matplotlib.rc_context` around the drawing calls.
    """
    return {
        "font.size": font_size,
        "axes.titlesize": font_size + 1 if title_size is None else title_size,
        "axes.labelsize": font_size,
        "legend.fontsize": font_size - 1.5 if legend_size is None else legend_size,
        "xtick.labelsize": font_size - 0.5,
        "ytick.labelsize": font_size - 0.5,
        "axes.titlelocation": "left",
    }


def new_figure(width: float, height: float, dpi: float) -> Figure:
    """An empty figure of ``width`` x ``height`` inches with the constrained layout."""
    return Figure(figsize=(width, height), dpi=dpi, layout="constrained")


def light_grid(ax, below: bool = True, **kwargs) -> None:
    """Thin light-grey grid lines (``kwargs`` go to :meth:`~matplotlib.axes.Axes.grid`), under the data if ``below``."""
    ax.grid(True, lw=0.3, color="0.9", **kwargs)
    if below:
        ax.set_axisbelow(True)


def fixed_ticks(axis, values, label: Callable[[float], str], minor: bool = False) -> None:
    """Major ticks of ``axis`` exactly at ``values``, labelled ``label(value)``.

    Minor ticks are removed, or with ``minor=True`` kept without labels.
    """
    axis.set_major_locator(FixedLocator(values))
    axis.set_major_formatter(FuncFormatter(lambda x, _pos: label(x)))
    if not minor:
        axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def interval_errorbar(ax, f, mean, low, high, color, st: Mapping, **kwargs) -> None:
    """Markers at ``mean`` with asymmetric error bars to ``low`` and ``high`` (a CI), in the style ``st``.

    An interval that does not contain its estimate (a percentile bootstrap interval over a few subjects can miss
    it) is drawn from its ends, its marker on its own."""
    m, lo, hi = (np.asarray(v, dtype=float) for v in (mean, low, high))
    bars = dict(ls="none", capsize=st["capsize"], elinewidth=st["errorbar_linewidth"])
    if np.all((lo <= m) & (m <= hi) | ~np.isfinite(m - lo + hi)):
        ax.errorbar(f, m, yerr=[m - lo, hi - m], color=color, ms=st["marker_size"], **bars, **kwargs)
        return
    z = {"zorder": kwargs["zorder"]} if "zorder" in kwargs else {}
    ax.errorbar(f, (lo + hi) / 2, yerr=(hi - lo) / 2, color=color, **bars, **z)
    ax.plot(f, m, color=color, ls="none", ms=st["marker_size"], **kwargs)


def figure_texts(fig: Figure) -> list[str]:
    """All text strings of a figure (figure texts, titles, axes texts, legends): for tests and checks."""
    out = [t.get_text() for t in fig.texts]
    for leg in fig.legends:
        out += [t.get_text() for t in leg.get_texts()]
    for ax in fig.axes:
        out += [t.get_text() for t in ax.texts]
        out.append(ax.get_title())
        leg = ax.get_legend()
        if leg is not None:
            out += [t.get_text() for t in leg.get_texts()]
    return out


def _format_of(path: Path) -> str:
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FigureCanvasBase.get_supported_filetypes():
        raise ValueError(
            f"{path}: cannot take a figure format from the suffix {path.suffix!r}; supported: "
            f"{', '.join(sorted(FigureCanvasBase.get_supported_filetypes()))}"
        )
    return fmt


def save_figure(fig: Figure, paths: Iterable) -> None:
    """Write ``fig`` to every path, in the format of its suffix (png, pdf, svg ...), atomically.

    Each file is drawn into a temporary file ``.<stem>.tmp.<token><suffix>`` in
    the target directory and renamed onto the target with :func:`os.replace`;
    if drawing fails, the temporary file is removed and an existing target is
    left as it was (a full file system: one-line ``ArtifactError`` naming the
    file, :func:`~dipbalance.core.errors.writing_artifact`). All suffixes are checked before anything is written. PDF
    and SVG carry no creation date and SVG ids are stable, so reruns give
    identical files.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; one without a canvas gets the Agg canvas.
    paths : iterable of path
        Output files.

    Raises
    ------
    ValueError
        A suffix that is not a matplotlib output format.
    ~dipbalance.core.errors.ArtifactError
        The file system of a path is full.
    """
    targets = [(Path(p), _format_of(Path(p))) for p in paths]
    if type(fig.canvas) is FigureCanvasBase:  # a bare Figure: render with Agg, whatever pyplot's backend
        FigureCanvasAgg(fig)
    for path, fmt in targets:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.tmp.{os.getpid()}-{secrets.token_hex(4)}{path.suffix}")
        try:
            with writing_artifact(path), rc_context(_SAVE_RC):
                fig.savefig(tmp, format=fmt, metadata=_NO_DATE.get(fmt))
                os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
