"""One trial job ("Simulation protocol"): gains in, parquet time series out.

:func:`simulate_to_file` is what rule ``simulate`` runs, through
``python -m dipbalance simulate``, 40 times per parameter set. It uses only the
standard library and the compiled kernel: the gains JSON (rule ``gains``)
carries K and the body's kernel and output constants from
:mod:`dipbalance.model`, :mod:`dipbalance.noise` draws the noise, the kernel
steps the model and forms the outputs, and :mod:`dipbalance._parquet` writes
the file. Without numpy and pyarrow a job takes about 0.1 s instead of
about 0.25 s. Where the kernel is not built, the numpy
implementation in :mod:`dipbalance.simulate` is used instead.
"""

from __future__ import annotations

import json
import struct
from typing import Mapping

from . import __version__
from ._parquet import write_columns
from .errors import SimulationError
from .io import META_KEY, atomic_path, read_json
from .noise import noise_into, trial_seed

try:
    from . import _kernel
except ImportError:  # pragma: no cover - exercised only without a compiler
    _kernel = None

__all__ = ["COLUMNS", "simulate_to_file", "divergence_message", "columns_from_kernel", "column_kind",
           "encode_columns", "write_trial_file"]

#: Columns of a trial file, in order (see :func:`dipbalance.simulate.simulate_trial`).
COLUMNS = ("t", "q1", "q2", "dq1", "dq2", "tau_ctl1", "tau_ctl2", "w1", "w2",
           "com_x", "com_z", "fx", "fz", "cop", "theta_f")
#: Generator of the noise, recorded in every trial's metadata.
RNG = "xoshiro256++ seeded with sha256(dipbalance-noise/{base_seed}/{set}/{trial}); Box-Muller"


def column_kind(name: str) -> str:
    """Storage type of a trial column: ``"double"`` for ``t``, ``"float"`` (float32) otherwise."""
    return "double" if name == "t" else "float"


def encode_columns(columns: Mapping) -> tuple[list, int]:
    """Arrays by column name -> ``([(name, kind, little-endian bytes), ...], n_rows)`` for
    :func:`write_trial_file` (imports numpy; the compiled path does not need it)."""
    import numpy as np  # noqa: PLC0415

    cols, n = [], None
    for name, values in columns.items():
        kind = column_kind(name)
        v = np.ascontiguousarray(values, dtype="<f8" if kind == "double" else "<f4")
        if n is not None and len(v) != n:
            raise ValueError(f"column {name!r} has {len(v)} rows, the others {n}")
        n = len(v)
        cols.append((name, kind, v.tobytes()))
    return cols, n or 0


def divergence_message(label: str, angle_bound: float, fail: int, dt: float) -> str:
    return (f"{label}: state became non-finite or exceeded the angle bound {angle_bound:g} rad "
            f"at t = {fail * dt:.3f} s (sample {fail}); the controller does not stabilise this set")


def columns_from_kernel(kernel_constants, output_constants, K, seed: bytes, n: int, sigma1: float,
                        sigma2: float, fs: float, angle_bound: float, label: str) -> bytearray:
    """Noise, step loop and outputs of one trial in the compiled kernel.

    Returns the 15 columns of :data:`COLUMNS` as float64, one after another
    (``15 n`` doubles). Raises :class:`SimulationError` if the run diverges.
    """
    dt = 1.0 / fs
    w = bytearray(16 * n)
    noise_into(seed, sigma1, sigma2, w)
    x, ddq, tau = bytearray(32 * n), bytearray(16 * n), bytearray(16 * n)
    Kf = [float(v) for row in K for v in row]
    fail = _kernel.step(struct.pack("<5d", *kernel_constants), struct.pack("<8d", *Kf), w, dt,
                        float(angle_bound), x, ddq, tau)
    if fail >= 0:
        raise SimulationError(divergence_message(label, angle_bound, fail, dt))
    cols = bytearray(8 * 15 * n)
    _kernel.outputs(struct.pack("<4d", *output_constants), dt, x, ddq, tau, w, cols)
    return cols


def _columns_numpy(g, seed, n, sigma2, fs, angle_bound, label):
    import numpy as np  # noqa: PLC0415

    from .simulate import draw_noise, simulate_trial  # noqa: PLC0415
    from .stages import body_from_dict  # noqa: PLC0415

    w = draw_noise(seed, n, g["sigma_r"], sigma2)
    return encode_columns(simulate_trial(body_from_dict(g["body"]), np.asarray(g["K"]), w, fs, angle_bound,
                                         label=label))[0]


def write_trial_file(path, columns, n_rows: int, metadata) -> None:
    """Write ``[(name, "float" | "double", bytes), ...]`` with ``metadata`` as JSON
    under the key ``dipbalance``, atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        write_columns(f, columns, n_rows, {META_KEY.decode(): json.dumps(metadata, sort_keys=True)},
                      created_by=f"dipbalance {__version__}")


def simulate_to_file(gains_path, trial: int, fs: float, duration: float, sigma2: float, base_seed: int,
                     angle_bound: float, out, on_failure: str = "record") -> dict:
    """Simulate one seeded trial of a set and write its parquet time series.

    Metadata: the set's parameters, trial index, seed, fs, duration, sigma2,
    package version, K and ``status``. A diverging run raises
    :class:`~dipbalance.errors.SimulationError` if ``on_failure == "error"``;
    with ``"record"`` it writes a zero-row file whose metadata says
    ``status: failed`` and why, so the set's tables report the failure.
    Columns: :data:`COLUMNS`, float32 except ``t`` (float64).
    """
    g = read_json(gains_path)
    n = int(round(fs * duration))
    seed = trial_seed(base_seed, g["pset"], trial)
    meta = {k: g[k] for k in ("pset", "body_model", "alpha", "beta", "sigma_r")}
    meta.update(trial=int(trial), base_seed=int(base_seed), seed_sha256=seed.hex(), rng=RNG, fs=float(fs),
                duration=float(duration), n_samples=n, sigma2=float(sigma2), angle_bound=float(angle_bound),
                package_version=__version__, K=g.get("K"), body=g["body"])
    label = f"set {g['pset']}, trial {trial}"
    try:
        if g["status"] != "ok":
            raise SimulationError(f"{label}: not simulated because {g['message']}")
        if _kernel is not None and "kernel_constants" in g:
            buf = memoryview(columns_from_kernel(g["kernel_constants"], g["output_constants"], g["K"], seed, n,
                                                 float(g["sigma_r"]) * float(sigma2), float(sigma2), fs,
                                                 angle_bound, label))
            cols = []
            for i, c in enumerate(COLUMNS):
                values = buf[8 * n * i:8 * n * (i + 1)]
                kind = column_kind(c)
                cols.append((c, kind, values if kind == "double" else _kernel.float32(values)))
        else:
            cols = _columns_numpy(g, seed, n, sigma2, fs, angle_bound, label)
        meta.update(status="ok", message="")
    except SimulationError as e:
        if on_failure == "error":
            raise
        cols, n = [(c, column_kind(c), b"") for c in COLUMNS], 0
        meta.update(status="failed", message=str(e))
    write_trial_file(out, cols, n, meta)
    return meta
