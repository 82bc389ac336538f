"""Three-parameter fit (beta, sigma_r, omega) of the cross-weighted controller to recorded IP curves,
as the post-stroke study (Shiozawa, Sugimoto-Dimitrova, Gruben & Hogan, under review; code
rikasd/zIP_poststroke, ``search_params_bestfit.m``), with a local refinement and uncertainties.

Model: the double inverted pendulum of the group's body, LQR with ``Q = I4`` and
``R = alpha [[beta, omega], [omega, 1/beta]]`` (alpha = 1e6), motor noise ``diag(sigma_r^2, 1)``;
the IP ratio is the pointwise closed form at the band centres with the regression slope
``Re S(theta_F, CoP) / S(theta_F, theta_F)`` (:func:`dipbalance.fit.groups.pointwise_ip`, method
``regression``) divided by the group's CoM height (0.56 x mean height). The objective is the RMSE
over the 11 bands against the group's mean curve.

The source's grid (:data:`SOURCE_GRID`): beta in {0.01, 0.05, 0.1, 0.2, ..., 3.0} (32), sigma_r in
{0.01, 0.05, 0.1, 0.2, ..., 3.0, 5, 10, 15, 20} (36), omega in {-1.0, -0.9, ..., 1.0} (21):
24,192 cells. A cell whose ``R`` is not positive definite (smallest eigenvalue of ``R / alpha`` <=
1e-4; omega = +/-1 always) is invalid, with that reason. The grid is vectorised: one batched LQR
for every (beta, omega) (:func:`dipbalance.core.lqr.lqr_gains_batch`), one frequency response per
design, and every sigma_r from the same noise components (``S = sigma_r^2 A + B``).

Uncertainty of each parameter:

- profile: the smallest RMSE over the other two parameters at each grid value of one; the interval
  is where ``SSR_profile <= SSR_min (1 + F(0.95; 1, n - 3) / (n - 3))`` (the profile-likelihood
  interval of nonlinear least squares with ``n`` = 11 bins treated as independent, which they are
  not quite: an approximation);
- bootstrap over subjects: subjects drawn with replacement (all their records), the group curve
  rebuilt with its 3-SD exclusion, the grid argmin refitted; the 2.5-97.5 % percentiles.

A best cell on the edge of the grid (or next to its invalid region in omega) is flagged ``at_bound``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats
from scipy.optimize import minimize

from ..core.closed_form import noise_components
from ..core.lqr import lqr_gains_batch, state_weight
from ..core.model import BodyParams, linearize
from ..core.recordings import group_curve
from ..core.study import R_MIN_EIGENVALUE, r_definiteness
from .model import ip_from_noise_components, pointwise_weights
from .scoring import rmse

__all__ = [
    "FitGrid",
    "SOURCE_GRID",
    "GridCurves",
    "grid_curves",
    "grid_rmse",
    "refine",
    "profile_intervals",
    "bootstrap_subjects",
    "at_bound",
    "fit_curve",
    "paired_comparison",
    "effect_vs_reference",
    "PARAMS",
    "model_ratio",
]

PARAMS = ("beta", "sigma_r", "omega")


def _tenths(lo: int, hi: int) -> tuple:
    return tuple(round(0.1 * i, 10) for i in range(lo, hi + 1))


@dataclass(frozen=True)
class FitGrid:
    """Grid of the three-parameter fit (values in increasing order) and the fixed controller cost."""

    beta: tuple
    sigma_r: tuple
    omega: tuple
    alpha: float = 1e6

    @property
    def shape(self) -> tuple[int, int, int]:
        return len(self.beta), len(self.sigma_r), len(self.omega)

    def values(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name), dtype=float)


#: The post-stroke study's grid (24,192 cells).
SOURCE_GRID = FitGrid(
    beta=(0.01, 0.05, *_tenths(1, 30)),
    sigma_r=(0.01, 0.05, *_tenths(1, 30), 5.0, 10.0, 15.0, 20.0),
    omega=_tenths(-10, 10),
)


@dataclass(frozen=True)
class GridCurves:
    """The closed-form IP ratio of every grid cell.

    Attributes
    ----------
    grid : FitGrid
    f : ndarray, shape (n_f,)
    ratio : ndarray, shape (n_beta, n_sigma, n_omega, n_f)
        IP / CoM height; NaN in invalid cells.
    reason : ndarray of str, shape (n_beta, n_omega)
        Why a (beta, omega) design is invalid ("" where valid).
    """

    grid: FitGrid
    f: np.ndarray
    ratio: np.ndarray
    reason: np.ndarray


def _r_batch(alpha: float, beta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    R = np.empty(beta.shape + (2, 2))
    R[..., 0, 0], R[..., 1, 1] = beta, 1.0 / beta
    R[..., 0, 1] = R[..., 1, 0] = omega
    return alpha * R


def grid_curves(body: BodyParams, f_hz, com_height: float, grid: FitGrid = SOURCE_GRID, Q=None) -> GridCurves:
    """Closed-form IP ratio of every cell (module docstring), vectorised over the designs."""
    f = np.asarray(f_hz, dtype=float)
    bb, oo = np.meshgrid(grid.values("beta"), grid.values("omega"), indexing="ij")
    lam = r_definiteness(bb, oo)
    ok = (oo == 0) | (lam > R_MIN_EIGENVALUE)
    reason = np.where(ok, "", np.char.add("R not positive definite: min eig(R/alpha) = ", np.round(lam, 6).astype(str)))
    A, B = linearize(body)
    K = np.full(bb.shape + (2, 4), np.nan)
    K[ok] = lqr_gains_batch(A, B, state_weight(Q, 4), _r_batch(grid.alpha, bb[ok], oo[ok]))
    failed = ok & ~np.all(np.isfinite(K), axis=(-2, -1))
    reason = np.where(failed, "LQR: no stabilising solution", reason)
    w = pointwise_weights(f)
    ratio = np.full((len(grid.beta), len(grid.sigma_r), len(grid.omega), len(f)), np.nan)
    for i, j in zip(*np.nonzero(ok & ~failed)):
        Ac, Bc = noise_components(body, K[i, j], w)
        ratio[i, :, j] = ip_from_noise_components(Ac, Bc, grid.values("sigma_r"), "regression") / com_height
    return GridCurves(grid=grid, f=f, ratio=ratio, reason=reason)


def grid_rmse(curves: GridCurves, targets) -> np.ndarray:
    """RMSE of every cell against each target curve, shape ``(n_targets,) + grid.shape`` (or ``grid.shape``
    for one target; :func:`~dipbalance.fit.scoring.rmse` of a stack); NaN where invalid. Bins where a target
    is NaN are left out."""
    t = np.asarray(targets, dtype=float)
    out = rmse(curves.ratio, np.atleast_2d(t))
    return out[0] if t.ndim == 1 else out


def model_ratio(body, f, com_height, alpha, beta, sigma_r, omega, Q=None) -> np.ndarray:
    """The closed-form IP ratio of one design (module docstring) at the frequencies ``f`` (Hz)."""
    A, B = linearize(body)
    K = lqr_gains_batch(A, B, state_weight(Q, 4), _r_batch(alpha, np.array([beta]), np.array([omega])))[0]
    if not np.all(np.isfinite(K)):
        raise ValueError(f"no stabilising LQR for beta={beta!r}, omega={omega!r}")
    Ac, Bc = noise_components(body, K, pointwise_weights(f))
    return ip_from_noise_components(Ac, Bc, [sigma_r], "regression")[0] / com_height


def refine(body: BodyParams, f, com_height: float, target, start: dict, grid: FitGrid = SOURCE_GRID) -> dict:
    """Nelder-Mead from a grid cell in (log beta, log sigma_r, omega), bounded by the grid's box;
    an invalid ``R`` costs infinity. Returns the refined ``beta, sigma_r, omega, rmse``."""
    t = np.asarray(target, dtype=float)

    def cost(x):
        beta, sigma_r, omega = np.exp(x[0]), np.exp(x[1]), x[2]
        if omega != 0 and not r_definiteness(beta, omega) > R_MIN_EIGENVALUE:
            return np.inf
        try:
            r = model_ratio(body, f, com_height, grid.alpha, beta, sigma_r, omega)
        except (ValueError, np.linalg.LinAlgError):
            return np.inf
        return float(rmse(r, t))

    x0 = [np.log(start["beta"]), np.log(start["sigma_r"]), start["omega"]]
    bounds = [
        (np.log(grid.beta[0]), np.log(grid.beta[-1])),
        (np.log(grid.sigma_r[0]), np.log(grid.sigma_r[-1])),
        (grid.omega[0], grid.omega[-1]),
    ]
    res = minimize(cost, x0, method="Nelder-Mead", bounds=bounds, options={"xatol": 1e-4, "fatol": 1e-7})
    best = res.x if res.fun <= cost(x0) else np.asarray(x0)
    return {
        "beta": float(np.exp(best[0])),
        "sigma_r": float(np.exp(best[1])),
        "omega": float(best[2]),
        "rmse": float(min(res.fun, cost(x0))),
    }


def profile_intervals(rmse: np.ndarray, grid: FitGrid, n_bins: int, level: float = 0.95) -> dict:
    """Per parameter: its profile (min RMSE over the other two at each grid value) and the interval
    of grid values with ``SSR <= SSR_min (1 + F(level; 1, n - 3) / (n - 3))`` (module docstring)."""
    dof = n_bins - len(PARAMS)
    factor = 1.0 + stats.f.ppf(level, 1, dof) / dof
    smin = np.nanmin(rmse) ** 2
    out = {}
    for axis, name in enumerate(PARAMS):
        others = tuple(a for a in range(3) if a != axis)
        prof = np.fmin.reduce(rmse, axis=others)  # NaN only where every cell is invalid (omega = +/-1)
        inside = prof**2 <= smin * factor
        vals = grid.values(name)
        out[name] = {"profile": prof, "lo": float(vals[inside].min()), "hi": float(vals[inside].max())}
    return out


def _argmin_params(rmse: np.ndarray, grid: FitGrid) -> dict:
    i, j, k = np.unravel_index(np.nanargmin(rmse), rmse.shape)
    return {"beta": grid.beta[i], "sigma_r": grid.sigma_r[j], "omega": grid.omega[k], "rmse": float(rmse[i, j, k])}


def bootstrap_subjects(
    curves: GridCurves, records, subjects, rng: np.random.Generator, n_boot: int = 200
) -> np.ndarray:
    """Grid refits of the group curve of records resampled by subject (module docstring).

    Parameters
    ----------
    records : ndarray, shape (n_records, n_f)
        The group's per-record IP ratios (both legs of every trial for the controls).
    subjects : sequence, length n_records
        Each record's subject.

    Returns
    -------
    ndarray, shape (n_boot, 3)
        ``beta, sigma_r, omega`` of each replicate's best cell.
    """
    records = np.asarray(records, dtype=float)
    subjects = np.asarray(subjects)
    names = np.unique(subjects)
    rows = [np.flatnonzero(subjects == s) for s in names]
    targets = np.empty((n_boot, records.shape[1]))
    for b in range(n_boot):
        pick = rng.integers(0, len(names), len(names))
        targets[b] = group_curve(records[np.concatenate([rows[p] for p in pick])]).mean
    rmse = grid_rmse(curves, targets)
    out = np.empty((n_boot, 3))
    for b in range(n_boot):
        p = _argmin_params(rmse[b], curves.grid)
        out[b] = [p[k] for k in PARAMS]
    return out


def at_bound(best: dict, curves: GridCurves, refined: dict | None = None) -> list[str]:
    """Parameters whose best grid cell is on the grid's edge (for omega: the edge of its valid range
    at the best beta), or whose refined value is within 1 % of the box (log scale for beta, sigma_r)
    or has ``R`` within 10x of the positive-definiteness limit."""
    g = curves.grid
    flags = []
    for n in ("beta", "sigma_r"):
        lo, hi = np.log(getattr(g, n)[0]), np.log(getattr(g, n)[-1])
        near = refined is not None and min(np.log(refined[n]) - lo, hi - np.log(refined[n])) < 0.01 * (hi - lo)
        if best[n] in (getattr(g, n)[0], getattr(g, n)[-1]) or near:
            flags.append(n)
    i = g.beta.index(best["beta"])
    valid = [o for k, o in enumerate(g.omega) if curves.reason[i, k] == ""]
    edge = refined is not None and float(r_definiteness(refined["beta"], refined["omega"])) < 10 * R_MIN_EIGENVALUE
    if best["omega"] in (valid[0], valid[-1]) or edge:
        flags.append("omega")
    return flags


def fit_curve(
    curves: GridCurves,
    body: BodyParams,
    com_height: float,
    target,
    records=None,
    subjects=None,
    rng: np.random.Generator | None = None,
    n_boot: int = 200,
) -> dict:
    """Grid fit, refinement, profile intervals, bound flags and (with ``records``) the bootstrap over
    subjects of one curve; a flat dict (``*_grid``, ``*_lo``/``*_hi`` profile, ``*_boot_lo``/``*_boot_hi``)."""
    t = np.asarray(target, dtype=float)
    rmse = grid_rmse(curves, t)
    best = _argmin_params(rmse, curves.grid)
    out = {f"{k}_grid": v for k, v in best.items()}
    out.update(refine(body, curves.f, com_height, t, best, curves.grid))
    for name, prof in profile_intervals(rmse, curves.grid, int(np.isfinite(t).sum())).items():
        out[f"{name}_lo"], out[f"{name}_hi"] = prof["lo"], prof["hi"]
    out["at_bound"] = ",".join(at_bound(best, curves, out))
    if records is not None and len(np.unique(subjects)) > 1:
        boot = bootstrap_subjects(curves, records, subjects, rng or np.random.default_rng(0), n_boot)
        for k, name in enumerate(PARAMS):
            out[f"{name}_boot_lo"], out[f"{name}_boot_hi"] = (float(v) for v in np.percentile(boot[:, k], [2.5, 97.5]))
    return out


def _rank_biserial(d: np.ndarray) -> float:
    """Matched-pairs rank-biserial correlation ``(W+ - W-) / (W+ + W-)`` of the nonzero differences."""
    d = d[d != 0]
    if d.size == 0:
        return 0.0
    r = stats.rankdata(np.abs(d))
    return float((r[d > 0].sum() - r[d < 0].sum()) / r.sum())


def paired_comparison(a, b, rng: np.random.Generator, n_boot: int = 2000, level: float = 0.95) -> dict:
    """Within-person comparison of one parameter (e.g. paretic vs non-paretic leg of each subject).

    The two-sided Wilcoxon signed-rank test of ``a - b`` (``scipy.stats.wilcoxon``; zero differences
    dropped), its effect size the matched-pairs rank-biserial correlation, and percentile bootstrap
    intervals (pairs resampled) of the median difference and of the rank-biserial correlation.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = a - b
    w = stats.wilcoxon(a, b)
    idx = rng.integers(0, len(d), (n_boot, len(d)))
    med = np.median(d[idx], axis=1)
    rb = np.array([_rank_biserial(d[i]) for i in idx])
    q = [50 * (1 - level), 50 * (1 + level)]
    return {
        "n_pairs": len(d),
        "median_diff": float(np.median(d)),
        "median_diff_ci_lo": float(np.percentile(med, q[0])),
        "median_diff_ci_hi": float(np.percentile(med, q[1])),
        "wilcoxon_w": float(w.statistic),
        "wilcoxon_p": float(w.pvalue),
        "rank_biserial": _rank_biserial(d),
        "rank_biserial_ci_lo": float(np.percentile(rb, q[0])),
        "rank_biserial_ci_hi": float(np.percentile(rb, q[1])),
    }


