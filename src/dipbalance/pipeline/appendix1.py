"""Rule ``appendix1``: the single inverted pendulum (Appendix 1), simulated and in closed form."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..core.closed_form import frequency_grid, ip_single_closed_form
from ..core.ip import IPSettings, estimate_ip
from ..core.model import body_from_config, single_from_body
from ..core.single import SingleProtocol, single_pendulum_trials
from ..io import write_table
from .job import Job

__all__ = ["appendix1_table"]


def appendix1_table(job: Job) -> None:
    """Rule ``appendix1``: the single inverted pendulum (App. 1) of the body ``params.body``: simulated band-wise
    IP (bands of ``params.analysis``) of ``params.appendix1.trials`` trials for each LQR cost of
    ``params.appendix1.alpha`` (the protocol of ``params.simulation``), and the closed form
    ``(j' W^2 + m g c) / (m c W^2)`` on ``params.closed_form.f_grid``, to ``output.table``."""
    p = job.params
    appendix1, protocol = p.appendix1, SingleProtocol.from_config(p.simulation, p.appendix1)
    name, trials = appendix1["body_model"], int(appendix1["trials"])
    sip = single_from_body(body_from_config(name, p.body))
    ips = IPSettings.from_config(p.analysis)
    centers = ips.centers()
    frames = []
    for a in appendix1["alpha"]:
        cops, ths = single_pendulum_trials(sip, name, a, trials, protocol)
        ipm = estimate_ip(cops, ths, protocol.fs, ips)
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
    f = frequency_grid(p.closed_form["f_grid"])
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
    write_table(pd.concat(frames, ignore_index=True), job.output.table, metadata=meta)
