"""The single inverted pendulum of Appendix 1, simulated: seeded trials under its LQR (eq. 11).

The pendulum (:class:`~dipbalance.core.model.SingleParams`) is the double pendulum's body lumped into one link;
its closed form is :func:`dipbalance.core.closed_form.ip_single_closed_form`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .lqr import design_single
from .model import SingleParams
from .noise import motor_noise, trial_rng
from .simulate import simulate_single

__all__ = ["SingleProtocol", "single_pendulum_trials"]


@dataclass(frozen=True)
class SingleProtocol:
    """How the single inverted pendulum of Appendix 1 is simulated: the study's rate, trial length, base seed
    and angle bound (config ``simulation``) and the torque noise SD (config ``appendix1.sigma``)."""

    fs: float
    duration: float
    base_seed: int
    angle_bound: float
    sigma: float

    @classmethod
    def from_config(cls, simulation: Mapping, appendix1: Mapping) -> SingleProtocol:
        """From the config sections (every field given there)."""
        s = simulation
        return cls(
            float(s["fs"]),
            float(s["duration"]),
            int(s["base_seed"]),
            float(s["angle_bound"]),
            float(appendix1["sigma"]),
        )


def single_pendulum_trials(sip: SingleParams, name: str, alpha: float, trials: int, protocol: SingleProtocol):
    """``trials`` seeded trials of the single pendulum under the LQR of cost ``alpha`` (App. 1, eq. 11):
    the CoP and force-angle time series, shape ``(trials, n)`` each. The noise of trial ``k`` is seeded by the
    base seed, ``single/<name>/alpha=<alpha>`` and ``k`` (:func:`dipbalance.core.noise.trial_rng`)."""
    p = protocol
    K = design_single(sip, alpha).K
    n = int(round(p.fs * p.duration))
    cops, ths = [], []
    for k in range(trials):
        w = motor_noise(trial_rng(p.base_seed, f"single/{name}/alpha={alpha:g}", k), n, 1.0, p.sigma)[:, 1]
        r = simulate_single(sip, K, w, p.fs, p.angle_bound, label=f"single pendulum alpha={alpha:g}, trial {k}")
        cops.append(r["cop"])
        ths.append(r["theta_f"])
    return np.array(cops), np.array(ths)
