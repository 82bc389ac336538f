"""Reference numbers of the best-fit default set for tests/test_delay.py's "today's numbers" test.

``python tests/default_set_reference.py`` writes ``tests/default_set_reference.json``: the gains
record, trial 3 of a 5-s simulation (every 100th sample, and each column's mean) and the closed
form of ``table1/alpha=1e+06_beta=0.3_sigma_r=0.9``, computed by the pipeline's own functions with
the delay and sensory-noise options absent. The stored file was written at commit a7a2caa on a
2-core AMD EPYC with AVX-512, under OpenBLAS's Haswell kernel (``OPENBLAS_CORETYPE=Haswell``, which
that machine's environment sets; unset, OpenBLAS picks SkylakeX there). The test compares with tolerances that
follow from each computation, never bytes: the numbers differ between CPUs and BLAS kernels
(README, "Same config, same numbers").

The trial and the closed form are computed with the stored gain ``K`` (not this machine's), so
that their comparison measures their own rounding and not the Riccati solver's.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from conftest import TABLE1
from scipy.linalg import solve_continuous_lyapunov

from dipbalance.core.closed_form import frequency_response, ip_band_weighted, ip_closed_form
from dipbalance.core.model import BodyParams
from dipbalance.core.simulate import COLUMNS
from dipbalance.core.study import PSet
from dipbalance.io import read_metadata, read_trial_columns
from dipbalance.pipeline.gains import gains_for_set
from dipbalance.pipeline.trials import simulate_to_file

PATH = Path(__file__).with_suffix(".json")
FS = 1000.0
SIM = {"fs": FS, "duration": 5.0, "base_seed": 20210601, "sigma2": 10.0, "angle_bound": 1.0, "on_failure": "record"}
BEST = PSet("table1", 1e6, 0.3, 0.9)
F = np.linspace(0.2, 8, 391)
TRIAL, EVERY = 3, 100
UNCOMPARED_META = ("package_version", "kernel", "K")  # K: the test substitutes the reference's


def newton_step(A, B, Q, R, K) -> float:
    """Relative length of one Newton (Kleinman) step from ``K``: ``K`` is the LQR gain's fixed
    point of ``K <- R^-1 B^T P_K`` (``P_K`` the closed-loop cost), which converges quadratically,
    so the step's length is ``K``'s own error to first order (max-norm, relative to ``max|K|``)."""
    P = solve_continuous_lyapunov((A - B @ K).T, -(Q + K.T @ R @ K))
    return float(np.abs(np.linalg.solve(R, B.T @ P) - K).max() / np.abs(K).max())


def gains_record(tmp: Path) -> dict:
    gains_for_set(BEST.as_dict(), dict(TABLE1), [1.0] * 4, tmp / "g.json", fs=FS)
    return json.loads((tmp / "g.json").read_text())


def trial_with_gain(g: dict, K, tmp: Path) -> tuple[dict, dict]:
    """Trial ``TRIAL`` simulated from the record ``g`` with its gain replaced by ``K``: the columns
    (float64 of the stored float32) and the metadata."""
    (tmp / "gK.json").write_text(json.dumps({**g, "K": np.asarray(K).tolist()}))
    simulate_to_file(tmp / "gK.json", TRIAL, SIM, tmp / "t.parquet")
    cols = read_trial_columns(tmp / "t.parquet", COLUMNS)
    return {c: np.asarray(cols[c], dtype=float) for c in COLUMNS}, read_metadata(tmp / "t.parquet")


def closed_form(K) -> dict:
    body, K = BodyParams(), np.asarray(K)
    return {
        "band_weighted": ip_band_weighted(body, K, 0.9, FS),
        "pointwise": ip_closed_form(body, K, F, 0.9),
        "frequency_response": frequency_response(body, K, F[::10]),
    }


def _cplx(a) -> list:
    a = np.asarray(a)
    return [a.real.tolist(), a.imag.tolist()]


def build() -> dict:
    with tempfile.TemporaryDirectory() as d:
        g = gains_record(Path(d))
        A, B, K = (np.asarray(g[k]) for k in ("A_lin", "B_lin", "K"))
        cols, meta = trial_with_gain(g, K, Path(d))
    cf = closed_form(K)
    return {
        "about": __doc__.splitlines()[0],
        "gains": {k: v for k, v in g.items() if k != "package_version"},
        "newton_step": newton_step(A, B, np.eye(4), BEST.alpha * np.diag([BEST.beta, 1 / BEST.beta]), K),
        "trial_every": EVERY,
        "trial": {c: v[::EVERY].tolist() for c, v in cols.items()},
        "trial_mean": {c: float(v.mean()) for c, v in cols.items()},
        "trial_meta": {k: v for k, v in meta.items() if k not in UNCOMPARED_META},
        "band_weighted": cf["band_weighted"].tolist(),
        "pointwise": cf["pointwise"].tolist(),
        "frequency_response": _cplx(cf["frequency_response"]),
    }


def load() -> dict:
    ref = json.loads(PATH.read_text())
    ref["frequency_response"] = np.asarray(ref["frequency_response"][0]) + 1j * np.asarray(ref["frequency_response"][1])
    return ref


if __name__ == "__main__":
    sys.exit(PATH.write_text(json.dumps(build(), indent=1) + "\n") and 0)
