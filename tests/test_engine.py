"""Tests of the fitting engine (dipbalance.fit.controller, .model, .engine): the controller is a parameter of
the curve model (the paper's LQR at omega = 0, the two Riccati solvers, the delayed loop at zero delay, a new
controller as one class), the grid search against a brute-force loop, both refinements against a known
off-grid optimum, the profile interval against its definition and the replicate refits against one search
per curve."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from dipbalance.core.closed_form import band_weights, ip_band_weighted, noise_components
from dipbalance.core.delay import Feedback
from dipbalance.core.ip import IPSettings
from dipbalance.core.lqr import design
from dipbalance.core.model import BodyParams
from dipbalance.fit.controller import LQR, Controller, DelayedLQR, LoopCache
from dipbalance.fit.engine import (
    FitProblem,
    Interval,
    Profile,
    Simplex,
    grid_limits,
    grid_search,
    optimum_bounds,
    profile_fit,
    profile_interval,
    refine,
    refit_replicates,
)
from dipbalance.fit.model import CurveModel, FitGrid, GridCurves, Layout
from dipbalance.fit.scoring import Scoring

FS = 1000.0
BANDS = IPSettings(f_min=0.5, f_max=5.9, f_step=0.6)
BODY = BodyParams()
GRID = FitGrid(np.geomspace(0.1, 2.0, 7), np.geomspace(0.3, 3.0, 6))
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def layout():
    return Layout.band_weighted(FS, BANDS)


@pytest.fixture(scope="module")
def model(layout):
    return CurveModel(BODY, LQR(1e6), layout)


# ----------------------------------------------------------------------------- the controller is a parameter
def test_lqr_at_omega_zero_is_the_papers_design_and_its_closed_form(model, layout):
    """omega = 0: the gain of eq. (7) (core.lqr.design) bit for bit, and the model's curve the band-weighted
    closed form of App. 4 (core.closed_form.ip_band_weighted) divided by the upright CoM height."""
    K, reason = LQR(1e6).gains(BODY, [0.3, 1.0], [0.0, 0.0])
    assert list(reason) == ["", ""]
    np.testing.assert_array_equal(K[0], design(BODY, 1e6, 0.3).K)
    np.testing.assert_array_equal(K[1], design(BODY, 1e6, 1.0).K)
    ref = ip_band_weighted(BODY, K[0], 0.9, FS, BANDS, weights=layout.weights) / BODY.com_height_upright
    np.testing.assert_array_equal(model.ratio(0.3, [0.9])[0], ref)


def test_the_two_riccati_solvers_agree_and_omega_is_the_cross_weight(layout):
    """The batch solver (Hamiltonian + Newton) against python-control's per design: the gains within the
    accuracy the batch test bounds (1e-4 of the largest gain, tests/test_fit_recordings.py), the curves to
    1e-5; with a cross-weight the riccati solver is core.lqr.design(omega=...) exactly."""
    b, o = np.array([0.2, 0.7, 1.6]), np.array([0.0, 0.5, -0.3])
    Kr, rr = LQR(1e6).gains(BODY, b, o)
    Kb, rb = LQR(1e6, solver="batch").gains(BODY, b, o)
    assert list(rr) == list(rb) == ["", "", ""]
    assert np.max(np.abs(Kr - Kb)) <= 1e-4 * np.max(np.abs(Kr))
    np.testing.assert_array_equal(Kr[1], design(BODY, 1e6, 0.7, omega=0.5).K)
    grid = FitGrid(b, (0.5, 1.5), o)
    ratio_r = CurveModel(BODY, LQR(1e6), layout).curves(grid).ratio
    ratio_b = CurveModel(BODY, LQR(1e6, solver="batch"), layout).curves(grid).ratio
    assert ratio_r.shape == (3, 2, 3, len(layout.f))
    np.testing.assert_allclose(ratio_b, ratio_r, rtol=1e-5)
    # the omega axis is the cross-weight: omega = 0.5 is not the same curve as omega = 0
    assert np.max(np.abs(ratio_r[1, :, 1] - ratio_r[1, :, 0])) > 1e-3


def test_a_design_without_a_gain_is_nan_or_raises(layout):
    """A cross-weight with R not positive definite has no gain: its cells are NaN with the reason, or a
    strict model raises naming it."""
    grid = FitGrid((0.3, 1.0), (0.9,), (0.0, 1.0))
    for solver in ("riccati", "batch"):
        c = CurveModel(BODY, LQR(1e6, solver=solver), layout, strict=False).curves(grid)
        assert (c.reason[:, 1] != "").all() and (c.reason[:, 0] == "").all()
        assert np.isnan(c.ratio[:, :, 1]).all() and np.isfinite(c.ratio[:, :, 0]).all()
        with pytest.raises(ValueError, match="positive definite"):
            CurveModel(BODY, LQR(1e6, solver=solver), layout).curves(grid)


def test_the_delayed_loop_at_zero_delay_is_the_undelayed_one(model, layout):
    """DelayedLQR with no delay and no sensory noise: the same gains, and the curves of the delayed formula
    at tau = 0 equal the undelayed ones to its rounding (16 n eps relative); a destabilising delay leaves the
    betas NaN, with the reason."""
    loops = LoopCache(BODY, 1e6, None, layout.weights, FS)
    delayed = CurveModel(BODY, DelayedLQR(loops, Feedback(0.0, fs=FS)), layout, strict=False)
    K, _ = delayed.controller.gains(BODY, [0.3], [0.0])
    np.testing.assert_array_equal(K[0], LQR(1e6).gains(BODY, [0.3], [0.0])[0][0])
    np.testing.assert_allclose(delayed.curves(GRID).ratio, model.curves(GRID).ratio, rtol=16 * 8 * EPS)
    late = CurveModel(BODY, DelayedLQR(loops, Feedback(0.1, fs=FS)), layout, strict=False).curves(GRID)
    assert np.isnan(late.ratio).all() and all("destabilises" in r for r in late.reason)


class FixedGain(Controller):
    """A controller that is one class: the same gain ``K`` for every design (no design parameter)."""

    alpha = float("nan")

    def __init__(self, K):
        self.K = np.asarray(K, dtype=float)

    def gains(self, body, beta, omega):
        n = np.size(beta)
        return np.broadcast_to(self.K, (n, 2, 4)).copy(), np.full(n, "", dtype=object)

    def components(self, body, K, weights, design):
        return noise_components(body, K, weights)


def test_a_new_controller_is_one_class(layout):
    """FixedGain plugs into the curve model and the engine: its curves are the closed form of its gain at
    every beta, and the fit of its own curve finds its sigma_r."""
    K = design(BODY, 1e4, 0.5).K
    m = CurveModel(BODY, FixedGain(K), layout)
    r = m.curves(GRID).ratio
    ref = ip_band_weighted(BODY, K, GRID.sigma_r[2], FS, BANDS, weights=layout.weights) / BODY.com_height_upright
    for i in range(len(GRID.beta)):
        np.testing.assert_array_equal(r[i, 2], ref)
    best = grid_search(FitProblem(m, GRID, ref, Scoring("all"))).best()
    assert best["sigma_r"] == GRID.sigma_r[2] and best["rmse"] == 0.0 and best["beta"] == GRID.beta[0]


# ----------------------------------------------------------------------------- grid search, refinement
def test_grid_search_is_the_brute_force_loop(model):
    """One curve: every cell's objective is the loop over cells to the rounding of a sum of n positive terms
    (n eps: the grid's sums run over a stack, the loop's over one row), and the optimum the loop's argmin; a
    stack of curves: the expansion, to its rounding (8 eps (mean m^2 + mean y^2) / mean square)."""
    rng = np.random.default_rng(4)
    f = model.f
    scoring = Scoring("from", f_min=1.0)
    y = model.ratio(0.4, [1.1])[0] * (1 + 0.02 * rng.standard_normal(len(f)))
    search = grid_search(FitProblem(model, GRID, y, scoring))
    loop = np.array([[scoring.score(model.ratio(b, [s])[0], y, f) for s in GRID.sigma_r] for b in GRID.beta])
    keep = f >= 1.0 - 1e-9
    np.testing.assert_allclose(search.rmse, loop, rtol=keep.sum() * EPS, atol=0)
    i, j = np.unravel_index(np.argmin(loop), loop.shape)
    best = search.best()
    assert (best["beta"], best["sigma_r"]) == (GRID.beta[i], GRID.sigma_r[j]) and best["rmse"] == search.rmse[i, j]
    Y = np.vstack([y, 1.1 * y])
    stack = grid_search(FitProblem(model, GRID, Y, scoring)).rmse
    R = model.curves(GRID).ratio[..., keep]
    for k, yk in enumerate(Y):
        direct = np.array([[scoring.score(model.ratio(b, [s])[0], yk, f) for s in GRID.sigma_r] for b in GRID.beta])
        tol = 8 * EPS * (np.mean(R**2, axis=-1) + np.mean(yk[keep] ** 2)) / direct**2
        assert np.all(np.abs(stack[k] ** 2 / direct**2 - 1) <= tol)


@pytest.mark.parametrize(
    "method",
    [Profile(n_sigma=49, sigma_xatol=1e-5, beta_xatol=1e-4, guarded=True), Simplex(xatol=1e-4, fatol=1e-7)],
    ids=["profile", "simplex"],
)
def test_both_refinements_find_an_off_grid_optimum(model, method):
    """The curve of (beta, sigma_r) = (0.27, 1.1), off the grid: each refinement from the grid optimum finds it
    to the tolerance it stops at (1e-4 in log beta; the simplex's 1e-4 box), and its objective is lower."""
    y = model.ratio(0.27, [1.1])[0]
    problem = FitProblem(model, GRID, y, Scoring("all"))
    start = grid_search(problem).best()
    best = refine(problem, y, start, method)
    assert best["beta"] == pytest.approx(0.27, rel=2e-3) and best["sigma_r"] == pytest.approx(1.1, rel=2e-3)
    assert best["rmse"] < 1e-3 < start["rmse"] and grid_limits(best, GRID) == ""


# ----------------------------------------------------------------------------- profile, replicates, limits
def test_profile_interval_is_the_set_of_cells_within_the_threshold():
    """Relative rule: the grid values of beta with some cell within (1 + rel) of the minimum; the F-test rule
    on SSR; an interval reaching the grid's limit is flagged (one-sided)."""
    rng = np.random.default_rng(5)
    E = 1.0 + rng.uniform(0, 1, GRID.shape)
    E[3, 2] = 0.9
    E[5, 4] = 0.93
    p = profile_interval(E, GRID, "beta", Interval("relative", rel=0.05))
    ib = np.nonzero((E <= 1.05 * 0.9).any(axis=1))[0]
    assert (p["lo"], p["hi"]) == (GRID.beta[ib.min()], GRID.beta[ib.max()]) == (GRID.beta[3], GRID.beta[5])
    assert not p["lo_at_limit"] and not p["hi_at_limit"]
    np.testing.assert_array_equal(p["profile"], E.min(axis=1))
    f = profile_interval(E, GRID, "sigma_r", Interval("f_test", level=0.95), n_bins=12)
    factor = 1 + 4.9646027437307145 / 10  # F(0.95; 1, 10) = 4.9646
    inside = (E.min(axis=0) ** 2) <= 0.81 * factor
    assert (f["lo"], f["hi"]) == (GRID.sigma_r[np.flatnonzero(inside)[0]], GRID.sigma_r[np.flatnonzero(inside)[-1]])
    wide = profile_interval(np.ones(GRID.shape), GRID, "beta", Interval("relative"))
    assert wide["lo_at_limit"] and wide["hi_at_limit"]


def test_refit_replicates_is_one_search_per_curve(model):
    rng = np.random.default_rng(6)
    base = model.ratio(0.5, [0.9])[0]
    reps = base * (1 + 0.05 * rng.standard_normal((9, len(base))))
    problem = FitProblem(model, GRID, base, Scoring("all"))
    got = refit_replicates(problem, reps)
    assert got.shape == (9, 2)
    for r, g in zip(reps, got):
        b = grid_search(problem.with_curves(r[None])).best(0)
        assert (b["beta"], b["sigma_r"]) == tuple(g)
    assert grid_limits({"beta": 2.0, "sigma_r": 0.3}, GRID) == "beta_max,sigma_r_min"
    assert math.isclose(GRID.point((1, 2))["sigma_r"], GRID.sigma_r[2]) and GRID.params == ("beta", "sigma_r")


def test_band_weights_of_the_layout_are_the_closed_forms():
    """Layout.band_weighted is the band-weighted layout of core.closed_form (the weights and the principal axis)."""
    lay = Layout.band_weighted(FS, BANDS)
    w = band_weights(FS, BANDS)
    np.testing.assert_array_equal(lay.weights.W, w.W)
    np.testing.assert_array_equal(lay.f, w.centers)
    assert lay.estimator == "bpf_pca"


# ----------------------------------------------------------------------------- the continuous profile interval
class _EdgeController:
    """A controller whose designs end at ``|omega| = limit`` for every beta."""

    def __init__(self, limit: float):
        self.limit = limit

    def omega_limit(self, beta: float) -> float:
        return self.limit

    def beta_interval(self, omega: float) -> tuple[float, float]:
        return (0.0, math.inf) if abs(omega) < self.limit else (1.0, 1.0)


class _LinearModel:
    """A curve model linear in the refinement's coordinates: ``ratio = c + X @ (log beta, log sigma_r[, omega])``,
    no design at ``|omega| >= limit``. Least squares in those coordinates is linear-Gaussian: the profile SSR of
    one parameter is ``SSR_min + (u - u_hat)^2 / V_jj`` (``V = (X'X)^-1``), so the F-test interval is the
    classical t interval ``u_hat -/+ t(0.975; n - p) s sqrt(V_jj)``, ``s^2 = SSR_min / (n - p)``."""

    def __init__(self, X: np.ndarray, c: float, limit: float = math.inf):
        self.X, self.c, self.controller = X, c, _EdgeController(limit)
        self.f = np.arange(1.0, len(X) + 1.0)

    def components(self, beta: float, omega: float = 0.0):
        return None if abs(omega) >= self.controller.limit else ()

    def ratio(self, beta: float, sigma_rs, omega: float = 0.0) -> np.ndarray:
        if self.components(beta, omega) is None:
            return np.full((np.size(sigma_rs), len(self.f)), np.nan)
        u = np.stack(np.broadcast_arrays(math.log(beta), np.log(np.atleast_1d(sigma_rs)), omega), axis=-1)
        return self.c + u[:, : self.X.shape[1]] @ self.X.T

    def curves(self, grid: FitGrid) -> GridCurves:
        cells = np.array(np.meshgrid(*(grid.values(n) for n in grid.params), indexing="ij")).reshape(
            len(grid.params), -1
        )
        r = np.array([self.ratio(p[0], [p[1]], p[2] if len(p) > 2 else 0.0)[0] for p in cells.T])
        return GridCurves(grid, self.f, r.reshape(grid.shape + (len(self.f),)), np.array([]))


LGRID = FitGrid(np.geomspace(0.05, 20.0, 9), np.geomspace(0.05, 20.0, 9), np.linspace(-0.9, 0.9, 7))
#: Tight enough that the profile's own error is far below the root finding's xatol.
LSIMPLEX = Simplex(xatol=1e-7, fatol=1e-13)


def _linear_case(theta, limit=math.inf, n=12, seed=7):
    rng = np.random.default_rng(seed)
    X = rng.normal(0.0, 1.0, (n, len(theta)))
    model = _LinearModel(X, 1.0, limit)
    y = 1.0 + X @ np.asarray(theta) + rng.normal(0.0, 0.05, n)
    grid = LGRID if len(theta) == 3 else FitGrid(LGRID.beta, LGRID.sigma_r)
    problem = FitProblem(model, grid, y[None], Scoring("all"))
    search = grid_search(problem)
    opt, intervals = profile_fit(problem, y, search.best(0), LSIMPLEX, Interval("f_test"), search.rmse[0], n)
    return X, y, opt, intervals


def _t_interval(X, y, j, fixed=None):
    """The classical t interval of coordinate ``j`` (``fixed``: coordinate ``j`` held at a bound ``(value, side)``,
    the interval against the constrained optimum's SSR; its other end by the same quadratic profile)."""
    n, p = X.shape
    theta, *_ = np.linalg.lstsq(X, y - 1.0, rcond=None)
    ssr = float(np.sum((y - 1.0 - X @ theta) ** 2))
    V = np.linalg.inv(X.T @ X)
    if fixed is None:
        h = stats.t.ppf(0.975, n - p) * math.sqrt(ssr / (n - p) * V[j, j])
        return theta[j] - h, theta[j] + h
    u_b, side = fixed
    ssr_b = ssr + (u_b - theta[j]) ** 2 / V[j, j]  # the constrained optimum: the profile at the bound
    h = math.sqrt((ssr_b * (1 + stats.f.ppf(0.95, 1, n - p) / (n - p)) - ssr) * V[j, j])
    return (theta[j] - h, u_b) if side > 0 else (u_b, theta[j] + h)


#: Each end to within Brent's xtol (the Simplex's xatol, in the coordinate) plus the held refinement's own error.
ENDS = 4 * LSIMPLEX.xatol


def _close(v: float, ref_coord: float, name: str) -> bool:
    """``v`` within :data:`ENDS` of the coordinate ``ref_coord`` (log beta, log sigma_r, omega)."""
    return abs((math.log(v) if name != "omega" else v) - ref_coord) <= ENDS


@pytest.mark.parametrize("theta", [(0.3, -0.2), (0.3, -0.2, 0.25)], ids=["two", "three"])
def test_continuous_profile_interval_is_the_t_interval_of_a_linear_gaussian_model(theta):
    """Interior optimum: each end the analytic t interval's, no end open, and the refined optimum inside."""
    X, y, opt, intervals = _linear_case(theta)
    for j, name in enumerate(("beta", "sigma_r", "omega")[: len(theta)]):
        lo, hi = _t_interval(X, y, j)
        p = intervals[name]
        assert _close(p["lo"], lo, name) and _close(p["hi"], hi, name), (name, p["lo"], p["hi"], lo, hi)
        assert p["lo_bound"] == p["hi_bound"] == "" and p["lo"] < opt[name] < p["hi"]


def test_an_optimum_at_a_grid_limit_gives_a_one_sided_interval():
    """log beta's least-squares value (log 40) lies beyond the grid's maximum 20: the optimum is at grid_max, the
    interval's upper end is 20 (open) and its lower end the quadratic profile's crossing of the constrained
    optimum's threshold."""
    X, y, opt, intervals = _linear_case((math.log(40.0), -0.2))
    problem = FitProblem(_LinearModel(X, 1.0), FitGrid(LGRID.beta, LGRID.sigma_r), y, Scoring("all"))
    assert optimum_bounds(problem, opt, LSIMPLEX.xatol) == {"beta": "grid_max", "sigma_r": ""}
    p = intervals["beta"]
    lo, _ = _t_interval(X, y, 0, fixed=(math.log(20.0), +1))
    assert (p["hi"], p["hi_bound"], p["lo_bound"]) == (20.0, "grid_max", "")
    assert _close(p["lo"], lo, "beta") and p["lo"] < opt["beta"] <= p["hi"]


def test_an_optimum_at_the_edge_of_the_valid_region_gives_a_one_sided_interval():
    """omega's least-squares value 0.8 lies beyond the controller's edge 0.5 (inside the grid's 0.9): the optimum
    is at valid_max, the interval's upper end the edge (open), its lower end the analytic crossing."""
    X, y, opt, intervals = _linear_case((0.3, -0.2, 0.8), limit=0.5)
    p = intervals["omega"]
    assert 0.5 - LSIMPLEX.xatol <= opt["omega"] < 0.5
    lo, _ = _t_interval(X, y, 2, fixed=(0.5, +1))
    assert (p["hi"], p["hi_bound"], p["lo_bound"]) == (0.5, "valid_max", "")
    assert _close(p["lo"], lo, "omega") and p["lo"] < opt["omega"] < p["hi"]


class _TwoWellModel(_LinearModel):
    """``ratio = c + X0 (u^2 - 1)^2 + 0.2 X1 u + X2 log sigma_r`` with ``u = log beta``: the data of ``u = 1``
    leave a second, higher local minimum near ``u = -1`` (the quartic term vanishes there, the linear one does
    not)."""

    def ratio(self, beta: float, sigma_rs, omega: float = 0.0) -> np.ndarray:
        u, s = math.log(beta), np.log(np.atleast_1d(sigma_rs))[:, None]
        return self.c + (u * u - 1) ** 2 * self.X[:, 0] + 0.2 * u * self.X[:, 1] + s * self.X[:, 2]


def test_a_refinement_in_a_local_minimum_is_restarted_from_the_profile_point_below_it():
    """From a start in the higher well the refinement alone stays there; the profile of sigma_r finds a point of
    the lower well below it, and profile_fit restarts from it: the optimum is the lower well's (u = 1 up to the
    noise), below the local one, and inside each of its intervals."""
    rng = np.random.default_rng(3)
    X = rng.normal(0.0, 1.0, (12, 3))
    model = _TwoWellModel(X, 1.0)
    y = model.ratio(math.e, [1.0])[0] + rng.normal(0.0, 0.01, 12)
    grid = FitGrid(LGRID.beta, LGRID.sigma_r)
    problem = FitProblem(model, grid, y[None], Scoring("all"))
    start = {"beta": math.exp(-1.0), "sigma_r": 1.0}
    local = refine(problem, y, start, LSIMPLEX)
    assert local["beta"] == pytest.approx(math.exp(-1.0), rel=0.2)
    rmse = grid_search(problem).rmse[0]
    opt, intervals = profile_fit(problem, y, start, LSIMPLEX, Interval("f_test"), rmse, 12)
    assert opt["beta"] == pytest.approx(math.e, rel=0.05) and opt["rmse"] < local["rmse"]
    for name in ("beta", "sigma_r"):
        assert intervals[name]["lo"] < opt[name] < intervals[name]["hi"]
