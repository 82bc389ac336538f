"""What the claims are computed from, and its Monte Carlo resampling.

A :class:`Study` holds the per-trial IP/CoM of every simulated set (trials x
bands), the closed-form curves and the single-pendulum table, as arrays. An
:class:`Evidence` turns it into per-set band statistics with a leading
*replicate* axis, so that a claim function computes its quantity for all
replicates at once:

- :func:`bootstrap_evidence`: row 0 is the data as run, rows 1..B resample the
  trials of every set with replacement (one seeded stream per set, derived
  from one :class:`numpy.random.SeedSequence`, so a set's replicates do not
  depend on which other sets exist);
- :func:`closed_form_evidence`: one row, the band-weighted closed form (what
  the estimator measures with infinitely many trials);
- :func:`replicate_evidence`: one row per true replicate run (other base seeds).

numpy/scipy only (the artifacts' tables in as pandas DataFrames); no files.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats as _st

__all__ = [
    "TrialSet",
    "Bounds",
    "SinglePendulum",
    "band_weighted_by_set",
    "bounds_by_body",
    "Study",
    "Curves",
    "Evidence",
    "trial_curves",
    "set_generator",
    "bootstrap_evidence",
    "closed_form_evidence",
    "replicate_evidence",
]


def _same(a: float, b: float) -> bool:
    return bool(np.isclose(a, b, rtol=1e-6, atol=0.0))


@dataclass(frozen=True)
class TrialSet:
    """One simulated parameter set: IP/CoM of every trial in every band."""

    pset: str
    body_model: str
    alpha: float
    beta: float
    sigma_r: float
    ratio: np.ndarray  # (n_trials, n_bands)
    closed_form: np.ndarray | None = None  # band-weighted closed-form IP/CoM, (n_bands,)
    com_z_range: tuple[float, float] | None = None  # min, max CoM height over every sample of every trial (m)
    com_height: float = math.nan  # upright CoM height (m)

    @property
    def n_trials(self) -> int:
        return int(np.asarray(self.ratio).shape[0])

    def matches(self, body: str, alpha: float, beta: float, sigma_r: float | None = None) -> bool:
        return (
            self.body_model == body
            and _same(self.alpha, alpha)
            and _same(self.beta, beta)
            and (sigma_r is None or _same(self.sigma_r, sigma_r))
        )


@dataclass(frozen=True)
class Bounds:
    """Appendix 4: pointwise closed-form IP/CoM for sigma_r = 0 and sigma_r = inf."""

    f_hz: np.ndarray
    sigma_r_0: np.ndarray
    sigma_r_inf: np.ndarray


@dataclass(frozen=True)
class SinglePendulum:
    """Appendix 1: simulated mean IP (m) and its standard error per controller and band, and the closed form."""

    c: float
    ip_high_frequency: float  # c + j/(mc)
    alphas: np.ndarray  # (k,)
    f_hz: np.ndarray  # (nf,) band centres
    ip_m: np.ndarray  # (k, nf) mean over trials
    ip_m_se: np.ndarray  # (k, nf) SD / sqrt(trials)
    closed_form_f_hz: np.ndarray
    closed_form_ip_m: np.ndarray

    @classmethod
    def from_table(cls, df, meta: Mapping) -> SinglePendulum | None:
        """From the Appendix 1 table (``single_pendulum_ip.parquet``: its ``simulated`` and ``closed_form`` rows)
        and its metadata (``c``, ``ip_high_frequency``); None without simulated rows."""
        sim = df[df["kind"] == "simulated"].sort_values(["alpha", "f_hz"])
        cf = df[df["kind"] == "closed_form"].sort_values("f_hz")
        if sim.empty or "c" not in meta:
            return None
        alphas = sim["alpha"].unique()
        f = sim[sim["alpha"] == alphas[0]]["f_hz"].to_numpy()
        grid = lambda col: np.stack([sim[sim["alpha"] == a][col].to_numpy(dtype=float) for a in alphas])  # noqa: E731
        return cls(
            float(meta["c"]),
            float(meta["ip_high_frequency"]),
            np.asarray(alphas, dtype=float),
            f,
            grid("ip_m"),
            grid("ip_m_se"),
            cf["f_hz"].to_numpy(),
            cf["ip_m"].to_numpy(),
        )


def band_weighted_by_set(curves) -> dict:
    """Set id -> (band-weighted IP/CoM at the band centres, upright CoM height), from the closed-form curves
    table (``closed_form/ip_curves.parquet``: its ``band_weighted`` rows of role ``set``)."""
    bw = curves[(curves["kind"] == "band_weighted") & (curves["role"] == "set")]
    out = {}
    for pid, g in bw.groupby("pset", sort=False):
        g = g.sort_values("f_hz")
        h = float(g["ip_m"].iloc[0] / g["ip_ratio"].iloc[0])
        out[pid] = (g["ip_ratio"].to_numpy(dtype=float), h)
    return out


def bounds_by_body(curves) -> dict:
    """``(body_model, alpha, beta)`` -> :class:`Bounds`, from the closed-form curves table's ``pointwise`` rows
    of roles ``bound_sigma_r_0`` and ``bound_sigma_r_inf``."""
    pw = curves[curves["kind"] == "pointwise"]
    out = {}
    for (body, a, b), g in pw.groupby(["body_model", "alpha", "beta"], sort=False):
        r0 = g[g["role"] == "bound_sigma_r_0"].sort_values("f_hz")
        ri = g[g["role"] == "bound_sigma_r_inf"].sort_values("f_hz")
        if len(r0) and len(r0) == len(ri):
            out[(body, float(a), float(b))] = Bounds(
                r0["f_hz"].to_numpy(), r0["ip_ratio"].to_numpy(), ri["ip_ratio"].to_numpy()
            )
    return out


@dataclass(frozen=True)
class Study:
    """Everything the claims read, as arrays (built by :mod:`dipbalance.pipeline.report`)."""

    centers: np.ndarray
    human: np.ndarray
    sets: tuple[TrialSet, ...]
    bounds: Mapping[tuple, Bounds] = field(default_factory=dict)  # (body, alpha, beta) -> Bounds
    single: SinglePendulum | None = None
    outlier_sd: float | None = None

    def bounds_for(self, body: str, alpha: float, beta: float) -> Bounds | None:
        for (b, a, be), v in self.bounds.items():
            if b == body and _same(a, alpha) and _same(be, beta):
                return v
        return None


@dataclass(frozen=True)
class Curves:
    """Band statistics of one set, one row per replicate: arrays ``(R, n_bands)``."""

    mean: np.ndarray
    sd: np.ndarray
    n: np.ndarray
    exact: bool = False  # the closed form: no sampling error
    com_z: np.ndarray | None = None  # (1 or R, 2): min, max CoM height

    def p_value(self, reference: float = 1.0) -> np.ndarray:
        """Two-sided one-sample t-test of the band mean against ``reference`` (NaN trials omitted)."""
        if self.exact:
            return np.where(np.isnan(self.mean), np.nan, np.where(self.mean == reference, 1.0, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self.mean - reference) / (self.sd / np.sqrt(self.n))
        return 2.0 * _st.t.sf(np.abs(t), self.n - 1)

    def ci_half(self, confidence: float = 0.95) -> np.ndarray:
        """Half-width of the t-based CI of the band mean."""
        if self.exact:
            return np.zeros_like(self.mean)
        return _st.t.ppf(0.5 + confidence / 2, self.n - 1) * self.sd / np.sqrt(self.n)


def trial_curves(x: np.ndarray, outlier_sd: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, SD (ddof 1) and count over the trial axis (-2) of ``x`` (..., trials, bands), NaNs
    omitted; with ``outlier_sd``, values more than that many SD from the band mean are dropped
    first (as :func:`dipbalance.core.stats.drop_outliers`)."""
    v = np.asarray(x, dtype=float)
    if outlier_sd is not None:
        with np.errstate(invalid="ignore"):
            m = np.nanmean(v, axis=-2, keepdims=True)
            s = np.nanstd(v, axis=-2, ddof=1, keepdims=True)
            v = np.where(np.abs(v - m) > outlier_sd * s, np.nan, v)
    n = np.sum(np.isfinite(v), axis=-2).astype(float)
    if n.min(initial=np.inf) == v.shape[-2]:
        return v.mean(axis=-2), v.std(axis=-2, ddof=1), n
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.nanmean(v, axis=-2), np.nanstd(v, axis=-2, ddof=1), n


