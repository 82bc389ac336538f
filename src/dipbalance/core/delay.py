"""Feedback delay and sensory noise (beyond the paper: the two features its Limitations name).

The paper's controller is ``u = -K x(t)`` (eq. 6). Here the fed-back state is
delayed by ``tau_d`` and corrupted by sensory noise ``n``:

    u(t) = -K (x(t - tau_d) + n(t - tau_d)),

with the motor noise ``w`` of eq. (3) unchanged. This module holds what the
simulator, the closed form and the workflow share about these options:

- :class:`Feedback` -- the options of one set (delay, per-state sensory SD,
  ``white`` or ``random_walk`` noise) and the sensory noise's spectrum relative
  to the motor noise (units of ``sigma2^2``, as
  :func:`dipbalance.core.closed_form.noise_covariance`);
- :func:`delay_samples`, :func:`sensory_noise` -- the delay as whole samples
  and the seeded sensory noise of a trial;
- the stability of the delayed loop is in :mod:`dipbalance.core.stability`.

It imports only numpy (the trial job, run 40 times per set, imports it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SENSORY_KINDS", "Feedback", "check_sensory", "delay_samples", "sensory_noise", "sensory_psd_factor"]

#: ``white``: independent per sample; ``random_walk``: the angle noises are random walks
#: (cumulative sums of white per-sample steps), the velocity noises stay white.
SENSORY_KINDS = ("white", "random_walk")
_ZERO4 = (0.0, 0.0, 0.0, 0.0)


def delay_samples(delay: float, fs: float) -> int:
    """The feedback delay in whole samples: ``floor(delay fs + 1/2)`` (half a sample rounds up).

    The simulation applies this many samples; the closed form compared with it
    should use ``delay_samples(delay, fs) / fs``.
    """
    if not (math.isfinite(delay) and delay >= 0):
        raise ValueError(f"feedback delay must be finite and >= 0 s, got {delay!r}")
    return int(math.floor(float(delay) * float(fs) + 0.5 + 1e-9))


def check_sensory(
    sensory_sd, kind: str, kind_name: str = "sensory noise kind", states: str = " (q1, q2, dq1, dq2)"
) -> tuple[float, ...]:
    """``sensory_sd`` as a tuple of 4 floats, checked: finite and >= 0, with ``kind`` one of
    :data:`SENSORY_KINDS`. Otherwise a ``ValueError`` that calls the kind ``kind_name`` and names the
    states the SDs are of as ``states``."""
    sd = tuple(float(v) for v in sensory_sd)
    if len(sd) != 4 or not all(math.isfinite(v) and v >= 0 for v in sd):
        raise ValueError(f"sensory_sd must be 4 finite values >= 0{states}, got {sensory_sd!r}")
    if kind not in SENSORY_KINDS:
        raise ValueError(f"{kind_name} must be one of {SENSORY_KINDS}, got {kind!r}")
    return sd


def sensory_psd_factor(f_hz, kind: str, fs: float) -> np.ndarray:
    """Spectrum of unit per-sample sensory noise relative to white, per state, shape ``(n_f, 4)``.

    ``white``: 1. ``random_walk``: the angles' noise is ``n_k = n_{k-1} + e_k``,
    whose spectrum is that of ``e`` times ``|1 - e^{-j w dt}|^-2 = 1 / (4 sin^2(w dt / 2))``
    (``dt = 1/fs``); the velocities stay white.
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    out = np.ones((len(f), 4))
    if kind == "random_walk":
        with np.errstate(divide="ignore"):
            out[:, :2] = (1.0 / (4.0 * np.sin(np.pi * f / float(fs)) ** 2))[:, None]
    elif kind != "white":
        raise ValueError(f"sensory noise kind must be one of {SENSORY_KINDS}, got {kind!r}")
    return out


@dataclass(frozen=True)
class Feedback:
    """Delay and sensory noise of the feedback path of one set.

    Attributes
    ----------
    delay : float
        ``tau_d`` (s) of ``u = -K (x(t - tau_d) + n(t - tau_d))``; 0 is the paper.
    sensory_sd : tuple of 4 float
        SD per sample of the noise on ``[q1, q2, dq1, dq2]`` (rad, rad/s); for
        ``random_walk`` the angles' values are the SD of each step.
    kind : {"white", "random_walk"}
    sigma2 : float
        The hip motor-noise SD per sample (N m), the unit of the closed form's
        noise covariances (``simulation.sigma2``).
    fs : float
        Sampling rate (Hz): white noise per sample and motor noise per sample
        share the same ``dt`` scaling; the random walk's spectrum depends on it.
    """

    delay: float = 0.0
    sensory_sd: tuple = field(default=_ZERO4)
    kind: str = "white"
    sigma2: float = 10.0
    fs: float = 1000.0

    def __post_init__(self):
        sd = check_sensory(self.sensory_sd, self.kind)
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ValueError(f"feedback delay must be finite and >= 0 s, got {self.delay!r}")
        object.__setattr__(self, "sensory_sd", sd)
        object.__setattr__(self, "delay", float(self.delay))

    @property
    def has_sensory(self) -> bool:
        return any(v > 0 for v in self.sensory_sd)

    @property
    def is_default(self) -> bool:
        """No delay and no sensory noise: the paper's model."""
        return self.delay == 0 and not self.has_sensory

    def sensory_weights(self, f_hz) -> np.ndarray:
        """Diagonal of the sensory noise's spectrum in units of the motor noise's ``sigma2^2``, ``(n_f, 4)``."""
        sd = np.asarray(self.sensory_sd) / float(self.sigma2)
        return sensory_psd_factor(f_hz, self.kind, self.fs) * sd**2


def sensory_noise(rng: np.random.Generator, n: int, sd, kind: str = "white") -> np.ndarray:
    """Sensory noise of one trial, shape ``(n, 4)`` (columns ``q1, q2, dq1, dq2``).

    ``z = rng.standard_normal((n, 4)) * sd``; for ``random_walk`` the two angle
    columns are its cumulative sums. ``rng`` must be the trial's sensory stream
    (:func:`dipbalance.core.noise.trial_rng` with ``SENSORY``), so that the motor
    noise of the trial is the same with or without sensory noise.
    """
    if kind not in SENSORY_KINDS:
        raise ValueError(f"sensory noise kind must be one of {SENSORY_KINDS}, got {kind!r}")
    z = rng.standard_normal((int(n), 4)) * np.asarray(sd, dtype=float)
    if kind == "random_walk":
        z[:, :2] = np.cumsum(z[:, :2], axis=0)
    return z
