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
  Nelder-Mead over every parameter of the grid, in log beta and log sigma_r, within the grid's box, or over
  all but the ``hold`` parameters, within the valid region at the held values).
- :func:`profile_interval` -- the profile of the objective in one parameter (its least value over the other
  parameters at each value) and the values it allows (:class:`Interval`: within a fraction of the minimum, or
  the F-test rule of nonlinear least squares): the grid values, or with a :class:`ProfileRefit` a continuous
  interval (the objective re-minimised over the other parameters at each value, the ends found by root
  finding), each end a crossing of the threshold or a bound (an open end); :func:`optimum_bounds` -- the bound
  an optimum lies at (a grid limit, or the edge of omega's valid region, where the controller has no design).
- :func:`profile_fit` -- the refined optimum and the continuous interval of every parameter, the refinement
  restarted from any profile point below its optimum.
- :func:`refit_replicates` -- the grid optimum of each of many resampled curves (a bootstrap), vectorised.
- :func:`grid_limits` -- the grid limits an optimum lies on (censored: the objective may fall beyond).

A new controller is a :class:`~dipbalance.fit.controller.Controller`; a new estimator a
:class:`~dipbalance.fit.model.Layout`; a new objective a :class:`~dipbalance.fit.scoring.Scoring`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats
from scipy.optimize import brentq, minimize, minimize_scalar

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
    "ProfileRefit",
    "optimum_bounds",
    "profile_interval",
    "PROFILE_RESTARTS",
    "BelowOptimum",
    "profile_fit",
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


def _valid_box(problem: FitProblem, name: str, hold: Mapping) -> tuple[float, float]:
    """The range of the free parameter ``name`` inside the grid's box where the designs at the held parameters
    ``hold`` have a gain: omega within the controller's limit at a held beta, beta within its interval at a held
    omega (:meth:`~dipbalance.fit.controller.Controller.omega_limit`, ``beta_interval``); else the box."""
    vals = problem.grid.values(name)
    lo, hi = float(vals[0]), float(vals[-1])
    ctl = problem.model.controller
    if name == "omega" and "beta" in hold:
        lim = ctl.omega_limit(hold["beta"])
        return max(lo, -lim), min(hi, lim)
    if name == "beta" and "omega" in hold:
        a, b = ctl.beta_interval(hold["omega"])
        return max(lo, a), min(hi, b)
    return lo, hi


def _coord(name: str, v: float) -> float:
    """A parameter in the refinement's coordinate (log beta, log sigma_r, omega)."""
    return float(np.log(v)) if _LOG[name] else float(v)


def _value(name: str, x: float) -> float:
    """A parameter from the refinement's coordinate (:func:`_coord` inverted)."""
    return float(np.exp(x)) if _LOG[name] else float(x)


def _inside(x: float, lo: float, hi: float, delta: float) -> float:
    """``x`` if it lies in the open range ``(lo, hi)``, else the nearest point ``delta`` inside it (its middle
    if the range is narrower)."""
    if lo < x < hi:
        return x
    if hi - lo <= 2 * delta:
        return 0.5 * (lo + hi)
    return min(max(x, lo + delta), hi - delta)


#: How far inside the valid region a start outside it is moved, in the refinement's coordinate.
_START_INSIDE = 1e-9


def _refine_simplex(problem: FitProblem, curve, start: Mapping, m: Simplex, hold: Mapping) -> dict:
    g = problem.grid
    names = tuple(n for n in g.params if n not in hold)

    def point(x) -> dict:
        return {**hold, **{n: (np.exp(v) if _LOG[n] else v) for n, v in zip(names, x)}}

    def cost(x) -> float:
        p = point(x)
        try:
            if problem.model.components(p["beta"], p.get("omega", 0.0)) is None:
                return np.inf
            r = problem.model.ratio(p["beta"], [p["sigma_r"]], p.get("omega", 0.0))[0]
        except (ValueError, np.linalg.LinAlgError):
            return np.inf
        return float(problem.score(r, curve))

    bounds = [tuple(_coord(n, v) for v in _valid_box(problem, n, hold)) for n in names]
    x0 = [np.log(start[n]) if _LOG[n] else start[n] for n in names]
    if hold:
        x0 = [_inside(x, lo, hi, _START_INSIDE) for x, (lo, hi) in zip(x0, bounds)]
    res = minimize(cost, x0, method="Nelder-Mead", bounds=bounds, options={"xatol": m.xatol, "fatol": m.fatol})
    best = res.x if res.fun <= cost(x0) else np.asarray(x0)
    full = point(best)
    return {**{n: float(full[n]) for n in g.params}, "rmse": float(min(res.fun, cost(x0)))}


def refine(problem: FitProblem, curve, start: Mapping, method: Profile | Simplex, hold: Mapping | None = None) -> dict:
    """The optimum off the grid of one data curve ``curve`` from ``start`` (a grid cell's parameters and, for
    a guarded :class:`Profile`, its ``rmse``): the parameters and ``rmse``.

    ``hold`` (:class:`Simplex` only): parameters held at the given values, the others minimised (a point of the
    continuous profile, :func:`profile_interval`), within the grid's box and the valid region at the held
    values (a start outside it moved just inside)."""
    curve = np.asarray(curve, dtype=float)
    if isinstance(method, Profile):
        if hold:
            raise ValueError("refine: holding a parameter needs the Simplex refinement, not Profile")
        return _refine_profile(problem, curve, start, method)
    return _refine_simplex(problem, curve, start, method, dict(hold or {}))


# ============================================================================ profile and resampling
@dataclass(frozen=True)
class Interval:
    """Which values of a parameter the data allow, from its profile (the least objective over the other
    parameters at each value): ``rule="relative"``, an objective within ``rel`` of the minimum
    (``<= (1 + rel) min``); ``rule="f_test"``, the profile-likelihood interval of nonlinear least squares,
    ``SSR <= SSR_min (1 + F(level; 1, n - p) / (n - p))`` with ``n`` bins treated as independent and ``p``
    parameters."""

    rule: str
    rel: float = 0.05
    level: float = 0.95

    def threshold(self, e_min: float, n_bins: int, n_params: int) -> float:
        """The largest objective (an RMSE, the root of ``SSR / n``) inside the interval."""
        if self.rule == "relative":
            return (1 + self.rel) * e_min
        if self.rule == "f_test":
            dof = n_bins - n_params
            return e_min * math.sqrt(1.0 + stats.f.ppf(self.level, 1, dof) / dof)
        raise ValueError(f"interval rule {self.rule!r} is not 'relative' or 'f_test'")

    def inside(self, prof: np.ndarray, e_min: float, n_bins: int, n_params: int) -> np.ndarray:
        return prof <= self.threshold(e_min, n_bins, n_params)


@dataclass(frozen=True, eq=False)
class ProfileRefit:
    """What a continuous profile re-minimises (:func:`profile_interval`): the problem, its data curve, the
    refined optimum (its parameters and ``rmse``) and the :class:`Simplex` that holds one parameter.
    ``stop_below``: a profile point below the optimum's objective (by more than ``method.fatol``) stops the
    profile (:class:`BelowOptimum`, :func:`profile_fit`)."""

    problem: FitProblem
    curve: np.ndarray
    optimum: Mapping
    method: Simplex
    stop_below: bool = False

    def bounds(self) -> dict:
        """:func:`optimum_bounds` of the optimum, to the refinement's resolution ``method.xatol``."""
        return optimum_bounds(self.problem, self.optimum, self.method.xatol)


def optimum_bounds(problem: FitProblem, point: Mapping, tol: float) -> dict:
    """Which bound each parameter of ``point`` lies at, within ``tol`` in the refinement's coordinate (log beta,
    log sigma_r, omega): ``grid_min`` / ``grid_max`` (the grid's box), ``valid_min`` / ``valid_max`` (omega at
    the edge of its valid region at the point's beta, :meth:`~dipbalance.fit.controller.Controller.omega_limit`:
    for LQR, where ``R`` stops being positive definite), or ``""``. An optimum at a bound is censored: the
    objective may keep falling beyond it."""
    out = {}
    for n in problem.grid.params:
        c = _coord(n, point[n])
        out[n] = next((b for b, e in _edges(problem, n, point).items() if abs(_coord(n, e) - c) <= tol), "")
    return out


def _edges(problem: FitProblem, name: str, point: Mapping) -> dict:
    """The bounds of parameter ``name`` at ``point`` by name (:func:`optimum_bounds`) and their values."""
    vals = problem.grid.values(name)
    edges = {"grid_min": float(vals[0]), "grid_max": float(vals[-1])}
    if name == "omega":
        lim = problem.model.controller.omega_limit(point["beta"])
        edges |= {"valid_min": -lim, "valid_max": lim} if math.isfinite(lim) else {}
    return edges


def _limit(problem: FitProblem, name: str, side: int) -> tuple[float, str]:
    """The end of the range of ``name`` on ``side`` (-1 low, +1 high) at which some design has a gain: the grid's
    limit, or for omega the largest ``|omega|`` valid at some beta of the grid's box where that is nearer."""
    vals = problem.grid.values(name)
    end = float(vals[0] if side < 0 else vals[-1])
    if name != "omega":
        return end, "grid_min" if side < 0 else "grid_max"
    ctl = problem.model.controller
    b = problem.grid.values("beta")
    res = minimize_scalar(
        lambda x: -ctl.omega_limit(math.exp(x)), bounds=(math.log(b[0]), math.log(b[-1])), method="bounded"
    )
    lim = max(-res.fun, ctl.omega_limit(b[0]), ctl.omega_limit(b[-1]))
    if side * end < lim:
        return end, "grid_min" if side < 0 else "grid_max"
    return side * lim, "valid_min" if side < 0 else "valid_max"


def _grid_start(rmse: np.ndarray, grid: FitGrid, name: str, v: float) -> dict | None:
    """The least grid cell with ``name`` at ``v`` (None if ``v`` is no grid value or its slice has no cell)."""
    axis = grid.params.index(name)
    hit = np.flatnonzero(grid.values(name) == v)
    sub = np.take(rmse, hit[0], axis=axis) if hit.size else np.full(1, np.nan)
    if not np.any(np.isfinite(sub)):
        return None
    k = int(hit[0])
    j = list(np.unravel_index(int(np.nanargmin(sub)), sub.shape))
    j.insert(axis, k)
    return grid.point(tuple(j))


class BelowOptimum(Exception):
    """A profile point (``point``: its parameters and ``rmse``) below the optimum it was profiled from."""

    def __init__(self, point: dict):
        super().__init__(f"profile point {point} below the optimum")
        self.point = point


class _Profile:
    """The continuous profile of one parameter: at each value the objective re-minimised over the others
    (:func:`refine` with the parameter held) from the nearest point already evaluated (at first the optimum)
    and, at a grid value, also from the least grid cell there (so the profile is no higher than the grid's);
    the lower is kept."""

    def __init__(self, refit: ProfileRefit, rmse: np.ndarray, name: str):
        self.refit, self.rmse, self.name = refit, rmse, name
        self.done = {_coord(name, refit.optimum[name]): dict(refit.optimum)}

    def __call__(self, v: float) -> float:
        r, n = self.refit, self.name
        x = _coord(n, v)
        if x not in self.done:
            near = self.done[min(self.done, key=lambda y: abs(y - x))]
            starts = [near, _grid_start(self.rmse, r.problem.grid, n, v)]
            fits = [refine(r.problem, r.curve, s, r.method, {n: v}) for s in starts if s is not None]
            self.done[x] = min(fits, key=lambda f: f["rmse"])
            if r.stop_below and self.done[x]["rmse"] < r.optimum["rmse"] - r.method.fatol:
                raise BelowOptimum(self.done[x])
        return self.done[x]["rmse"]


def _crossing(profile: _Profile, x_in: float, x_out: float, thr: float) -> tuple[float, str]:
    """Where the profile crosses ``thr`` between the coordinates ``x_in`` (within) and ``x_out`` (beyond): Brent's
    method to the refinement's ``xatol`` (a point without a design, an infinite objective, counts as beyond);
    and the bounds the other parameters lie at in the profile's point nearest it within ``thr``
    (``"omega:valid_max"``; ``""`` for none): an end where such a bound stops the profile, not the data alone."""
    n, r = profile.name, profile.refit

    def g(x: float) -> float:
        return min(profile(_value(n, x)), 2 * thr) - thr

    root = brentq(g, x_in, x_out, xtol=r.method.xatol)
    inner = min((x for x, p in profile.done.items() if p["rmse"] <= thr), key=lambda x: abs(x - root))
    at = optimum_bounds(r.problem, profile.done[inner], r.method.xatol)
    return _value(n, root), ",".join(f"{k}:{b}" for k, b in at.items() if b and k != n)


def _profile_end(profile: _Profile, side: int, thr: float, prof: np.ndarray) -> tuple[float, str]:
    """The continuous interval's end on ``side`` against the threshold ``thr`` (``prof``: the grid profile) and,
    for an open end, the bound it stops at (:func:`profile_interval`)."""
    r, n = profile.refit, profile.name
    v0 = float(r.optimum[n])
    bound = r.bounds()[n]
    if bound and (bound.endswith("_min") == (side < 0)):
        return _edges(r.problem, n, r.optimum)[bound], bound
    limit, limit_name = _limit(r.problem, n, side)
    vals = r.problem.grid.values(n)
    out = [k for k in np.argsort(side * vals) if side * (vals[k] - v0) > 0 and side * (limit - vals[k]) > 0]
    within = [i for i, k in enumerate(out) if prof[k] <= thr]
    x_in = _coord(n, vals[out[within[-1]]]) if within else _coord(n, v0)
    lim_eval = limit - side * r.method.xatol if limit_name.startswith("valid") else limit
    for v in [*(float(vals[k]) for k in out[within[-1] + 1 if within else 0 :]), lim_eval]:
        if profile(v) > thr:
            return _crossing(profile, x_in, _coord(n, v), thr)
        x_in = _coord(n, v)
    return limit, limit_name


def profile_interval(
    rmse: np.ndarray, grid: FitGrid, name: str, interval: Interval, n_bins: int = 0, refit: ProfileRefit | None = None
) -> dict:
    """The profile of one curve's grid objective ``rmse`` (``grid.shape``) in the parameter ``name`` (its least
    value over the other parameters at each grid value) and the interval of the values it allows
    (``interval``; ``n_bins``: the bins scored, the F-test's ``n``): ``profile``, ``lo``, ``hi``, ``lo_bound`` /
    ``hi_bound`` (``""`` for a crossing of the threshold; the parameter's own bound, ``grid_max`` etc., for an
    open end, the objective may stay low beyond; ``"<other>:<bound>"`` for a crossing where the profile's point
    has another parameter at a bound, e.g. ``omega:valid_max``: that bound stops the profile there) and
    ``lo_at_limit`` / ``hi_at_limit`` (an end at the parameter's own bound).

    Without ``refit``, the interval is the span of the grid values whose profile is within ``interval`` of the
    grid's minimum. With ``refit`` (:class:`ProfileRefit`), it is continuous: the threshold is the refined
    optimum's, and on each side an optimum at a bound (:func:`optimum_bounds`) gives that bound as the end;
    otherwise the walk goes outward from the optimum and from the outermost grid value whose grid profile is
    within the threshold (the continuous profile is no higher there), evaluates the continuous profile at each
    further grid value and at the parameter's limit, and takes the crossing of the threshold between the last
    point within it and the first beyond it (Brent's method, to the refinement's ``xatol``), or the limit if
    none is beyond. The interval contains the refined optimum by construction."""
    axis = grid.params.index(name)
    others = tuple(a for a in range(len(grid.params)) if a != axis)
    prof = np.fmin.reduce(rmse, axis=others)  # NaN only where every cell is invalid (omega = +/-1)
    vals = grid.values(name)
    if refit is None:
        inside = interval.inside(prof, np.nanmin(rmse), n_bins, len(grid.params))
        lo, hi = float(vals[inside].min()), float(vals[inside].max())
        ends = [(lo, "grid_min" if lo == vals[0] else ""), (hi, "grid_max" if hi == vals[-1] else "")]
    else:
        thr = interval.threshold(float(refit.optimum["rmse"]), n_bins, len(grid.params))
        profile = _Profile(refit, rmse, name)
        ends = [_profile_end(profile, side, thr, prof) for side in (-1, 1)]
    (lo, lo_bound), (hi, hi_bound) = ends
    return {
        "profile": prof,
        "lo": float(lo),
        "hi": float(hi),
        "lo_bound": lo_bound,
        "hi_bound": hi_bound,
        "lo_at_limit": bool(lo_bound) and ":" not in lo_bound,
        "hi_at_limit": bool(hi_bound) and ":" not in hi_bound,
    }


#: At most this many restarts of the refinement from a profile point below its optimum (:func:`profile_fit`).
PROFILE_RESTARTS = 5


def profile_fit(
    problem: FitProblem, curve, start: Mapping, method: Simplex, interval: Interval, rmse: np.ndarray, n_bins: int
) -> tuple[dict, dict]:
    """The optimum of one data curve off the grid from the grid cell ``start`` (:func:`refine`) and the continuous
    profile interval of each parameter (:func:`profile_interval` with a :class:`ProfileRefit`; ``rmse``: the
    curve's grid objective, ``n_bins``: the bins scored).

    A profile point below the optimum's objective (by more than ``method.fatol``) shows that the refinement
    ended in a local minimum: the refinement restarts from that point and every parameter is profiled again
    (at most :data:`PROFILE_RESTARTS` times; the last pass profiles to the end), so that no profile point found
    lies below the optimum (unless the restarts ran out) and each interval, against that optimum's threshold,
    contains it. Returns the optimum (the parameters and ``rmse``) and the intervals by parameter."""
    curve = np.asarray(curve, dtype=float)
    opt = refine(problem, curve, start, method)
    restarts = 0
    while True:
        refit = ProfileRefit(problem, curve, opt, method, stop_below=restarts < PROFILE_RESTARTS)
        try:
            return opt, {
                n: profile_interval(rmse, problem.grid, n, interval, n_bins, refit) for n in problem.grid.params
            }
        except BelowOptimum as low:
            opt, restarts = refine(problem, curve, low.point, method), restarts + 1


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