def set_generator(seed: int, key: str) -> np.random.Generator:
    """The bootstrap stream of one set (or of ``"appendix1"``): child ``crc32(key)`` of ``SeedSequence(seed)``."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(zlib.crc32(key.encode()),))
    return np.random.Generator(np.random.PCG64(ss))


def _resampled_curves(x: np.ndarray, n_boot: int, rng: np.random.Generator, outlier_sd, chunk: int = 256):
    """Mean, SD and count of ``n_boot`` resamples (with replacement) of the trial rows of ``x`` (n, nb)."""
    n = x.shape[0]
    idx = rng.integers(0, n, size=(n_boot, n))
    if outlier_sd is None and np.isfinite(x).all() and n > 1:
        # counts of each trial per replicate; sums as one matrix product (centred data: no cancellation)
        counts = np.bincount((np.arange(n_boot)[:, None] * n + idx).ravel(), minlength=n_boot * n)
        counts = counts.reshape(n_boot, n).astype(float)
        xc = x - x.mean(axis=0)
        mc = counts @ xc / n
        var = (counts @ (xc * xc) - n * mc * mc) / (n - 1)
        return mc + x.mean(axis=0), np.sqrt(np.maximum(var, 0.0)), np.full(mc.shape, float(n))
    parts = [trial_curves(x[idx[i : i + chunk]], outlier_sd) for i in range(0, n_boot, chunk)]
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))


@dataclass(frozen=True)
class Evidence:
    """Per-set band statistics with a replicate axis, and the study they come from."""

    kind: str  # "bootstrap" | "closed_form" | "replicates"
    size: int  # R, the number of rows
    study: Study
    curves: Mapping[str, Curves]  # pset id -> Curves
    single_ip: tuple[np.ndarray, np.ndarray] | None = None  # (f_hz (nf,), ip_m (R, k, nf)) of Appendix 1
    labels: tuple = ()

    @property
    def centers(self) -> np.ndarray:
        return self.study.centers

    @property
    def human(self) -> np.ndarray:
        return self.study.human

    def find(self, body: str, alpha: float, beta: float, sigma_r: float):
        """``(TrialSet, Curves)`` of one set, or None if it was not run (or failed)."""
        for s in self.study.sets:
            if s.matches(body, alpha, beta, sigma_r) and s.pset in self.curves:
                return s, self.curves[s.pset]
        return None

    def select(
        self, body: str, alpha: float | None = None, beta: float | None = None, sigma_r: float | None = None
    ) -> list:
        """``[(TrialSet, Curves), ...]`` of the body's sets matching the given values, in study order."""
        out = []
        for s in self.study.sets:
            if s.body_model != body or s.pset not in self.curves:
                continue
            wanted = ((alpha, s.alpha), (beta, s.beta), (sigma_r, s.sigma_r))
            if any(w is not None and not _same(v, w) for w, v in wanted):
                continue
            out.append((s, self.curves[s.pset]))
        return out

    def trials(self, psets: Sequence[str]) -> int | None:
        """Smallest trial count of the named sets (None if none)."""
        n = [s.n_trials for s in self.study.sets if s.pset in set(psets)]
        return min(n) if n else None


