"""Tests of dipbalance.fit.recordings: the source's 24,192-cell grid, the vectorised closed form against the
one-design path (python-control's LQR), the RMSE identity against a direct computation, recovery of a
known cell, the bound flags, the profile intervals and the bootstrap over subjects, the speed goal, and on the
shipped post-stroke recordings: intervals that contain their optimum, a one-sided interval at the edge of omega's
valid region, and a profile end against brute-force re-minimisation."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from dipbalance.core.anthropometry import body_from_anthropometry
from dipbalance.core.lqr import design, lqr_gains_batch, r_matrix
from dipbalance.core.model import linearize
from dipbalance.core.recordings import RecordingSettings, group_curve
from dipbalance.core.study import omega_limit
from dipbalance.fit.engine import FitProblem, Interval, optimum_bounds, profile_interval
from dipbalance.fit.model import FitGrid, pointwise_ip
from dipbalance.fit.recordings import (
    INTERVAL,
    PARAMS,
    REFINEMENT,
    SCORING,
    SOURCE_GRID,
    GroupBody,
    bootstrap_subjects,
    effect_vs_reference,
    fit_curve,
    grid_curves,
    paired_comparison,
    recording_model,
)
from dipbalance.fit.scoring import rmse
from dipbalance.pipeline import recordings as stage
from dipbalance.recordings_io import CONTROLS_LEGS, POSTSTROKE_LEGS, RecordingGroup, RecordingSource

BODY = body_from_anthropometry(68.7, 1.61)
COM = 0.56 * 1.61
F = np.arange(1.0, 6.01, 0.5)


ELAPSED = {}


@pytest.fixture(scope="module")
def model():
    return recording_model(GroupBody(BODY, COM), 1e6, F)


@pytest.fixture(scope="module")
def curves():
    t0 = time.perf_counter()
    c = grid_curves(BODY, F, COM)
    ELAPSED["grid"] = time.perf_counter() - t0
    return c


def _problem(model, target):
    return FitProblem(model, SOURCE_GRID, np.asarray(target, dtype=float)[None], SCORING)


def test_source_grid_and_invalid_cells(curves):
    g = SOURCE_GRID
    assert g.shape == (32, 36, 21) and np.prod(g.shape) == 24192
    assert g.beta[:4] == (0.01, 0.05, 0.1, 0.2) and g.beta[-1] == 3.0
    assert g.sigma_r[-5:] == (3.0, 5.0, 10.0, 15.0, 20.0) and g.omega[0] == -1.0 and g.omega[10] == 0.0
    ko = curves.reason != ""
    assert ko[:, [0, -1]].all()  # omega = +/-1: R singular for every beta
    assert not ko[:, 10].any()  # omega = 0 always valid
    for i, b in enumerate(g.beta):
        for k, o in enumerate(g.omega):
            lam = np.linalg.eigvalsh([[b, o], [o, 1 / b]])[0]
            assert ko[i, k] == (o != 0 and lam <= 1e-4), (b, o)
    assert np.isnan(curves.ratio[ko[:, None, :].repeat(36, 1)]).all()
    assert np.isfinite(curves.ratio[~ko[:, None, :].repeat(36, 1)]).all()


def test_grid_speed_goal(curves):
    assert ELAPSED["grid"] < 20.0, ELAPSED  # the goal: <= 20 s per group on 2 cores


@pytest.mark.parametrize("beta,sigma_r,omega", [(0.3, 0.9, 0.0), (1.6, 0.9, 0.9), (0.05, 5.0, -0.5), (3.0, 0.01, 0.3)])
def test_vectorised_cells_match_single_design(curves, beta, sigma_r, omega):
    g = SOURCE_GRID
    i, j, k = g.beta.index(beta), g.sigma_r.index(sigma_r), g.omega.index(omega)
    K = design(BODY, 1e6, beta, omega=omega).K  # python-control's LQR, one design
    ref = pointwise_ip(BODY, K, F, sigma_r, "bpf_geom") / COM
    np.testing.assert_allclose(curves.ratio[i, j, k], ref, rtol=1e-5)


def test_batched_lqr_is_optimal():
    """The batched Hamiltonian + Newton gain is the Newton fixed point to 1e-10 and within scipy's own
    (larger) fixed-point error of scipy's direct Riccati solution."""
    A, B = linearize(BODY)
    Q = np.eye(4)
    Rs = np.array([r_matrix(1e6, b, o) for b, o in ((0.01, 0.0), (0.3, 0.5), (3.0, -0.9), (1.0, 0.3))])
    K = lqr_gains_batch(A, B, Q, Rs)
    for Ki, R in zip(K, Rs):
        P_K = solve_continuous_lyapunov((A - B @ Ki).T, -(Q + Ki.T @ R @ Ki))
        assert np.max(np.abs(np.linalg.solve(R, B.T @ P_K) - Ki)) / np.max(np.abs(Ki)) < 1e-10
        Kr = np.linalg.solve(R, B.T @ solve_continuous_are(A, B, Q, R))
        assert np.max(np.abs(Kr - Ki)) / np.max(np.abs(Ki)) < 1e-4


