"""Classical centre-of-pressure sway measures of a record, the reference against which a new balance measure's
reliability is judged.

The mean CoP velocity (Prieto, Myklebust, Hoffmann, Lovett & Myklebust 1996, IEEE Trans Biomed Eng 43:956,
"mean velocity"; the measure whose reliability Santos et al. 2008, Gait Posture 27:408, and others report) is
the total length of the CoP path divided by the time it spans, ``sum_i |CoP_(i+1) - CoP_i| / ((N - 1) / fs)``
over the ``N`` samples as recorded: the mean absolute sample-to-sample velocity. No filter is applied, so the
value depends on the plate's noise and rate and compares between records of one lab and device, not across
labs. With one CoP coordinate (anterior-posterior, as the recordings here have) the path is that coordinate's.
"""

from __future__ import annotations

import numpy as np

__all__ = ["mean_cop_velocity"]


def mean_cop_velocity(cop, fs: float) -> np.ndarray:
    """Mean CoP velocity (m/s) of ``cop`` (m, shape ``(..., n_samples)``, one coordinate sampled at ``fs`` Hz):
    the path length over the time it spans, ``(n_samples - 1) / fs`` (module docstring)."""
    cop = np.asarray(cop, dtype=float)
    return np.abs(np.diff(cop, axis=-1)).sum(axis=-1) * fs / (cop.shape[-1] - 1)