def _com(s: TrialSet) -> np.ndarray | None:
    return None if s.com_z_range is None else np.asarray([s.com_z_range], dtype=float)


def bootstrap_evidence(study: Study, n_boot: int = 2000, seed: int = 20211201) -> Evidence:
    """Row 0: the data as run; rows 1..``n_boot``: trials resampled with replacement, per set.

    The CoM-height range is not resampled (per-trial extremes are not stored):
    its ``com_z`` has one row. Appendix 1 has per-band means and standard
    errors only; its replicates are drawn from the normal approximation of the
    mean (``ip_m + ip_m_se * N(0, 1)``).
    """
    curves = {}
    for s in study.sets:
        x = np.asarray(s.ratio, dtype=float)
        if x.ndim != 2 or x.shape[0] == 0:
            continue
        m0, s0, n0 = trial_curves(x[None], study.outlier_sd)
        if n_boot > 0:
            mb, sb, nb = _resampled_curves(x, n_boot, set_generator(seed, s.pset), study.outlier_sd)
            m0, s0, n0 = np.vstack([m0, mb]), np.vstack([s0, sb]), np.vstack([n0, nb])
        curves[s.pset] = Curves(m0, s0, n0, com_z=_com(s))
    single = None
    if study.single is not None:
        sp = study.single
        z = set_generator(seed, "appendix1").standard_normal((n_boot,) + sp.ip_m.shape)
        single = (sp.f_hz, np.concatenate([sp.ip_m[None], sp.ip_m[None] + sp.ip_m_se[None] * z]))
    return Evidence("bootstrap", 1 + n_boot, study, curves, single)


def closed_form_evidence(study: Study) -> Evidence:
    """One row per set: the band-weighted closed-form curve, without sampling error."""
    curves = {}
    for s in study.sets:
        if s.closed_form is None:
            continue
        cf = np.asarray(s.closed_form, dtype=float)[None]
        com = None if not math.isfinite(s.com_height) else np.array([[s.com_height, s.com_height]])
        curves[s.pset] = Curves(cf, np.zeros_like(cf), np.full(cf.shape, np.inf), exact=True, com_z=com)
    single = None
    if study.single is not None:
        sp = study.single
        single = (sp.closed_form_f_hz, np.asarray(sp.closed_form_ip_m, dtype=float)[None, None])
    return Evidence("closed_form", 1, study, curves, single)


def replicate_evidence(study: Study, runs: Mapping[object, Sequence[TrialSet]]) -> Evidence:
    """One row per run (``runs``: label -> that run's sets); only sets present in every run are kept."""
    labels = tuple(runs)
    by_run = [{s.pset: s for s in runs[k]} for k in labels]
    common = [s for s in study.sets if all(s.pset in r for r in by_run)]
    curves = {}
    for s in common:
        stats = [trial_curves(np.asarray(r[s.pset].ratio, dtype=float)[None], study.outlier_sd) for r in by_run]
        m, sd, n = (np.vstack([st[k] for st in stats]) for k in range(3))
        coms = [r[s.pset].com_z_range for r in by_run]
        com = np.asarray(coms, dtype=float) if all(c is not None for c in coms) else None
        curves[s.pset] = Curves(m, sd, n, com_z=com)
    return Evidence("replicates", len(labels), study, curves, None, labels)
