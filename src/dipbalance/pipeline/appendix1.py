"""Rule ``appendix1``: the single inverted pendulum (Appendix 1), simulated and in closed form."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ..core.closed_form import frequency_grid, ip_single_closed_form
from ..core.ip import IPSettings, estimate_ip
from ..core.lqr import design_single
from ..core.model import body_from_config, single_from_body
from ..core.noise import motor_noise, trial_rng
from ..core.simulate import simulate_single
from ..io import write_table

__all__ = ["appendix1_table"]


def appendix1_table(
    body_spec: Mapping,
    body_name: str,
    alphas: Sequence,
    trials: int,
    fs: float,
    duration: float,
    sigma: float,
    base_seed: int,
    angle_bound: float,
    analysis: Mapping,
    f_grid: Sequence,
    out,
) -> None:
    """Single inverted pendulum (App. 1): simulated band-wise IP for several
    LQR controllers and the closed form ``(j' W^2 + m g c) / (m c W^2)``."""

    sip = single_from_body(body_from_config(body_name, body_spec))
    ips = IPSettings.from_config(analysis)
    centers = ips.centers()
    n = int(round(fs * duration))
    frames = []
    for a in alphas:
        K = design_single(sip, a).K
        cops, ths = [], []
        for k in range(trials):
            w = motor_noise(trial_rng(base_seed, f"single/{body_name}/alpha={a:g}", k), n, 1.0, sigma)[:, 1]
            r = simulate_single(sip, K, w, fs, angle_bound, label=f"single pendulum alpha={a:g}, trial {k}")
            cops.append(r["cop"])
            ths.append(r["theta_f"])
        ipm = estimate_ip(np.array(cops), np.array(ths), fs, ips)
        sd = ipm.std(axis=0, ddof=1)
        frames.append(
            pd.DataFrame(
                {
                    "kind": "simulated",
                    "alpha": float(a),
                    "f_hz": centers,
                    "ip_m": ipm.mean(axis=0),
                    "ip_m_se": sd / np.sqrt(trials),
                    "ip_ratio": ipm.mean(axis=0) / sip.c,
                    "n_trials": trials,
                }
            )
        )
    f = frequency_grid(f_grid)
    v = ip_single_closed_form(sip, f)
    frames.append(
        pd.DataFrame(
            {
                "kind": "closed_form",
                "alpha": np.nan,
                "f_hz": f,
                "ip_m": v,
                "ip_m_se": 0.0,
                "ip_ratio": v / sip.c,
                "n_trials": 0,
            }
        )
    )
    meta = {"m": sip.m, "c": sip.c, "j": sip.j, "g": sip.g, "ip_high_frequency": sip.ip_high_frequency()}
    write_table(pd.concat(frames, ignore_index=True), out, metadata=meta)
