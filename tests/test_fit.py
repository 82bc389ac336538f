"""Tests of dipbalance.fit (grid, sensitivity), dipbalance.pipeline.fit and
dipbalance.plots.fit: the fast (beta, sigma_r) grid
against the independent per-set closed form, the paper's two-step procedure on a
planted grid, the sensitivity analysis (zero perturbation, parameters that cannot
matter, and the sign of the inertial high-frequency limit) and the figure files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import AUTHORS_M0, TABLE1
from fit_helpers import sensitivity_table
from human_reference import COMPARISON as COMP

from dipbalance.core.closed_form import band_weights, ip_band_weighted
from dipbalance.core.ip import IPSettings
from dipbalance.core.lqr import design
from dipbalance.core.model import body_from_config
from dipbalance.fit import grid as fit
from dipbalance.fit import sensitivity as sens_mod
from dipbalance.fit.controller import LQR
from dipbalance.fit.grid import GridFitSettings
from dipbalance.fit.model import CurveModel, FitGrid, Layout, ModelSettings
from dipbalance.fit.scoring import Scoring
from dipbalance.fit.sensitivity import SensitivitySettings
from dipbalance.io import read_human_curve
from dipbalance.pipeline.figures import render_heat_map, render_tornado
from dipbalance.pipeline.fit import run_fit_grid, run_sensitivity
from dipbalance.pipeline.job import Job
from dipbalance.plots import fit as fitplots
from dipbalance.plots.style import save_figure

ROOT = Path(__file__).resolve().parents[1]
FS = 1000.0
SETTINGS = IPSettings()
HUMAN_CSV = ROOT / "config" / "human" / "boehm2019_young.csv"
MODEL = ModelSettings(FS, SETTINGS, None, None)
SCORING = Scoring("from_f_min", f_min=1.1)


def _settings(betas, sigmas, refine=False) -> GridFitSettings:
    return GridFitSettings(1e6, FitGrid(betas, sigmas), SCORING, 1.0, refine)


def _problem(body, betas, sigmas, human, weights):
    return fit.body_problem(body, MODEL, _settings(betas, sigmas), human, Layout(weights, "bpf_pca"))


def _sensitivity(body, human, sigma_r, rel, refit_grid=None):
    grid = refit_grid or ([0.3], [0.9])
    settings = SensitivitySettings(rel, 0.3, sigma_r, _settings(*grid), refit_grid is not None)
    return sens_mod.sensitivity(body, MODEL, human, COMP, settings)


@pytest.fixture(scope="module")
def table1():
    return body_from_config("table1", TABLE1)


@pytest.fixture(scope="module")
def authors():
    return body_from_config("authors_code", {**TABLE1, "mass_matrix_upright": AUTHORS_M0})


@pytest.fixture(scope="module")
def human():
    df = pd.read_csv(HUMAN_CSV, comment="#")
    np.testing.assert_allclose(df["f_center_hz"], SETTINGS.centers(), atol=1e-9)
    v = read_human_curve(HUMAN_CSV, SETTINGS.centers())
    np.testing.assert_array_equal(v, df["ip_ratio"].to_numpy(float))
    return v


@pytest.fixture(scope="module")
def weights():
    return band_weights(FS, SETTINGS)


# ---------------------------------------------------------------------------- the grid
@pytest.mark.parametrize("which", ["table1", "authors"])
def test_grid_equals_ip_band_weighted(which, request, weights):
    """Every grid point equals closed_form.ip_band_weighted (per-set K from lqr.design,
    co-spectrum with diag(sigma_r^2, 1) on each band's own grid) to 1e-9 relative."""
    body = request.getfixturevalue(which)
    betas, sigmas = [0.2, 1.0], [0.0, 0.9, math.inf]
    G = (
        CurveModel(body, LQR(1e6), Layout(weights, "bpf_pca")).curves(FitGrid(betas, sigmas)).ratio
        * body.com_height_upright
    )
    assert G.shape == (2, 3, len(SETTINGS.centers()))
    for i, j in [(0, 1), (1, 0), (1, 2)]:
        ref = ip_band_weighted(body, design(body, 1e6, betas[i]).K, sigmas[j], FS, SETTINGS)
        np.testing.assert_allclose(G[i, j], ref, rtol=1e-9, atol=0)


def test_grid_equals_ip_band_weighted_unaligned_grid(table1):
    """Band grids that do not share one lattice (df = 0.003 Hz) use the concatenated grids."""
    st = IPSettings(f_min=1.0, f_max=3.0, f_step=0.5, bandwidth=0.3)
    w = band_weights(FS, st, df=0.003, f_span=1.0)
    assert w.f.size == sum(np.arange(max(0.003, fc - 1.0), fc + 1.0, 0.003).size for fc in st.centers())
    m = CurveModel(table1, LQR(1e4, (2.0, 1.0, 1.0, 1.0)), Layout(w, "bpf_pca"))
    K = design(table1, 1e4, 0.5, [2.0, 1.0, 1.0, 1.0]).K
    ref = ip_band_weighted(table1, K, 1.3, FS, st, weights=band_weights(FS, st, df=0.003, f_span=1.0))
    np.testing.assert_allclose(m.ratio(0.5, [1.3])[0] * table1.com_height_upright, ref, rtol=1e-9, atol=0)


def test_grid_values():
    np.testing.assert_array_equal(fit.grid_values([0.9, 0.3, 0.3, 1.0]), [0.3, 0.9, 1.0])
    v = fit.grid_values({"min": 0.1, "max": 2.0, "n": 9, "include": [0.3, 1.0]})
    assert v[0] == 0.1 and v[-1] == 2.0 and 0.3 in v and 1.0 in v
    assert all(float(format(x, "g")) == x and len(format(x, "g").replace("0.", "")) <= 4 for x in v)
    with pytest.raises(ValueError, match="> 0"):
        fit.grid_values([0.0, 1.0])


# ---------------------------------------------------------------------------- optima
def _synthetic_grid(betas, sigmas, sigma_star, beta_star, rmse_min):
    """diff_high = log(sigma / sigma_star(beta)), diff_low = log(beta / beta_star(sigma))."""
    rows = []
    for b in betas:
        for s in sigmas:
            rows.append(
                {
                    "body_model": "syn",
                    "alpha": 1e6,
                    "beta": b,
                    "sigma_r": s,
                    "diff_high_mean": math.log(s / sigma_star(b)),
                    "diff_low_mean": math.log(b / beta_star(s)),
                    "rmse": 0.05 + abs(math.log(b / rmse_min[0])) + abs(math.log(s / rmse_min[1])),
                }
            )
    return pd.DataFrame(rows)


def test_paper_procedure_finds_planted_optimum():
    betas = [0.1, 0.2, 0.3, 0.5, 0.9, 1.2, 2.0]  # no beta = 1: step 1 uses 0.9 (nearest on a log scale)
    sigmas = [0.5, 0.7, 0.9, 1.2, 2.0]
    # step 1: at beta = 0.9, sigma 0.9 fits the high band; elsewhere the fit would want other sigmas (decoys)
    sstar = {0.9: 0.91, 0.3: 2.0}
    g = _synthetic_grid(betas, sigmas, lambda b: sstar.get(b, 0.5), lambda s: 0.31 if s == 0.9 else 2.0, (0.5, 1.2))
    op = fit.optimum_paper_procedure(g)
    assert (op["beta"], op["sigma_r"]) == (0.3, 0.9)
    assert op["step1_beta"] == 0.9 and op["procedure"] == "paper"
    assert isinstance(op["beta"], float) and isinstance(op["rmse"], float)
    orm = fit.optimum_rmse(g)
    assert (orm["beta"], orm["sigma_r"]) == (0.5, 1.2)
    # iterated: alternates until a fixed point (here sigma follows beta: sigma* = 3 beta)
    g2 = _synthetic_grid(betas, sigmas, lambda b: 3.0 * b, lambda s: 0.3 if s >= 0.9 else 0.2, (0.5, 1.2))
    it = fit.optimum_paper_procedure(g2, iterate=True)
    assert it["converged"] and it["iterations"] >= 2
    assert (it["beta"], it["sigma_r"]) == (0.3, 0.9)


def test_refined_procedure_solves_both_steps(authors, human, weights):
    """Off the grid: step 2 scans the 8 grid betas 0.1-2 and step 1 the grid's sigma_r range 0.3-3."""
    scan = _problem(authors, np.geomspace(0.1, 2.0, 8), [0.3, 3.0], human, weights)
    rp = fit.refine_paper_procedure(scan, COMP)
    assert rp["step1_root"] and rp["step2_root"]
    r1 = scan.model.ratio(1.0, [rp["sigma_r"]])[0]
    assert abs(fit.curve_metrics(r1, scan, COMP)["diff_high_mean"]) < 1e-5
    assert abs(rp["diff_low_mean"]) < 1e-3
    g = fit.fit_grid(_problem(authors, [0.2, 0.25, 0.3], [0.7, 0.8, 0.9], human, weights), COMP)
    orm = fit.optimum_rmse(g)
    rr = fit.refine_rmse(_problem(authors, [0.2, 0.25, 0.3], [0.3, 3.0], human, weights), COMP, orm)
    assert rr["rmse"] <= orm["rmse"] + 1e-12


def test_fit_grid_columns_and_metrics(table1, human, weights):
    problem = _problem(table1, [0.3], [0.9, 1.2], human, weights)
    g = fit.fit_grid(problem, COMP)
    assert list(g.columns) == fit.GRID_COLUMNS and len(g) == 2
    assert g["pset"].iloc[0] == "table1/alpha=1e+06_beta=0.3_sigma_r=0.9"
    r = problem.model.ratio(0.3, [0.9])[0]
    c = weights.centers
    d = r - human
    assert g["diff_low_mean"].iloc[0] == pytest.approx(d[(c > 1.2 + 1e-9) & (c < 2.6 - 1e-9)].mean(), rel=1e-12)
    assert g["diff_high_mean"].iloc[0] == pytest.approx(d[(c > 3.0 + 1e-9) & (c < 8.0 - 1e-9)].mean(), rel=1e-12)
    assert g["rmse"].iloc[0] == pytest.approx(np.sqrt(np.mean(d[c >= 1.1 - 1e-9] ** 2)), rel=1e-12)
    assert g["asymptote"].iloc[0] == pytest.approx(r[(c > 3.0 + 1e-9) & (c < 8.0 - 1e-9)].mean(), rel=1e-12)
    # more ankle noise raises the high-frequency IP (Fig. 5c)
    assert g["asymptote"].iloc[1] > g["asymptote"].iloc[0]


# ---------------------------------------------------------------------------- sensitivity
def test_sensitivity_zero_perturbation(table1, authors, human):
    s = _sensitivity(table1, human, 0.9, 0.0, ([0.3, 1.0], [0.9, 1.2]))
    assert len(s) == 16 and set(s["parameter"]) == set(sens_mod.TABLE1_PARAMETERS) and set(s["sign"]) == {1, -1}
    assert (s["d_crossing"] == 0).all() and (s["d_asymptote"] == 0).all()
    assert (s["value"] == s["base_value"]).all()
    for k in ("refit_paper_beta", "refit_paper_sigma_r", "refit_rmse_beta", "refit_rmse_sigma_r"):
        assert (s[k] == s[f"base_{k}"]).all()
    s2 = _sensitivity(authors, human, 0.9, 0.0)
    assert len(s2) == 22 and set(sens_mod.THETA_PARAMETERS) <= set(s2["parameter"])
    assert (s2["d_crossing"] == 0).all() and (s2["d_asymptote"] == 0).all()


def _inertial_limit_ip(P, theta):
    """High-frequency IP with ankle noise only, written from Appendix 2/4 afresh.

    At high frequency the feedback is negligible and ``ddq = M(0)^-1 [w1, 0]``;
    ``y2 = tau1 = w1`` and ``y1 = -F_x = m (j11 ddq1 + j12 ddq2)`` with
    ``j11 = M1 c1 + M2 (l1 + c2)``, ``j12 = M2 c2``, so ``IP = y2 / y1 =
    det M / (m (j11 t3 - j12 (t3 + t2)))``; ``j1`` (or ``theta1``) enters
    only through ``det M = (t1 + 2 t2) t3 - (t3 + t2)^2``, which grows with
    ``t1``: the IP rises with link-1 inertia.
    """
    m = P["m1"] + P["m2"]
    M1, M2 = P["m1"] / m, P["m2"] / m
    t1, t2, t3 = theta
    det = (t1 + 2 * t2) * t3 - (t3 + t2) ** 2
    return det / (m * ((M1 * P["c1"] + M2 * (P["l1"] + P["c2"])) * t3 - M2 * P["c2"] * (t3 + t2)))


def test_sensitivity_sign_of_inertial_limit(table1, authors, human):
    """Ankle noise only: more link-1 inertia raises the 3-8 Hz asymptote (see _inertial_limit_ip);
    parameters that do not enter the model (l2; j1, j2 under an inertia override) change nothing."""
    P = TABLE1
    j1p = P["j1"] + P["m1"] * P["c1"] ** 2
    j2p = P["j2"] + P["m2"] * P["c2"] ** 2
    th = (j1p + j2p + P["m2"] * P["l1"] ** 2, P["m2"] * P["l1"] * P["c2"], j2p)
    h = (P["m1"] * P["c1"] + P["m2"] * (P["l1"] + P["c2"])) / (P["m1"] + P["m2"])
    lim = _inertial_limit_ip(P, th) / h
    th_up = (th[0] + 0.02 * P["j1"], th[1], th[2])
    assert _inertial_limit_ip(P, th_up) > _inertial_limit_ip(P, th)

    s = _sensitivity(table1, human, math.inf, 0.02)
    r = s.set_index(["parameter", "sign"])
    assert r.loc[("j1", 1), "d_asymptote"] > 0 > r.loc[("j1", -1), "d_asymptote"]
    assert r.loc[("l2", 1), "d_asymptote"] == 0 and r.loc[("l2", -1), "d_crossing"] == 0
    assert abs(r.loc[("j1", 1), "base_asymptote"] / lim - 1) < 0.05  # 3-8 Hz is close to the inertial limit

    s2 = _sensitivity(authors, human, math.inf, 0.02)
    r2 = s2.set_index(["parameter", "sign"])
    assert r2.loc[("theta1", 1), "d_asymptote"] > 0 > r2.loc[("theta1", -1), "d_asymptote"]
    for p in ("j1", "j2", "l2"):
        assert (r2.loc[p, ["d_asymptote", "d_crossing"]].to_numpy() == 0).all()


# ---------------------------------------------------------------------------- rule scripts, stages, figures
def test_fit_stages_and_figures(tmp_path):
    analysis = {"f_min": 0.5, "f_max": 7.9, "f_step": 0.2, "bandwidth": 0.2, "filter_order": 2, "window": "hamming"}
    fit_cfg = {
        "alpha": 1.0e6,
        "beta": [0.2, 0.3, 1.0],
        "sigma_r": [0.7, 0.9, 1.2],
        "rmse_f_min": 1.1,
        "scoring": "from_f_min",
        "beta_ref": 1.0,
        "refine": False,
        "sensitivity_rel": 0.02,
        "refit_beta": [0.3],
        "refit_sigma_r": [0.9],
    }
    grids, optima, sens = [], [], []
    for name, spec in (("table1", TABLE1), ("authors_code", {**TABLE1, "mass_matrix_upright": AUTHORS_M0})):
        p = {  # the rules' params: the config sections their stages read, and the body
            "body_spec": spec,
            "fit": fit_cfg,
            "analysis": analysis,
            "comparison": COMP,
            "simulation": {"fs": FS},
            "controller": {"Q": [1.0, 1.0, 1.0, 1.0]},
            "figures": {"best_fit": {"alpha": 1.0e6, "beta": 0.3, "sigma_r": 0.9}},
        }
        wc = {"body": name}
        g, o, s = tmp_path / f"{name}_grid.parquet", tmp_path / f"{name}_opt.json", tmp_path / f"{name}_sens.parquet"
        run_fit_grid(Job({"human": HUMAN_CSV}, {"grid": g, "optimum": o}, p, wc))
        if name == "table1":
            run_sensitivity(Job({"human": HUMAN_CSV}, {"table": s}, p, wc))
            sens.append(str(s))
        grids.append(str(g))
        optima.append(str(o))
        d = json.loads(o.read_text())
        for key in ("paper_procedure", "rmse", "paper_best_fit"):
            assert type(d[key]["beta"]) is float and type(d[key]["sigma_r"]) is float
        assert (d["paper_best_fit"]["beta"], d["paper_best_fit"]["sigma_r"]) == (0.3, 0.9)
        assert len(pd.read_parquet(g)) == 9
    st = pd.read_parquet(sens[0])
    assert len(st) == 16 and "refit_paper_beta" in st

    # the figures of rules fig_fit and fig_tornado, drawn from these artifacts
    outs = [tmp_path / "fig" / "fit.png", tmp_path / "fig" / "fit.pdf"]
    render_heat_map(Job({"grid": grids, "optimum": optima}, {"figures": outs}, {"comparison": COMP}))
    touts = [tmp_path / "fig" / "tornado.png", tmp_path / "fig" / "tornado.pdf"]
    render_tornado(Job({"sensitivity": sens}, {"figures": touts}))
    for p in outs + touts:
        data = p.read_bytes()
        assert len(data) > 5000
        if p.suffix == ".png":
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[-8:-4] == b"IEND"
        else:
            assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
    assert not [f for f in (tmp_path / "fig").iterdir() if f.name.startswith(".")]  # no temporary files left


def test_tornado_with_refined_columns(tmp_path):
    """The third panel uses the refined optima when present."""
    fig = fitplots.tornado(sensitivity_table(("b",), refit="refined", parameters=("m1", "l1")))
    assert len(fig.axes) == 3 and "off grid" in fig.axes[2].get_title("left")
    save_figure(fig, [tmp_path / "t.png"])
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
