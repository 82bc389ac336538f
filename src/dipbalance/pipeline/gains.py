"""Rule ``gains``: the LQR design of one parameter set (eqs. 4-7) as JSON."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.anthropometry import body_from_spec
from ..core.lqr import design
from ..core.model import BodyParams
from ..core.stability import delayed_loop
from ..core.study import FITTED_KINDS, feedback_record, parse_pset_id, pset_id
from ..io import read_json, read_table, write_json
from .job import Job

__all__ = ["gains", "gains_for_set", "fitted_parameters", "fitted_gains"]


def _check_delayed_loop(rec: dict, body: BodyParams) -> None:
    """Stability of the loop with the applied delay (:func:`~dipbalance.core.stability.delayed_loop`); an
    unstable loop makes the set ``failed`` with the reason, so that no trial of it is simulated."""
    tau = rec.get("delay_applied", rec.get("delay", 0.0))
    if rec["status"] != "ok" or not tau:
        return
    rec["delay_stability"] = st = delayed_loop(body, np.asarray(rec["K"]), tau)
    if not st["stable"]:
        rec.update(
            status="failed",
            message=f"feedback delay destabilises {rec['pset']}: {st['message']}; this gain "
            f"is stable only for delays below {1e3 * st['delay_margin']:.2f} ms",
        )


def gains_for_set(
    pset: Mapping, body_spec: Mapping, Q, out: str | Path, fs: float | None = None, extra: Mapping | None = None
) -> dict:
    """LQR design of one set -> JSON with K, poles, A_lin, B_lin and the body.

    A design that fails (the Riccati solver raises, or the closed loop is not
    stable) is recorded with ``status: failed`` and the message, so that
    downstream tables name the set. A set with a feedback delay also records
    its options (:func:`~dipbalance.core.study.feedback_record`; ``fs`` = ``simulation.fs`` sets the
    applied delay) and the stability of the delayed loop (generalised Nyquist,
    :func:`~dipbalance.core.stability.delay_stability`, and the delay margin of
    the gain); a loop the delay destabilises is ``failed`` with the reason.
    A set with a cross-weight ``omega`` (``R = alpha [[beta, omega], [omega, 1/beta]]``) is designed
    with it and records it. The paper's sets (no delay, no sensory noise, no cross-weight) get
    exactly the record they always had. ``body_spec``: a ``body_models`` entry or ``{mass_kg, height_m}``
    (:func:`~dipbalance.core.anthropometry.body_from_spec`). ``extra``: more fields of the record (a fitted
    set's name and source, :func:`fitted_gains`).
    """
    body = body_from_spec(pset["body_model"], body_spec)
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
    rec.update(extra or {})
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


def fitted_parameters(kind: str, source, key: str | None = None, alpha: float | None = None) -> dict:
    """The parameter set of a fit's optimum, as :meth:`~dipbalance.core.study.PSet.as_dict` gives it.

    ``kind`` ``fit``: the ``key`` optimum of a grid fit's ``optimum.json`` (rule fit_grid); ``group``: the
    ``optimum`` of a human group's ``optimum.json`` (rule group_fit); ``recording``: the one row (``group``,
    ``beta``, ``sigma_r``, ``omega``) of a recording group's ``fit.csv`` (rule recording_fit), with ``alpha``
    (``recordings.fit.alpha``) and the group as its body model's name. The values are those of the set's id
    (6 significant digits, :func:`~dipbalance.core.study.pset_id`), exactly as a set named by that id is
    simulated, so the trials of a fitted set and of the same set named by its id are the same.
    """
    if kind == "fit":
        pid = read_json(source)[key]["pset"]
    elif kind == "group":
        pid = read_json(source)["optimum"]["pset"]
    elif kind == "recording":
        row = read_table(source).iloc[0]
        pid = pset_id(
            str(row["group"]), float(alpha), float(row["beta"]), float(row["sigma_r"]), omega=float(row["omega"])
        )
    else:
        raise ValueError(f"fitted set kind {kind!r}: allowed {FITTED_KINDS}")
    p = parse_pset_id(pid)
    return {**p, "pset": pid}


def gains(job: Job) -> dict:
    """Rule ``gains``: :func:`gains_for_set` of the set ``params.pset`` with the body ``params.body``, ``Q`` of
    ``params.controller`` and ``fs`` of ``params.simulation``, written to ``output.gains``."""
    p = job.params
    return gains_for_set(p.pset, p.body, p.controller["Q"], job.output.gains, fs=p.simulation["fs"])


def fitted_gains(job: Job) -> dict:
    """Rule ``gains_fitted``: the LQR design (:func:`gains_for_set`) of the fitted set ``wildcards.pset``
    (``fitted/<kind>-<name>[-<key>]``), whose parameters are read here from its fit's output ``input.source``.

    ``params.fitted``: ``kind``, ``key`` (grid fits; else None), ``alpha`` (recording fits; else None);
    ``params.body``, ``params.controller`` and ``params.simulation`` as for :func:`gains`.
    The record is that of the parameter set (its ``pset`` is the parameter-set id, which seeds the trials),
    plus ``set`` (the fitted set's name) and ``fitted_from`` (kind, source, key).
    """
    fitted, source = job.params.fitted, job.input.source
    p = fitted_parameters(fitted["kind"], source, fitted["key"], fitted["alpha"])
    src = {"kind": fitted["kind"], "source": str(source), "key": fitted["key"]}
    extra = {"set": job.wildcards.pset, "fitted_from": src}
    Q, fs = job.params.controller["Q"], job.params.simulation["fs"]
    return gains_for_set(p, job.params.body, Q, job.output.gains, fs, extra=extra)
