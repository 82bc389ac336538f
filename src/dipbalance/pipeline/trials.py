"""Rule ``simulate``: one seeded trial of a parameter set, gains JSON in, Parquet time series out.

Run 40 times per set. A set with a feedback delay or sensory noise (beyond the
paper, :mod:`dipbalance.core.delay`) is simulated with the delay line of the
step loop and sensory noise from the trial's own ``SENSORY`` stream; its noise
is seeded by the id of the same set without these options (``noise_set``), so
every trial's motor noise is that of the same trial of the paper's set.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .. import __version__
from ..core.delay import delay_samples, sensory_noise
from ..core.errors import SimulationError
from ..core.model import BodyParams
from ..core.noise import MOTOR, RNG_DESCRIPTION, SENSORY, motor_noise, set_key, trial_rng
from ..core.simulate import COLUMNS, KERNEL, simulate_trial
from ..core.study import PSET_COLUMNS
from ..io import read_json, write_trial
from .job import Job

__all__ = ["simulate", "simulate_to_file", "trial_metadata"]


def trial_metadata(g: Mapping, trial: int, sim: Mapping) -> dict:
    """What a trial file records about how it was made (set, seed, protocol, gain, code)."""
    n = int(round(sim["fs"] * sim["duration"]))
    meta = {k: g[k] for k in PSET_COLUMNS}
    meta.update(
        trial=int(trial),
        base_seed=int(sim["base_seed"]),
        set_key=list(set_key(_noise_set(g))),
        stream=MOTOR,
        rng=RNG_DESCRIPTION,
        fs=float(sim["fs"]),
        duration=float(sim["duration"]),
        n_samples=n,
        sigma2=float(sim["sigma2"]),
        angle_bound=float(sim["angle_bound"]),
        package_version=__version__,
        kernel=KERNEL,
        K=g.get("K"),
        body=g["body"],
    )
    meta.update(_feedback_metadata(g, sim))
    return meta


def _noise_set(g: Mapping) -> str:
    """The set id that seeds the trials' noise: the set's own, or for a set with a delay or sensory
    noise that of the same set without them (``noise_set``), so its motor noise is paired with it."""
    return g.get("noise_set", g["pset"])


def _feedback_metadata(g: Mapping, sim: Mapping) -> dict:
    """Delay (as configured, in samples and as applied) and sensory noise of a set that has them;
    ``{}`` for the paper's model, whose trial files are unchanged."""
    if "delay" not in g and "sensory_sd" not in g:
        return {}
    d = delay_samples(float(g.get("delay", 0.0)), sim["fs"])
    sd = [float(v) for v in g.get("sensory_sd", [0.0] * 4)]
    out = {
        "delay": float(g.get("delay", 0.0)),
        "delay_samples": d,
        "delay_applied": d / float(sim["fs"]),
        "sensory_sd": sd,
        "sensory_kind": g.get("sensory_kind", "white"),
        "noise_set": _noise_set(g),
    }
    if any(sd):
        out["sensory_stream"] = SENSORY
    return out


def _sensory_input(meta: Mapping, sim: Mapping, noise_set: str, trial: int):
    """The trial's sensory noise (its own SENSORY stream), or None without sensory noise."""
    if not any(meta.get("sensory_sd", ())):
        return None
    rng = trial_rng(sim["base_seed"], noise_set, trial, SENSORY)
    return sensory_noise(rng, meta["n_samples"], meta["sensory_sd"], meta["sensory_kind"])


def simulate_to_file(gains_path, trial: int, sim: Mapping, out) -> dict:
    """Simulate one seeded trial of a set and write its time series.

    Parameters
    ----------
    gains_path : path
        The set's gains JSON (rule ``gains``).
    trial : int
        Trial index; with ``sim["base_seed"]`` and the set id it fixes the noise
        (:func:`dipbalance.core.noise.trial_rng`).
    sim : mapping
        The config's ``simulation`` section (``fs``, ``duration``, ``sigma2``,
        ``base_seed``, ``angle_bound``, ``on_failure``).
    out : path
        The Parquet file (columns :data:`~dipbalance.core.simulate.COLUMNS`).

    A diverging run raises :class:`~dipbalance.core.errors.SimulationError`
    if ``on_failure == "error"``; with ``"record"`` it writes a zero-row file
    whose metadata says ``status: failed`` and why.
    """
    g = read_json(gains_path)
    meta = trial_metadata(g, trial, sim)
    label = f"set {g['pset']}, trial {trial}"
    try:
        if g["status"] != "ok":
            raise SimulationError(f"{label}: not simulated because {g['message']}")
        rng = trial_rng(sim["base_seed"], _noise_set(g), trial, MOTOR)
        w = motor_noise(rng, meta["n_samples"], g["sigma_r"], sim["sigma2"])
        cols = simulate_trial(
            BodyParams.from_dict(g["body"]),
            np.asarray(g["K"]),
            w,
            sim["fs"],
            sim["angle_bound"],
            label=label,
            delay=meta.get("delay_samples", 0),
            sensory=_sensory_input(meta, sim, _noise_set(g), trial),
        )
        meta.update(status="ok", message="")
    except SimulationError as e:
        if sim.get("on_failure", "record") == "error":
            raise
        cols = {c: np.empty(0) for c in COLUMNS}
        meta.update(status="failed", message=str(e))
    write_trial(out, cols, meta)
    return meta


def simulate(job: Job) -> dict:
    """Rules ``simulate`` and ``simulate_replicate``: :func:`simulate_to_file` of trial ``wildcards.trial`` of the
    set of ``input.gains`` under ``params.simulation``, a replicate under the base seed ``wildcards.seed``, to
    ``output.trial``."""
    sim, w = dict(job.params.simulation), job.wildcards
    if "seed" in w:
        sim["base_seed"] = int(w.seed)
    return simulate_to_file(job.input.gains, int(w.trial), sim, job.output.trial)
