"""Rule ``gains``: the LQR design of one parameter set (eqs. 4-7) as JSON."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.delay import delay_samples
from ..core.lqr import design
from ..core.model import BodyParams, body_from_config
from ..core.stability import delay_margin, delay_stability
from ..core.study import pset_id
from ..io import write_json

__all__ = ["gains_for_set", "feedback_record"]


def feedback_record(pset: Mapping, fs: float | None = None) -> dict:
    """The feedback options of a set as recorded in its gains JSON (``{}`` for the paper's model).

    ``delay`` (s, as configured), ``sensory_sd``, ``sensory_kind`` and ``noise_set``:
    the id of the same set without these options, whose noise seeds the trials
    (so a trial's motor noise is the same with or without them); with ``fs``,
    also ``fs``, ``delay_samples`` (:func:`~dipbalance.core.delay.delay_samples`)
    and ``delay_applied`` (``delay_samples / fs``, the delay the simulation applies).
    """
    delay, sd = float(pset.get("delay", 0.0)), [float(v) for v in pset.get("sensory_sd", [0.0] * 4)]
    if delay == 0 and not any(sd):
        return {}
    rec = {
        "delay": delay,
        "sensory_sd": sd,
        "sensory_kind": str(pset.get("sensory_kind", "white")),
        "noise_set": pset_id(pset["body_model"], pset["alpha"], pset["beta"], pset["sigma_r"]),
    }
    if fs is not None:
        d = delay_samples(delay, fs)
        rec.update(fs=float(fs), delay_samples=d, delay_applied=d / float(fs))
    return rec


def _check_delayed_loop(rec: dict, body: BodyParams) -> None:
    """Stability of the loop with the applied delay (:mod:`dipbalance.core.stability`); an unstable
    loop makes the set ``failed`` with the reason, so that no trial of it is simulated."""
    tau = rec.get("delay_applied", rec.get("delay", 0.0))
    if rec["status"] != "ok" or not tau:
        return
    K = np.asarray(rec["K"])
    st = delay_stability(body, K, tau)
    m = delay_margin(body, K)
    rec["delay_stability"] = {
        "stable": st.stable,
        "winding": st.winding,
        "open_loop_rhp": st.open_loop_rhp,
        "delay_margin": m.delay,
        "margin_omega": m.omega,
        "message": st.message,
    }
    if not st.stable:
        rec.update(
            status="failed",
            message=f"feedback delay destabilises {rec['pset']}: {st.message}; this gain "
            f"is stable only for delays below {1e3 * m.delay:.2f} ms",
        )


def gains_for_set(pset: Mapping, body_spec: Mapping, Q, out: str | Path, fs: float | None = None) -> dict:
    """LQR design of one set -> JSON with K, poles, A_lin, B_lin and the body.

    A design that fails (the Riccati solver raises, or the closed loop is not
    stable) is recorded with ``status: failed`` and the message, so that
    downstream tables name the set. A set with a feedback delay also records
    its options (:func:`feedback_record`; ``fs`` = ``simulation.fs`` sets the
    applied delay) and the stability of the delayed loop (generalised Nyquist,
    :func:`~dipbalance.core.stability.delay_stability`, and the delay margin of
    the gain); a loop the delay destabilises is ``failed`` with the reason.
    A set with a cross-weight ``omega`` (``R = alpha [[beta, omega], [omega, 1/beta]]``) is designed
    with it and records it. The paper's sets (no delay, no sensory noise, no cross-weight) get
    exactly the record they always had.
    """
    body = body_from_config(pset["body_model"], body_spec)
    rec = {
        "pset": pset["pset"],
        "body_model": pset["body_model"],
        "alpha": float(pset["alpha"]),
        "beta": float(pset["beta"]),
        "sigma_r": float(pset["sigma_r"]),
        "body": body.as_dict(),
        "Q": np.asarray(Q, dtype=float).tolist(),
        "package_version": __version__,
    }
    omega = float(pset.get("omega", 0.0))  # the set's cross-weight (PSet.as_dict has it only when non-zero)
    if omega:
        rec["omega"] = omega
    rec.update(feedback_record(pset, fs))
    try:
        g = design(body, pset["alpha"], pset["beta"], Q, omega=omega)
        if not np.all(np.isfinite(g.K)) or np.any(g.poles_closed.real >= 0):
            raise ValueError(f"closed loop not stable: poles {np.round(g.poles_closed, 4).tolist()}")
        rec.update(g.as_dict(), status="ok", message="")
    except Exception as e:  # noqa: BLE001 - any LQR failure is recorded, not fatal
        rec.update(status="failed", message=f"LQR design failed for {pset['pset']}: {e}")
    _check_delayed_loop(rec, body)
    write_json(out, rec)
    return rec
