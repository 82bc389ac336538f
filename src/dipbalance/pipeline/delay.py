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

from collections.abc import Mapping, Sequence

import numpy as np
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

__all__ = [
    "DELAY_COLUMNS",
    "CLOSED_FORM_COLUMNS",
    "run_delay_closed_form",
    "run_delay_effect",
    "render_delay_figure",
    "write_delay_report",
    "delay_report",
]


def run_delay_closed_form(
    settings: DelaySettings, model: ModelSettings, comparison: Mapping, human_path, out: Mapping
) -> pd.DataFrame:
    """Workflow stage (rule ``delay_closed_form``): :func:`~dipbalance.fit.delay.delay_closed_form` of the
    study, the human curve read at the analysis band centres -> ``out["cells"]``
    (:data:`~dipbalance.fit.delay.CLOSED_FORM_COLUMNS`), ``out["curves"]`` (the closed-form curves) and
    ``out["margins"]`` (the delay margins per beta).
    """
    human = read_human_curve(human_path, model.bands.centers())
    table, curves, margins = delay_closed_form(settings, model, comparison, human)
    write_table(table, out["cells"])
    write_table(curves, out["curves"])
    write_table(margins, out["margins"])
    return table


def run_delay_effect(inputs: Mapping, summaries: Mapping, check: SimulatedCheck, out: Mapping) -> pd.DataFrame:
    """Workflow stage (rule ``delay_effect``): the closed-form cells and curves of
    :func:`run_delay_closed_form` (``inputs["cells"]``, ``inputs["curves"]``) with the simulated cells' metrics
    (:func:`~dipbalance.fit.delay.delay_effect`) -> ``out["csv"]``/``out["parquet"]``
    (:data:`~dipbalance.fit.delay.DELAY_COLUMNS`), and every curve (closed form, simulated means with CI,
    the human curve ``inputs["human"]``; ``kind`` says which) -> ``out["curves"]``.

    ``summaries`` maps the id of every simulated cell to its ``summary.parquet``; ``check``: the band centres,
    comparison windows and ``fit.rmse_f_min`` (the simulated mean's largest z is taken over bands from there up).
    """
    human = read_human_curve(inputs["human"], check.centers)
    tables = {pset: read_table(path) for pset, path in summaries.items()}
    table, curves = delay_effect(read_table(inputs["cells"]), read_table(inputs["curves"]), tables, check, human)
    write_table(table, out["csv"])
    write_table(table, out["parquet"])
    write_table(curves, out["curves"])
    return table


def render_delay_figure(table_path, curves_path, outputs: Sequence, figures: Mapping | None = None):
    """Rule ``fig_delay``: :func:`~dipbalance.plots.delay.plot_delay_effect` of the study's table and curves."""
    fig = plot_delay_effect(read_table(table_path), read_table(curves_path), figures)
    save_figure(fig, outputs)
    return fig


# ============================================================================ report section
def _num(v, fmt: str = ".3f") -> str:
    return "n/a" if v is None or not np.isfinite(float(v)) else format(float(v), fmt)


def _signed(v, fmt: str = "+.3f") -> str:
    return _num(v, fmt)


_TABLE_HEAD = (
    "| body model | delay (ms) | sensory noise | stable | crossing (Hz) | asymptote 3–8 Hz | "
    "diff 1.2–2.6 Hz | diff 3–8 Hz | refit β | refit σr | simulated crossing (Hz) | "
    "simulated asymptote | max abs(z) |\n"
    "| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
)


def _table_line(r) -> str:
    sens = "none" if r["sensory_kind"] == "none" else f"{r['sensory_kind']} [{r['sensory_sd']}]"
    return (
        f"| {r['body_model']} | {1e3 * r['delay_s']:g} | {sens} | {'yes' if r['stable'] else '**no**'} | "
        f"{_num(r['crossing_interp_hz'], '.2f')} | {_num(r['asymptote'])} | {_signed(r['diff_low'])} | "
        f"{_signed(r['diff_high'])} | {_num(r['beta_fit'], '.3g')} | {_num(r['sigma_r_fit'], '.3g')} | "
        f"{_num(r['sim_crossing_interp_hz'], '.2f')} | {_num(r['sim_asymptote'])} | "
        f"{_num(r['sim_max_abs_z'], '.1f')} |"
    )


def _seq(values, fmt: str) -> str:
    return ", ".join(_num(v, fmt) for v in values)


