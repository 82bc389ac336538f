"""Two sections of the reproduction report beyond the paper: the systematic fit of (beta, sigma_r) and the
body-parameter sensitivity (rule ``fit_grid``'s ``optimum.json`` and rule ``sensitivity``'s table in,
:class:`~dipbalance.report.markdown.Section` out; no files)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..claims.claims import Context
from ..formatting import EXPONENT, TYPESET, format_window
from .markdown import Section
from .templates import fill

__all__ = ["FIT_TITLE", "SENSITIVITY_TITLE", "fit_section", "sensitivity_section"]

FIT_TITLE = "Beyond the paper: a systematic fit"
SENSITIVITY_TITLE = "Body-parameter sensitivity"
#: A refitted optimum "reaches" the paper's set within these distances (beta, sigma_r).
_REACH = (0.025, 0.05)


def _criteria(fit: Mapping, ctx: Context) -> dict[str, str]:
    lo, hi = (format_window(w) for w in (ctx.low_window, ctx.high_window))
    return {
        "paper_procedure": f"paper's procedure (σr on {hi} at β = {fit['beta_ref']:g}, then β on {lo})",
        "rmse": "overall RMSE",
        "paper_best_fit": "the paper's best-fit set",
    }


def _fit_lines(fits: Mapping[str, Mapping], confirm: Mapping[str, Mapping], ctx: Context) -> list[str]:
    """One table line per body model and criterion: the closed-form optimum and its simulation."""

    def pm(r, k):
        return " ± ".join(TYPESET(r[f"{k}_{s}"], ".3f") for s in ("mean", "ci95"))

    out = []
    for m, fit in fits.items():
        for crit, label in _criteria(fit, ctx).items():
            o = fit.get(crit)
            if not o:
                continue
            r = confirm.get(m, {}).get(crit)
            sim = ["–"] * 3
            if r is not None:
                sim = [pm(r, "diff_low"), pm(r, "diff_high"), TYPESET(r["crossing_hz"], ".1f")]
            cf = [TYPESET(o.get(k), ".3f") for k in ("diff_low_mean", "diff_high_mean", "rmse")]
            out.append(f"| {m} | {label} | {o['beta']:g} | {o['sigma_r']:g} | " + " | ".join(cf + sim) + " |")
    return out


def fit_section(fits: Mapping[str, Mapping], confirm: Mapping[str, Mapping], ctx: Context) -> Section:
    """The systematic fit: per body model, both optima from the band-weighted closed form, the closed-form
    metrics of the paper's set, and the simulations that confirm each optimum.

    ``fits[model]`` is the optimum JSON of the fit rule (its ``alpha``, ``beta_ref`` and ``rmse_f_min`` are
    the fit's settings); ``confirm[model]`` maps ``"paper_procedure"`` / ``"rmse"`` / ``"paper_best_fit"`` to a
    comparison row (dict) of the simulated set, or None; ``ctx`` gives the windows and the best-fit set.
    """
    first = next(iter(fits.values()))
    lo, hi = (format_window(w, unit="") for w in (ctx.low_window, ctx.high_window))
    out = [
        fill("reproduction", "fit_intro", alpha=EXPONENT(first["alpha"])),
        "",
        f"| body model | criterion | β | σr | diff {lo} (closed form) | diff {hi} (closed form) | RMSE ≥ "
        f"{first['rmse_f_min']:g} Hz | simulated diff {lo} | simulated diff {hi} | simulated crossing (Hz) |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *_fit_lines(fits, confirm, ctx),
        "",
    ]
    bf = ctx.best_fit
    for m, fit in fits.items():
        pp, rm = fit.get("paper_procedure"), fit.get("rmse")
        if pp and rm:
            same = np.isclose(pp["beta"], bf["beta"]) and np.isclose(pp["sigma_r"], bf["sigma_r"])
            out.append(
                f"- {m}: the paper's procedure picks β {pp['beta']:g}, σr {pp['sigma_r']:g}"
                f" ({'the same as' if same else 'not'} the paper's β {bf['beta']:g}, σr "
                f"{bf['sigma_r']:g}); overall RMSE picks β {rm['beta']:g}, σr {rm['sigma_r']:g}."
            )
    return Section(FIT_TITLE, "\n".join(out))


def _shifts(df, col: str, rel: float) -> str:
    """The three largest ``col`` shifts of the sensitivity table, with their parameter and sign."""
    top = df.reindex(df[col].abs().sort_values(ascending=False).index).head(3)
    return ", ".join(
        f"{r.parameter} {'+' if r.sign > 0 else '−'}{100 * rel:g} %: {getattr(r, col):+.3f}" for r in top.itertuples()
    )


def _refit_lines(df, rel: float, best_fit: Mapping) -> list[str]:
    """The range of the refitted optima under every body change, and whether one reaches the paper's set."""
    out = []
    for crit, label in (("rmse", "overall-RMSE"), ("paper", "paper-procedure")):
        kind = "refined" if f"refined_{crit}_beta" in df else "refit"
        bcol, scol = f"{kind}_{crit}_beta", f"{kind}_{crit}_sigma_r"
        if bcol in df:
            hit = bool(
                ((df[bcol] - best_fit["beta"]).abs() < _REACH[0]).any()
                and ((df[scol] - best_fit["sigma_r"]).abs() < _REACH[1]).any()
            )
            out.append(
                f"  - refitted {label} optimum under every ±{100 * rel:g} % change: β "
                f"{df[bcol].min():.3f}–{df[bcol].max():.3f}, σr {df[scol].min():.3f}–"
                f"{df[scol].max():.3f}; the paper's (β {best_fit['beta']:g}, σr "
                f"{best_fit['sigma_r']:g}) is {'within reach' if hit else 'never reached'}."
            )
    return out


def sensitivity_section(sens: Mapping[str, object], best_fit: Mapping) -> Section:
    """The body-parameter sensitivity (per body model): the largest changes of crossing and asymptote, and the
    spread of the refitted optima. ``sens[model]`` is a DataFrame."""
    lines = []
    for m, df in sens.items():
        if df is None or len(df) == 0:
            continue
        rel = float(df["rel"].iloc[0])
        lines.append(
            f"- **{m}** (α {best_fit['alpha']:g}, β {best_fit['beta']:g}, σr {best_fit['sigma_r']:g}; "
            f"closed form): largest crossing shifts (Hz, interpolated) {_shifts(df, 'd_crossing', rel)}; largest "
            f"asymptote shifts {_shifts(df, 'd_asymptote', rel)}."
        )
        lines += _refit_lines(df, rel, best_fit)
    return Section(SENSITIVITY_TITLE, "\n".join(lines))
