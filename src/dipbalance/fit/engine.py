"""The one fitting engine: a fit problem, its grid search, one refinement off the grid, the profile of the
objective, and refits of resampled curves.

- :class:`FitProblem` -- the curve model (body, controller, estimator layout, CoM height:
  :class:`~dipbalance.fit.model.CurveModel`), its grid (:class:`~dipbalance.fit.model.FitGrid`), the data
  curve or curves and their SE, and the objective (:class:`~dipbalance.fit.scoring.Scoring`).
- :func:`grid_search` -- the objective of every grid cell against every data curve at once (one closed
  form per design, one :func:`~dipbalance.fit.scoring.rmse` for all cells and curves); :class:`GridSearch`
  holds it and its optimum per curve (the first least cell in grid order).
- :func:`refine` -- the optimum off the grid from a grid cell, by one of two methods (:class:`Profile`:
  sigma_r profiled out, bounded scalar minimisation in log beta between the grid neighbours; :class:`Simplex`:
  Nelder-Mead over every parameter of the grid, in log beta and log sigma_r, within the grid's box).
- :func:`profile_interval` -- the profile of the objective in one parameter (its least value over the other
  parameters at each grid value) and the grid values it allows (:class:`Interval`: within a fraction of the
  minimum, or the F-test rule of nonlinear least squares).
- :func:`refit_replicates` -- the grid optimum of each of many resampled curves (a bootstrap), vectorised.
- :func:`grid_limits` -- the grid limits an optimum lies on (censored: the objective may fall beyond).

A new controller is a :class:`~dipbalance.fit.controller.Controller`; a new estimator a
:class:`~dipbalance.fit.model.Layout`; a new objective a :class:`~dipbalance.fit.scoring.Scoring`. The
profile is evaluated on the grid; a continuous profile (the objective re-minimised over the other
parameters at each value, by :func:`refine` with the parameter held) and a one-sided interval for an
optimum at a grid limit (``lo_at_limit`` / ``hi_at_limit`` of :func:`profile_interval`) take the same
problem.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats
from scipy.optimize import minimize, minimize_scalar

from .model import CurveModel, FitGrid, GridCurves
from .scoring import Scoring

__all__ = [
    "FitProblem",
    "GridSearch",
    "grid_search",
    "Profile",
    "Simplex",
    "refine",
    "Interval",
    "profile_interval",
    "refit_replicates",
    "grid_limits",
]


@dataclass(frozen=True, eq=False)
class FitProblem:
    """A fit of the curve model's parameters to data curves.

    Attributes
    ----------
    model : CurveModel
    grid : FitGrid
    curves : ndarray, shape (n_f,) or (n_curves, n_f)
        IP / CoM height at ``model.f`` (NaN: no value). One curve is scored directly, a stack by one
        matrix product (:func:`~dipbalance.fit.scoring.rmse`).
    scoring : Scoring
    se : ndarray, optional
        The curves' SE per bin (for ``inverse_variance`` weights).
    """

    model: CurveModel
    grid: FitGrid
    curves: np.ndarray
    scoring: Scoring
    se: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "curves", np.asarray(self.curves, dtype=float))

    @property
    def f(self) -> np.ndarray:
        return self.model.f

    def grid_curves(self) -> GridCurves:
        return self.model.curves(self.grid)

    def score(self, ratio, curve=None) -> np.ndarray:
        """The objective of model curves ``ratio`` (..., n_f) against ``curve`` (default: the problem's)."""
        return self.scoring.score(ratio, self.curves if curve is None else curve, self.f, self.se)

    def with_curves(self, curves, se=None) -> FitProblem:
        """The same model, grid and objective for other data curves."""
        return replace(self, curves=curves, se=se)


@dataclass(frozen=True, eq=False)
class GridSearch:
    """The objective over the grid: ``rmse`` of shape ``grid.shape`` (one curve) or
    ``(n_curves,) + grid.shape``; NaN in the cells of a design without a gain."""

    grid: FitGrid
    rmse: np.ndarray

    def index(self, i: int | None = None) -> tuple | None:
        """The least cell (first in grid order) of curve ``i`` (None: the one curve); None if none is finite."""
        e = self.rmse if i is None else self.rmse[i]
        if not np.any(np.isfinite(e)):
            return None
        return tuple(int(k) for k in np.unravel_index(int(np.nanargmin(e)), e.shape))

    def best(self, i: int | None = None) -> dict | None:
        """The least cell's parameters and ``rmse`` (see :meth:`index`)."""
        k = self.index(i)
        if k is None:
            return None
        e = self.rmse if i is None else self.rmse[i]
        return {**self.grid.point(k), "rmse": float(e[k])}


def grid_search(problem: FitProblem) -> GridSearch:
    """The objective of every cell of the problem's grid against its curve(s)."""
    return GridSearch(problem.grid, problem.score(problem.grid_curves().ratio))


# ============================================================================ refinement
@dataclass(frozen=True)
class Profile:
    """Refinement of (beta, sigma_r): ``min_sigma objective(beta, sigma)`` (a scan of ``n_sigma`` log-spaced
    sigma_r over the grid's range, then a bounded minimisation, ``sigma_xatol`` in log sigma_r, between the
    scan's neighbours of its least point) minimised in log beta between the grid neighbours of the start's
    beta (``beta_xatol``). ``guarded``: the scan's point is kept where the bounded minimum is not lower, and
    the start where the refined optimum is not lower. A grid of one beta keeps it, or with
    ``single_beta_span`` searches ``beta / span ... beta * span``."""

    n_sigma: int
    sigma_xatol: float
    beta_xatol: float
    guarded: bool
    single_beta_span: float | None = None


@dataclass(frozen=True)
class Simplex:
    """Refinement of every parameter of the grid at once: Nelder-Mead in (log beta, log sigma_r[, omega]) from
    the start, bounded by the grid's box (``xatol``, ``fatol``); a design without a gain costs infinity; the
    start is kept where the simplex ends no lower."""

    xatol: float
    fatol: float


def _profile_sigma(problem: FitProblem, curve, beta: float, ls: np.ndarray, m: Profile) -> tuple[float, float]:
    """The best sigma_r at ``beta`` and its objective (:class:`Profile`)."""
    r = problem.score(problem.model.ratio(beta, np.exp(ls)), curve)
    k = int(np.nanargmin(r))
    lo, hi = ls[max(k - 1, 0)], ls[min(k + 1, len(ls) - 1)]
    res = minimize_scalar(
        lambda x: float(problem.score(problem.model.ratio(beta, [math.exp(x)]), curve)[0]),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": m.sigma_xatol},
    )
    if m.guarded and not res.fun <= r[k]:
        return float(math.exp(ls[k])), float(r[k])
    return math.exp(res.x), float(res.fun)


def _refine_profile(problem: FitProblem, curve, start: Mapping, m: Profile) -> dict:
    s = problem.grid.values("sigma_r")
    ls = np.linspace(math.log(min(s)), math.log(max(s)), m.n_sigma)
    bs = np.unique(problem.grid.values("beta"))
    b0 = float(start["beta"])
    k = int(np.argmin(np.abs(bs - b0)))
    if len(bs) > 1:
        lo, hi = math.log(bs[max(k - 1, 0)]), math.log(bs[min(k + 1, len(bs) - 1)])
    elif m.single_beta_span is not None:
        lo, hi = math.log(b0 / m.single_beta_span), math.log(b0 * m.single_beta_span)
    else:
        lo = hi = math.log(bs[k])
    if lo == hi:
        beta = float(bs[k])
    else:
        res = minimize_scalar(
            lambda x: _profile_sigma(problem, curve, math.exp(x), ls, m)[1],
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": m.beta_xatol},
        )
        beta = math.exp(res.x)
    sigma, r = _profile_sigma(problem, curve, beta, ls, m)
    if m.guarded and not r < float(start["rmse"]):
        return {"beta": float(start["beta"]), "sigma_r": float(start["sigma_r"]), "rmse": float(start["rmse"])}
    return {"beta": float(beta), "sigma_r": float(sigma), "rmse": float(r)}


_LOG = {"beta": True, "sigma_r": True, "omega": False}


def _refine_simplex(problem: FitProblem, curve, start: Mapping, m: Simplex) -> dict:
    names, g = problem.grid.params, problem.grid

    def point(x) -> dict:
        return {n: (np.exp(v) if _LOG[n] else v) for n, v in zip(names, x)}

    def cost(x) -> float:
        p = point(x)
        try:
            if problem.model.components(p["beta"], p.get("omega", 0.0)) is None:
                return np.inf
            r = problem.model.ratio(p["beta"], [p["sigma_r"]], p.get("omega", 0.0))[0]
        except (ValueError, np.linalg.LinAlgError):
            return np.inf
        return float(problem.score(r, curve))

    x0 = [np.log(start[n]) if _LOG[n] else start[n] for n in names]
    lims = [(getattr(g, n)[0], getattr(g, n)[-1]) for n in names]
    bounds = [(np.log(a), np.log(b)) if _LOG[n] else (a, b) for n, (a, b) in zip(names, lims)]
    res = minimize(cost, x0, method="Nelder-Mead", bounds=bounds, options={"xatol": m.xatol, "fatol": m.fatol})
    best = res.x if res.fun <= cost(x0) else np.asarray(x0)
    return {**{n: float(v) for n, v in point(best).items()}, "rmse": float(min(res.fun, cost(x0)))}


def refine(problem: FitProblem, curve, start: Mapping, method: Profile | Simplex) -> dict:
    """The optimum off the grid of one data curve ``curve`` from ``start`` (a grid cell's parameters and, for
    a guarded :class:`Profile`, its ``rmse``): the parameters and ``rmse``."""
    if isinstance(method, Profile):
        return _refine_profile(problem, np.asarray(curve, dtype=float), start, method)
    return _refine_simplex(problem, np.asarray(curve, dtype=float), start, method)


# ============================================================================ profile and resampling
@dataclass(frozen=True)
class Interval:
    """Which grid values of a parameter the data allow, from its profile (the least objective over the other
    parameters at each value): ``rule="relative"``, an objective within ``rel`` of the minimum
    (``<= (1 + rel) min``); ``rule="f_test"``, the profile-likelihood interval of nonlinear least squares,
    ``SSR <= SSR_min (1 + F(level; 1, n - p) / (n - p))`` with ``n`` bins treated as independent and ``p``
    parameters."""

    rule: str
    rel: float = 0.05
    level: float = 0.95

    def inside(self, prof: np.ndarray, e_min: float, n_bins: int, n_params: int) -> np.ndarray:
        if self.rule == "relative":
            return prof <= (1 + self.rel) * e_min
        if self.rule == "f_test":
            dof = n_bins - n_params
            return prof**2 <= e_min**2 * (1.0 + stats.f.ppf(self.level, 1, dof) / dof)
        raise ValueError(f"interval rule {self.rule!r} is not 'relative' or 'f_test'")


def profile_interval(rmse: np.ndarray, grid: FitGrid, name: str, interval: Interval, n_bins: int = 0) -> dict:
    """The profile of one curve's grid objective ``rmse`` (``grid.shape``) in the parameter ``name`` and the
    interval of its grid values inside ``interval``: ``profile``, ``lo``, ``hi``, and ``lo_at_limit`` /
    ``hi_at_limit`` (the interval reaches the grid's limit: it is one-sided, the objective may stay low
    beyond). ``n_bins``: the bins scored (the F-test's ``n``)."""
    axis = grid.params.index(name)
    others = tuple(a for a in range(len(grid.params)) if a != axis)
    prof = np.fmin.reduce(rmse, axis=others)  # NaN only where every cell is invalid (omega = +/-1)
    inside = interval.inside(prof, np.nanmin(rmse), n_bins, len(grid.params))
    vals = grid.values(name)
    lo, hi = float(vals[inside].min()), float(vals[inside].max())
    return {"profile": prof, "lo": lo, "hi": hi, "lo_at_limit": lo == vals[0], "hi_at_limit": hi == vals[-1]}


def refit_replicates(problem: FitProblem, replicates) -> np.ndarray:
    """The grid optimum (:meth:`GridSearch.index`) of each resampled curve of ``replicates`` (``(n, n_f)``),
    all in one grid search: the parameters, shape ``(n, len(grid.params))``."""
    search = grid_search(problem.with_curves(np.atleast_2d(replicates)))
    return np.array(
        [[search.grid.point(search.index(i))[n] for n in problem.grid.params] for i in range(len(search.rmse))]
    )


def grid_limits(point: Mapping, grid: FitGrid, rtol: float = 1e-3) -> str:
    """Which grid limits of beta and sigma_r ``point`` lies on (``"beta_max,sigma_r_min"``; empty if none): an
    optimum there is censored (the objective may keep falling beyond the grid)."""
    out = []
    for name in ("beta", "sigma_r"):
        v, vals = point[name], getattr(grid, name)
        if v <= min(vals) * (1 + rtol):
            out.append(f"{name}_min")
        elif v >= max(vals) * (1 - rtol):
            out.append(f"{name}_max")
    return ",".join(out)
