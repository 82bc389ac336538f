"""Rule ``closed_form``: Appendix 4 curves of every set and the sigma_r = 0 / inf bounds."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from ..core.closed_form import band_weights, feedback_components, frequency_grid, ip_closed_form, ip_from_components
from ..core.delay import Feedback
from ..core.ip import IPSettings
from ..core.model import BodyParams
from ..core.study import PSET_COLUMNS
from ..io import read_json, write_table
from .job import Job

__all__ = ["closed_form_curves", "set_feedback"]


def set_feedback(gains: Mapping, sigma2: float, fs: float) -> Feedback:
    """The feedback path of a set from its gains file: the delay the simulation applies
    (``delay_applied``, whole samples) and its sensory noise; the paper's loop (no delay,
    no sensory noise) for a set without these options."""
    return Feedback(
        float(gains.get("delay_applied", 0.0)),
        tuple(gains.get("sensory_sd", (0.0,) * 4)),
        str(gains.get("sensory_kind", "white")),
        float(sigma2),
        float(fs),
    )


def closed_form_curves(job: Job) -> None:
    """Rule ``closed_form``: closed-form IP curves (App. 4) of every set (``input.gains``), plus the two bounds
    (``sigma_r = 0`` and ``sigma_r = inf``) of every (body model, alpha, beta), to ``output.curves``.

    Rows: ``kind = "pointwise"`` on the grid ``params.closed_form.f_grid = [f_lo, f_hi, df]`` and
    ``kind = "band_weighted"`` at the band centres of ``params.analysis`` (what the
    time-domain estimator measures). A set with a feedback delay or sensory noise
    (:func:`set_feedback`; ``params.simulation``: ``fs``, and ``sigma2``, the unit of the
    sensory noise) gets the curves of that loop; the bounds are always those of the
    paper's loop (no delay, no sensory noise), one pair per (body model, alpha, beta).
    """
    fs, sigma2 = job.params.simulation["fs"], job.params.simulation["sigma2"]
    ips = IPSettings.from_config(job.params.analysis)
    centers = ips.centers()
    # the band weights once for all sets (closed_form.ip_band_weighted computes them per call)
    weights = band_weights(fs, ips)
    f = frequency_grid(job.params.closed_form["f_grid"])
    frames, done_bounds = [], set()
    for p in job.input.gains:
        g = read_json(p)
        if g["status"] != "ok":
            continue
        body, K = BodyParams.from_dict(g["body"]), np.asarray(g["K"])
        h = body.com_height_upright
        fb = set_feedback(g, sigma2, fs)
        sig = [(g["sigma_r"], "set")]
        key = (g["body_model"], g["alpha"], g["beta"])
        if key not in done_bounds:
            done_bounds.add(key)
            sig += [(0.0, "bound_sigma_r_0"), (math.inf, "bound_sigma_r_inf")]
        for s, role in sig:
            base = {
                "pset": g["pset"] if role == "set" else "",
                "body_model": g["body_model"],
                "alpha": g["alpha"],
                "beta": g["beta"],
                "sigma_r": s,
                "role": role,
            }
            loop = fb if role == "set" else None
            v = ip_closed_form(body, K, f, s, loop)
            frames.append(pd.DataFrame({**base, "kind": "pointwise", "f_hz": f, "ip_m": v, "ip_ratio": v / h}))
            if role == "set":
                vb = ip_from_components(*feedback_components(body, K, weights, loop), [s])[0]
                frames.append(
                    pd.DataFrame({**base, "kind": "band_weighted", "f_hz": centers, "ip_m": vb, "ip_ratio": vb / h})
                )
    cols = [*PSET_COLUMNS, "role", "kind", "f_hz", "ip_m", "ip_ratio"]
    write_table(pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=cols), job.output.curves)