def _delay_sentence(t: pd.DataFrame, body: str) -> str:
    """Crossing, asymptote, low-window difference and refit at every stable delay (no sensory noise)."""
    d = t[(t["body_model"] == body) & (t["sensory_level"] == 0)].sort_values("delay_s")
    ok, bad = d[d["stable"]], d[~d["stable"]]
    if len(ok) < 2:
        return f"- **{body}**: fewer than two configured delays leave the loop stable."
    ref, top = ok.iloc[0], ok.iloc[-1]
    shift = _signed(top["crossing_interp_hz"] - ref["crossing_interp_hz"], "+.2f")
    unstable = f"; {_seq(1e3 * bad['delay_s'], 'g')} ms destabilise it: failed, not simulated" if len(bad) else ""
    return (
        f"- **{body}** (at {_seq(1e3 * ok['delay_s'], 'g')} ms{unstable}): crossing frequency "
        f"{_seq(ok['crossing_interp_hz'], '.2f')} Hz ({shift} Hz "
        f"from {1e3 * ref['delay_s']:g} to {1e3 * top['delay_s']:g} ms); 3–8 Hz asymptote "
        f"{_seq(ok['asymptote'], '.3f')}; 1.2–2.6 Hz difference {_seq(ok['diff_low'], '+.3f')}; "
        f"refit β {_seq(ok['beta_fit'], '.3g')} and σr {_seq(ok['sigma_r_fit'], '.3g')}."
    )


def _sensory_sentence(t: pd.DataFrame, body: str) -> list[str]:
    d0 = t["delay_s"].iloc[0]
    d = t[(t["body_model"] == body) & (t["delay_s"] == d0)].sort_values("sensory_level")
    ref, out = d.iloc[0], []
    for _, r in d.iloc[1:].iterrows():
        out.append(
            f"- **{body}**, {r['sensory_kind']} sensory noise [{r['sensory_sd']}] at {1e3 * d0:g} ms: "
            f"crossing {_signed(r['crossing_interp_hz'] - ref['crossing_interp_hz'], '+.2f')} Hz, asymptote "
            f"{_signed(r['asymptote'] - ref['asymptote'])} (to {_num(r['asymptote'])}), refit β "
            f"{_num(r['beta_fit'], '.3g')} and σr {_num(r['sigma_r_fit'], '.3g')} (without it "
            f"{_num(ref['beta_fit'], '.3g')} and {_num(ref['sigma_r_fit'], '.3g')})."
        )
    return out


def _margin_lines(t: pd.DataFrame, margins: pd.DataFrame) -> list[str]:
    out = []
    for body, m in margins.groupby("body_model", sort=False):
        s = m[m["study_set"]].iloc[0]
        best = m.loc[m["delay_margin_s"].idxmax()]
        disc = (
            f"; the simulated loop (semi-implicit Euler at {1e3 * s['discrete_dt_s']:g}-ms steps, whole-sample delay) "
            f"reaches the unit circle at {s['discrete_margin_samples']:.2f} samples: "
            f"{int(s['discrete_stable_samples'])} samples stable, {int(s['discrete_stable_samples']) + 1} not"
            if "discrete_margin_samples" in s and np.isfinite(s["discrete_margin_samples"])
            else ""
        )
        out.append(
            f"- **{body}**: {1e3 * s['delay_margin_s']:.1f} ms at β = {s['beta']:g} (the first "
            f"characteristic root reaches the imaginary axis at {s['margin_hz']:.2f} Hz{disc}); over the refit "
            f"grid β = {m['beta'].min():g} … {m['beta'].max():g} it ranges from "
            f"{1e3 * m['delay_margin_s'].min():.1f} to {1e3 * best['delay_margin_s']:.1f} ms "
            f"(largest at β = {best['beta']:.3g})."
        )
    return out