def effect_vs_reference(x, y, alpha: float = 0.05) -> dict:
    """A group's parameter ``x`` against a reference group's ``y`` (e.g. a post-stroke leg vs controls).

    Hedges' g (the standardised mean difference with the small-sample factor
    ``J = 1 - 3 / (4 (n1 + n2) - 9)``) and its normal-approximation interval,
    ``SE = sqrt((n1 + n2) / (n1 n2) + g^2 / (2 (n1 + n2)))``; the probability of superiority
    ``P(x > y) + P(x = y) / 2`` (Mann-Whitney U / (n1 n2)) with the U test's p; and the power of the
    two-sided two-sample t test at ``alpha`` for an effect of the observed size with these group sizes
    (noncentral t, ``ncp = g sqrt(n1 n2 / (n1 + n2))``).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    n1, n2 = len(x), len(y)
    sp = np.sqrt(((n1 - 1) * x.var(ddof=1) + (n2 - 1) * y.var(ddof=1)) / (n1 + n2 - 2))
    g = (1 - 3 / (4 * (n1 + n2) - 9)) * (x.mean() - y.mean()) / sp
    se = np.sqrt((n1 + n2) / (n1 * n2) + g**2 / (2 * (n1 + n2)))
    z = stats.norm.ppf(1 - alpha / 2)
    df = n1 + n2 - 2
    tc = stats.t.ppf(1 - alpha / 2, df)
    ncp = g * np.sqrt(n1 * n2 / (n1 + n2))
    u = stats.mannwhitneyu(x, y, alternative="two-sided")
    return {
        "n": n1,
        "n_reference": n2,
        "hedges_g": float(g),
        "hedges_g_ci_lo": float(g - z * se),
        "hedges_g_ci_hi": float(g + z * se),
        "prob_superiority": float(u.statistic) / (n1 * n2),
        "mwu_p": float(u.pvalue),
        "power": float(stats.nct.sf(tc, df, ncp) + stats.nct.cdf(-tc, df, ncp)),
    }