def test_rmse_identity_against_direct(curves):
    rng = np.random.default_rng(0)
    targets = 1.0 + 0.3 * rng.standard_normal((3, len(F)))
    targets[2, 4] = np.nan
    E = rmse(curves.ratio, targets)
    ok = np.argwhere(np.isfinite(curves.ratio).all(axis=-1))
    for i, j, k in ok[rng.choice(len(ok), 50, replace=False)]:
        for n in range(3):
            keep = np.isfinite(targets[n])
            d = curves.ratio[i, j, k][keep] - targets[n][keep]
            assert E[n, i, j, k] == pytest.approx(np.sqrt(np.mean(d**2)), rel=1e-8, abs=1e-10)
    assert np.isnan(E[:, :, :, 0]).all()


def test_recovers_known_cell_and_flags_bounds(model, curves):
    g = SOURCE_GRID
    i, j, k = g.beta.index(0.7), g.sigma_r.index(1.5), g.omega.index(-0.3)
    target = curves.ratio[i, j, k]
    res = fit_curve(_problem(model, target))
    assert (res["beta_grid"], res["sigma_r_grid"], res["omega_grid"]) == (0.7, 1.5, -0.3)
    assert res["rmse_grid"] < 1e-9 and res["rmse"] < 1e-6
    assert res["beta"] == pytest.approx(0.7, rel=1e-3) and res["omega"] == pytest.approx(-0.3, abs=1e-3)
    assert res["at_bound"] == ""
    assert res["beta_lo"] <= 0.7 <= res["beta_hi"] and res["omega_lo"] <= -0.3 <= res["omega_hi"]
    edge = fit_curve(_problem(model, curves.ratio[0, j, k]))
    assert edge["beta_grid"] == 0.01 and "beta" in edge["at_bound"]


def test_profile_interval_rule():
    grid = FitGrid(beta=(1.0, 2.0, 3.0), sigma_r=(1.0, 2.0), omega=(0.0, 0.1))
    rmse = np.full((3, 2, 2), 2.0)
    rmse[1, 0, 0] = 1.0  # the minimum: SSR 1
    rmse[2, 1, 1] = 1.2  # SSR 1.44 <= 1 + F(0.95; 1, 8)/8 = 1.665: inside
    rmse[0, 1, 0] = 1.3  # SSR 1.69 > 1.665: outside
    p = {name: profile_interval(rmse, grid, name, Interval("f_test", level=0.95), 11) for name in grid.params}
    assert (p["beta"]["lo"], p["beta"]["hi"]) == (2.0, 3.0)
    np.testing.assert_allclose(p["beta"]["profile"], [1.3, 1.0, 1.2])
    assert (p["omega"]["lo"], p["omega"]["hi"]) == (0.0, 0.1)


def test_bootstrap_over_subjects(model, curves):
    g = SOURCE_GRID
    base = curves.ratio[g.beta.index(0.7), g.sigma_r.index(1.5), g.omega.index(-0.3)]
    same = np.tile(base, (12, 1))
    problem = _problem(model, base)
    boot = bootstrap_subjects(problem, same, np.repeat(np.arange(6), 2), np.random.default_rng(1), 20)
    assert np.all(boot == [0.7, 1.5, -0.3])  # identical subjects: every replicate the same cell
    rng = np.random.default_rng(2)
    noisy = base * (1 + 0.15 * rng.standard_normal((12, 1)))  # subjects differ in scale
    boot = bootstrap_subjects(problem, noisy, np.arange(12), np.random.default_rng(3), 40)
    assert boot.std(axis=0).max() > 0
    edge = {"beta": 3.0, "sigma_r": 1.5, "omega": 0.0}
    assert optimum_bounds(problem, edge, REFINEMENT.xatol) == {"beta": "grid_max", "sigma_r": "", "omega": ""}


def test_paired_comparison_effect_size_by_hand():
    a = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    b = a - np.array([0.5, -1.0, 2.0, 3.0, 4.0, 0.0])  # differences 0.5, -1, 2, 3, 4, 0 (dropped)
    res = paired_comparison(a, b, np.random.default_rng(0), n_boot=500)
    # ranks of |d| = 0.5, 1, 2, 3, 4 -> 1..5; W- = 2 (the -1), W+ = 13: r = (13 - 2) / 15
    assert res["rank_biserial"] == pytest.approx(11 / 15)
    assert res["wilcoxon_w"] == 2.0 and res["median_diff"] == pytest.approx(1.25)
    assert res["median_diff_ci_lo"] <= res["median_diff"] <= res["median_diff_ci_hi"]
    up = paired_comparison(a + 1, a, np.random.default_rng(0), n_boot=50)
    assert up["rank_biserial"] == 1.0