def _discrete_check(sim: pd.DataFrame) -> str:
    """The same check against the z-domain closed form of the simulated loop (cells without sensory noise)."""
    z = sim["sim_max_abs_z_discrete"] if "sim_max_abs_z_discrete" in sim else pd.Series(dtype=float)
    ok = sim[np.isfinite(z.to_numpy(float))] if len(z) else sim.iloc[:0]
    if ok.empty:
        return ""
    w = ok.loc[ok["sim_max_abs_z_discrete"].idxmax()]
    return (
        " Against the closed form of the loop the simulation runs (the z-domain response of the semi-implicit "
        "Euler step with the delay in whole samples; cells without sensory noise): largest "
        f"{w['sim_max_abs_z_discrete']:.1f} SE ({w['body_model']}, {1e3 * w['delay_s']:g} ms; the continuous closed "
        f"form: {w['sim_max_abs_z']:.1f} SE there), median {ok['sim_max_abs_z_discrete'].median():.1f} SE. Near the "
        "margin the delayed loop has a lightly damped mode at about 2.2 Hz whose band has the smallest Monte Carlo "
        "SE; there the discretised loop's IP differs from the continuous one by a few SE: most of the per-band "
        "mismatch the continuous closed form shows at 60–75 ms. What remains near the margin, a 3–8 Hz asymptote "
        "about 0.01 high, is the per-trial estimator's own bias (the mean of per-trial ratios): the IP of the "
        "trial-averaged band covariances follows the z-domain closed form (tests/test_discrete_margin.py)."
    )


def delay_report(table: pd.DataFrame, margins: pd.DataFrame) -> str:
    """The markdown section on the delay and sensory-noise study (numbers from the table)."""
    r0 = table.iloc[0]
    bodies = list(dict.fromkeys(table["body_model"]))
    sim = table[table["sim_status"] == "ok"]
    lines = [
        "## Beyond the paper: neural transmission delay and sensory noise",
        "",
        "The paper's Limitations name the neural transmission delay of feedback control and sensory noise as "
        "features its model leaves out. Here the controller is u = −K (x(t − τd) + n(t − τd)) with the motor "
        f"noise of eq. (3) unchanged, at α = {r0['alpha']:g}, β = {r0['beta']:g}, σr = {r0['sigma_r']:g} "
        "(the paper's best fit). The closed form is the band-weighted IP of Appendix 4 with the exact delay "
        "e^(−jωτd) on the feedback path and the sensory noise entering through it; crossings are interpolated "
        "between bands, differences are simulation − human, and the refit is the closed-form grid fit "
        "(least RMSE from 1.1 Hz) of β and σr with the delay in the loop.",
        "",
        "**The largest delay the LQR gain still stabilises** (smallest delay with a characteristic root on "
        "the imaginary axis; confirmed by the generalised Nyquist test):",
        "",
        *_margin_lines(table, margins),
        "",
        "**Delay** (no sensory noise):",
        "",
        *[_delay_sentence(table, b) for b in bodies],
        "",
        "**Sensory noise** (per-sample SD of q1, q2 in rad and dq1, dq2 in rad/s; for a random walk, of "
        "each step of the angles):",
        "",
        *[ln for b in bodies for ln in _sensory_sentence(table, b)],
        "",
    ]
    if not sim.empty:
        worst = sim.loc[sim["sim_max_abs_z"].idxmax()]
        lines += [
            f"**Monte Carlo check**: {len(sim)} simulated cells ({int(sim['sim_n_trials'].min())} trials "
            f"each, motor noise paired with the paper's set trial by trial). Largest deviation of the "
            f"simulated mean from the closed form at any band from 1.1 Hz: {worst['sim_max_abs_z']:.1f} SE "
            f"({worst['body_model']}, {1e3 * worst['delay_s']:g} ms, "
            f"{1e3 * (worst['delay_margin_s'] - worst['delay_s']):.1f} ms below its delay margin); median "
            f"over cells {sim['sim_max_abs_z'].median():.1f} SE.{_discrete_check(sim)}",
            "",
        ]
    first = table["delay_s"].iloc[0]
    shown = table[(table["sensory_level"] == 0) | (table["delay_s"] == first)]
    lines += [
        _TABLE_HEAD,
        *[_table_line(r) for _, r in shown.iterrows()],
        "",
        "Every delay × sensory level, with the paper-procedure refit and the simulated differences: "
        "`results/tables/delay_effect.csv`; delay margins per β: `results/tables/delay_margin.csv`; "
        "figure: `results/figures/delay_effect.*`.",
        "",
    ]
    return "\n".join(lines)


def write_delay_report(table_path, margins_path, out) -> str:
    """Rule ``delay_report``: :func:`delay_report` of the study's tables -> markdown."""
    text = delay_report(read_table(table_path), read_table(margins_path))
    with atomic_path(out) as tmp:
        tmp.write_text(text)
    return text
