"""Section "Beyond the paper: neural transmission delay and sensory noise" (``results/report/delay.md``): the
delay study's table (``delay_effect.parquet``) and delay margins (``delay_margin.csv``) in, Markdown out; no
files. The prose is ``templates/delay.md``."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..formatting import NOT_AVAILABLE as NA
from .markdown import Section
from .sections import DELAY
from .templates import fill

__all__ = ["delay_report"]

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
        f"{NA(r['crossing_interp_hz'], '.2f')} | {NA(r['asymptote'], '.3f')} | {NA(r['diff_low'], '+.3f')} | "
        f"{NA(r['diff_high'], '+.3f')} | {NA(r['beta_fit'], '.3g')} | {NA(r['sigma_r_fit'], '.3g')} | "
        f"{NA(r['sim_crossing_interp_hz'], '.2f')} | {NA(r['sim_asymptote'], '.3f')} | "
        f"{NA(r['sim_max_abs_z'], '.1f')} |"
    )


def _seq(values, spec: str) -> str:
    return ", ".join(NA(v, spec) for v in values)


def _delay_sentence(t: pd.DataFrame, body: str) -> str:
    """Crossing, asymptote, low-window difference and refit at every stable delay (no sensory noise)."""
    d = t[(t["body_model"] == body) & (t["sensory_level"] == 0)].sort_values("delay_s")
    ok, bad = d[d["stable"]], d[~d["stable"]]
    if len(ok) < 2:
        return f"- **{body}**: fewer than two configured delays leave the loop stable."
    ref, top = ok.iloc[0], ok.iloc[-1]
    shift = NA(top["crossing_interp_hz"] - ref["crossing_interp_hz"], "+.2f")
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
            f"crossing {NA(r['crossing_interp_hz'] - ref['crossing_interp_hz'], '+.2f')} Hz, asymptote "
            f"{NA(r['asymptote'] - ref['asymptote'], '+.3f')} (to {NA(r['asymptote'], '.3f')}), refit β "
            f"{NA(r['beta_fit'], '.3g')} and σr {NA(r['sigma_r_fit'], '.3g')} (without it "
            f"{NA(ref['beta_fit'], '.3g')} and {NA(ref['sigma_r_fit'], '.3g')})."
        )
    return out


def _margin_lines(margins: pd.DataFrame) -> list[str]:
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
    return " " + fill(
        "delay",
        "discrete_check",
        worst_z=f"{w['sim_max_abs_z_discrete']:.1f}",
        worst_body=w["body_model"],
        worst_delay=f"{1e3 * w['delay_s']:g}",
        worst_z_continuous=f"{w['sim_max_abs_z']:.1f}",
        median_z=f"{ok['sim_max_abs_z_discrete'].median():.1f}",
    )


def _monte_carlo(sim: pd.DataFrame) -> str:
    """The simulated cells' largest deviation from the closed form, in SE."""
    worst = sim.loc[sim["sim_max_abs_z"].idxmax()]
    return fill(
        "delay",
        "monte_carlo",
        cells=len(sim),
        trials=int(sim["sim_n_trials"].min()),
        worst_z=f"{worst['sim_max_abs_z']:.1f}",
        worst_body=worst["body_model"],
        worst_delay=f"{1e3 * worst['delay_s']:g}",
        worst_below=f"{1e3 * (worst['delay_margin_s'] - worst['delay_s']):.1f}",
        median_z=f"{sim['sim_max_abs_z'].median():.1f}",
    ) + _discrete_check(sim)


def delay_report(table: pd.DataFrame, margins: pd.DataFrame) -> str:
    """The Markdown section on the delay and sensory-noise study (numbers from the table), first line its
    ``##`` title."""
    r0 = table.iloc[0]
    bodies = list(dict.fromkeys(table["body_model"]))
    sim = table[table["sim_status"] == "ok"]
    lines = [
        fill("delay", "intro", alpha=f"{r0['alpha']:g}", beta=f"{r0['beta']:g}", sigma_r=f"{r0['sigma_r']:g}"),
        "",
        fill("delay", "margins_lead"),
        "",
        *_margin_lines(margins),
        "",
        fill("delay", "delay_lead"),
        "",
        *[_delay_sentence(table, b) for b in bodies],
        "",
        fill("delay", "sensory_lead"),
        "",
        *[ln for b in bodies for ln in _sensory_sentence(table, b)],
        "",
    ]
    if not sim.empty:
        lines += [_monte_carlo(sim), ""]
    first = table["delay_s"].iloc[0]
    shown = table[(table["sensory_level"] == 0) | (table["delay_s"] == first)]
    lines += [_TABLE_HEAD, *[_table_line(r) for _, r in shown.iterrows()], "", fill("delay", "footer"), ""]
    title, level = DELAY
    return Section(title, "\n".join(lines), level).markdown()