def test_effect_vs_reference_power_against_monte_carlo():
    """The t test's power formula against the rejection rate of 4000 simulated studies (n = 12 vs 22,
    true standardised difference 1.0), within 4 binomial SE; Hedges' g against its definition."""
    rng = np.random.default_rng(5)
    x, y = rng.normal(1.0, 1.0, 12), rng.normal(0.0, 1.0, 22)
    res = effect_vs_reference(x, y)
    sp = np.sqrt((11 * x.var(ddof=1) + 21 * y.var(ddof=1)) / 32)
    assert res["hedges_g"] == pytest.approx((1 - 3 / (4 * 34 - 9)) * (x.mean() - y.mean()) / sp, rel=1e-12)
    assert res["hedges_g_ci_lo"] < res["hedges_g"] < res["hedges_g_ci_hi"]
    # power at g = 1 exactly: replace the samples by ones with that standardised difference
    x1 = (x - x.mean()) / x.std(ddof=1)
    y1 = (y - y.mean()) / y.std(ddof=1)
    p = effect_vs_reference(x1 + 1.0 / (1 - 3 / (4 * 34 - 9)), y1)["power"]
    sims = stats.ttest_ind(rng.normal(1.0, 1.0, (4000, 12)), rng.normal(0.0, 1.0, (4000, 22)), axis=1).pvalue
    rate = np.mean(sims < 0.05)
    assert abs(rate - p) < 4 * np.sqrt(p * (1 - p) / 4000), (rate, p)


# ----------------------------------------------------------------------------- the shipped post-stroke recordings
SHIPPED = Path(__file__).resolve().parents[1] / "config/recordings/poststroke"
SHIPPED_GROUPS = {
    "paretic": ("poststroke.csv", POSTSTROKE_LEGS, ("paretic",), (86.0, 1.69)),
    "controls": ("controls.csv", CONTROLS_LEGS, ("dominant", "non-dominant"), (68.7, 1.61)),
}


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    """Per group: the recording model of its body and its group curve (the source's estimator, 3-SD rule)."""
    out = {}
    for name, (manifest, columns, legs, (mass, height)) in SHIPPED_GROUPS.items():
        group = RecordingGroup(name, str(SHIPPED / manifest), RecordingSource("parquet", columns), legs, "error")
        df = stage.group_ip_trials(group, RecordingSettings(), tmp_path_factory.mktemp(name) / "ip.parquet")
        wide = df.pivot_table(index=["subject", "record", "leg"], columns="f_hz", values="ip_ratio", sort=True)
        body = GroupBody.from_config({"mass_kg": mass, "height_m": height}, None, 0.56)
        model, y = recording_model(body, 1e6, wide.columns.to_numpy(float)), group_curve(wide.to_numpy()).mean
        out[name] = (model, y, fit_curve(_problem(model, y)))
    return out


@pytest.mark.parametrize("name", list(SHIPPED_GROUPS))
def test_profile_intervals_contain_the_refined_optimum_on_the_poststroke_data(shipped, name):
    """Every interval contains its refined optimum (the grid interval of today's paretic beta, 1.2-2.4, excluded
    its 1.16), and the controls' omega, at the edge of its valid region, has a one-sided interval with the edge
    (minus omega_limit at the optimum's beta) as its lower end."""
    _, _, fit = shipped[name]
    for p in PARAMS:
        assert fit[f"{p}_lo"] <= fit[p] <= fit[f"{p}_hi"], (p, fit[f"{p}_lo"], fit[p], fit[f"{p}_hi"])
    if name == "controls":
        assert fit["omega_bound"] == fit["omega_lo_bound"] == "valid_min" and fit["at_bound"] == "omega"
        assert fit["omega_lo"] == -omega_limit(fit["beta"]) and fit["omega_hi_bound"] not in ("valid_max", "grid_max")
    else:
        assert fit["beta_lo"] < 1.2 and fit["at_bound"] == ""


def test_a_smooth_profile_end_is_where_brute_force_reaches_the_threshold(shipped):
    """The paretic beta interval's lower end: the RMSE re-minimised by brute force over a fine grid of
    (sigma_r, omega) in the same box at that beta is not below the F-test threshold (the held refinement missed
    no lower point; 1e-9: rounding) and exceeds it by no more than the grid's own error, an eighth of the second
    difference along each axis on which the grid's optimum is interior (a box limit is a grid value)."""
    model, y, fit = shipped["paretic"]
    assert "valid" not in fit["beta_lo_bound"]  # away from omega's valid edge, which no grid resolves
    b = fit["beta_lo"]
    thr = INTERVAL.threshold(fit["rmse"], len(y), 3)
    lim = float(omega_limit(b))
    sig, om = np.geomspace(0.01, 20.0, 1601), np.linspace(-lim, lim, 803)[1:-1]
    E = rmse(model.curves(FitGrid(beta=(b,), sigma_r=tuple(sig), omega=tuple(om))).ratio, y)[0]
    j, k = np.unravel_index(np.nanargmin(E), E.shape)
    curv = 0.0  # a quadratic's grid minimum misses its minimum by at most an eighth of the second difference
    if 0 < j < E.shape[0] - 1:
        curv += abs(E[j - 1, k] - 2 * E[j, k] + E[j + 1, k])
    if 0 < k < E.shape[1] - 1:
        curv += abs(E[j, k - 1] - 2 * E[j, k] + E[j, k + 1])
    assert thr * (1 - 1e-9) <= E[j, k] <= thr + curv / 8 + 1e-9, (E[j, k], thr, curv)
