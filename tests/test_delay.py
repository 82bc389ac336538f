"""Feedback delay and sensory noise (beyond the paper: its Limitations).

- zero delay and zero sensory noise reproduce today's numbers (reference numbers compared within the
  accuracy of each computation) and take the old code paths bit for bit (written out here);
- the closed form with the exact delay against an independent assembly of the delayed loop's
  linear equations, and against the Monte Carlo mean (4 SE at bands >= 1.1 Hz, three sets);
- the delay line shifts a known input by exactly the configured (rounded) number of samples;
- the stability check (generalised Nyquist, delay margin) against the discretised loop and against
  nonlinear simulations that do and do not diverge; an unstable set is failed before any trial;
- sensory noise from its own stream: the motor noise of every trial is unchanged;
- ids, config keys, the refit and the workflow's delay study.
"""

from __future__ import annotations

import copy
import math

import default_set_reference as reference
import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import TABLE1
from numpy.linalg import eigvals
from scipy.linalg import eig
from workflow_helpers import ROOT, job_counts, snakemake

from dipbalance.core.closed_form import (
    band_weights,
    delayed_responses,
    feedback_components,
    frequency_grid,
    frequency_response,
    ip_band_weighted,
    ip_closed_form,
    loop_components,
    noise_components,
    sensory_components,
)
from dipbalance.core.delay import Feedback, delay_samples, sensory_noise, sensory_psd_factor
from dipbalance.core.errors import ConfigError
from dipbalance.core.ip import IPSettings, band_centers, estimate_ip
from dipbalance.core.lqr import design
from dipbalance.core.model import BodyParams, body_from_config, linearize, mass_matrix, output_matrices
from dipbalance.core.noise import MOTOR, SENSORY, motor_noise, set_key, trial_rng
from dipbalance.core.simulate import COLUMNS, simulate_trial, step_loop
from dipbalance.core.stability import delay_margin, delay_stability
from dipbalance.core.study import DelayStudy, PSet, parse_pset_id, pset_id
from dipbalance.fit.controller import LoopCache
from dipbalance.fit.delay import delay_problem, refit
from dipbalance.fit.grid import GridFitSettings, body_problem, fit_grid, optimum_paper_procedure, optimum_rmse
from dipbalance.fit.model import FitGrid, Layout, ModelSettings
from dipbalance.fit.scoring import Scoring
from dipbalance.io import read_human_curve, read_metadata, read_trial_columns
from dipbalance.pipeline.closed_form import closed_form_curves
from dipbalance.pipeline.config import check_config
from dipbalance.pipeline.gains import gains_for_set
from dipbalance.pipeline.job import Job
from dipbalance.pipeline.trials import simulate_to_file

FS = 1000.0
SPEC = dict(TABLE1)
SIM = {"fs": FS, "duration": 5.0, "base_seed": 20210601, "sigma2": 10.0, "angle_bound": 1.0, "on_failure": "record"}
BEST = PSet("table1", 1e6, 0.3, 0.9)
F = np.linspace(0.2, 8, 391)


@pytest.fixture(scope="module")
def K():
    return design(BodyParams(), 1e6, 0.3).K


EPS = np.finfo(float).eps
F32 = 2.0**-22  # two float32 ulps, relative: a float64 rounding difference can move a stored value by one


def _eig_tolerance(M, rel_entries):
    """Per-eigenvalue bound on the change of ``eig(M)`` when ``M``'s entries move by ``rel_entries``
    (relative) plus the eigensolver's own rounding (16 n eps): first-order perturbation theory,
    ``|d lambda_i| <= ||dM|| / s_i`` with ``s_i = |y_i^H x_i|`` of the unit left and right eigenvectors
    (s ~ 2e-6 for this set's closed loop, whose two pole pairs are 4e-4 apart), in the order of
    ``np.sort_complex``."""
    w, vl, vr = eig(M, left=True)
    s = np.abs(np.sum(vl.conj() * vr, axis=0)) / (np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0))
    return ((16 * len(M) * EPS + rel_entries) * np.linalg.norm(M, 2) / s)[np.lexsort((w.imag, w.real))]


def _close_eigenvalues(got, want, M, rel_entries=0.0):
    got, want = np.sort_complex(np.asarray(got)), np.sort_complex(np.asarray(want))
    tol = _eig_tolerance(M, rel_entries)
    assert np.all(np.abs(got - want) <= tol), (got, want, tol)


def _poles(pairs):
    return np.array([complex(re, im) for re, im in pairs])


# ============================================================================ today's numbers at zero
def test_default_set_artifacts_are_todays_numbers(tmp_path):
    """The default set's gains record, trial file and closed form with the delay and sensory-noise options
    absent are the reference numbers (tests/default_set_reference.py: what the code gave before), each
    within the accuracy of its own computation, so that an option leaking into the paper's model fails
    while another CPU or BLAS kernel passes. (That zero options take the old code paths bit for bit, on
    one machine, is the next test.)"""
    ref = reference.load()
    g = reference.gains_record(tmp_path)
    assert not {"delay", "sensory_sd", "noise_set", "delay_stability"} & set(g) and g["status"] == "ok"
    floats = ("K", "A_lin", "B_lin", "poles_open", "poles_closed", "package_version")
    assert {k: v for k, v in g.items() if k not in floats} == {k: v for k, v in ref["gains"].items() if k not in floats}
    A, B, K = (np.asarray(g[k]) for k in ("A_lin", "B_lin", "K"))
    # A_lin, B_lin: M(0)^-1 times the gravity stiffness, accurate to ~n eps cond(M(0)) (cond 44)
    rel_ab = 16 * 2 * EPS * np.linalg.cond(mass_matrix(BodyParams(), (0.0, 0.0)))
    np.testing.assert_allclose(A, ref["gains"]["A_lin"], rtol=rel_ab, atol=0)
    np.testing.assert_allclose(B, ref["gains"]["B_lin"], rtol=rel_ab, atol=0)
    _close_eigenvalues(_poles(g["poles_open"]), _poles(ref["gains"]["poles_open"]), A, rel_ab)
    # K: each gain is within its own Newton step of the exact one (default_set_reference.newton_step; two
    # steps on, the gains of three OpenBLAS kernels agree to 5e-15), so twice the sum of the two steps
    # bounds the difference. Measured against the reference (Haswell kernel, step 5.3e-6): SkylakeX 5.0e-6
    # (step 2.4e-7), Sandybridge 3.1e-6 (step 2.1e-6)
    R = BEST.alpha * np.diag([BEST.beta, 1 / BEST.beta])
    tol_k = 2 * (reference.newton_step(A, B, np.eye(4), R, K) + ref["newton_step"])
    K_ref = np.asarray(ref["gains"]["K"])
    assert np.abs(K - K_ref).max() <= tol_k * np.abs(K_ref).max()
    np.testing.assert_array_equal(np.sort_complex(_poles(g["poles_closed"])), np.sort_complex(eigvals(A - B @ K)))
    _close_eigenvalues(eigvals(A - B @ K_ref), _poles(ref["gains"]["poles_closed"]), A - B @ K_ref, rel_ab)
    # the trial and the closed form from the reference's K: only their own rounding is left
    cols, meta = reference.trial_with_gain(g, K_ref, tmp_path)
    assert {k: v for k, v in meta.items() if k not in reference.UNCOMPARED_META} == ref["trial_meta"]
    for c, v in cols.items():
        # float32 columns: two ulps of each value, and the float64 step loop's accumulated rounding
        # (5000 steps of a stable loop, < 1e-12 of the column's scale) for values near zero
        want, scale = np.asarray(ref["trial"][c]), np.abs(v).max()
        np.testing.assert_allclose(v[:: ref["trial_every"]], want, rtol=F32, atol=1e-12 * scale, err_msg=c)
        assert abs(v.mean() - ref["trial_mean"][c]) <= F32 * np.abs(v).mean() + 1e-12 * scale, c
    # H = C (jw I - A_cl)^-1 B + D: n eps cond(jw I - A_cl) (at most 220 on this grid); the IP is a
    # ratio of products of two H's, so four times that
    Acl = A - B @ K_ref
    cond = max(np.linalg.cond(2j * np.pi * f * np.eye(4) - Acl) for f in reference.F)
    tol_h = 16 * 4 * EPS * cond
    cf = reference.closed_form(K_ref)
    H_ref = ref["frequency_response"]
    np.testing.assert_allclose(cf["frequency_response"], H_ref, rtol=tol_h, atol=tol_h * np.abs(H_ref).max())
    np.testing.assert_allclose(cf["band_weighted"], ref["band_weighted"], rtol=4 * tol_h, atol=0)
    np.testing.assert_allclose(cf["pointwise"], ref["pointwise"], rtol=4 * tol_h, atol=0)


def test_zero_options_take_the_old_code_paths_exactly(K):
    body = BodyParams()
    fb0 = Feedback(0.0, (0, 0, 0, 0), "random_walk")
    assert fb0.is_default
    np.testing.assert_array_equal(ip_closed_form(body, K, F, 0.9, fb0), ip_closed_form(body, K, F, 0.9))
    w = band_weights(FS, IPSettings())
    np.testing.assert_array_equal(
        ip_band_weighted(body, K, 0.9, FS, weights=w, feedback=fb0), ip_band_weighted(body, K, 0.9, FS, weights=w)
    )
    for a, b in zip(feedback_components(body, K, w, fb0), noise_components(body, K, w)):
        np.testing.assert_array_equal(a, b)
    # the delayed formula at tau = 0 is today's closed form to rounding
    Hw, _ = delayed_responses(body, K, F, 0.0)
    np.testing.assert_allclose(Hw, frequency_response(body, K, F), rtol=1e-12, atol=1e-12 * np.abs(Hw).max())
    # zero sensory noise in the step loop is none, bit for bit (the kernel)
    wn = motor_noise(trial_rng(1, "x", 0), 3000, 0.9, 10.0)
    a = step_loop(body.kernel_constants(), K, wn, 1 / FS, 1.0, 0, np.zeros((3000, 4)))
    b = step_loop(body.kernel_constants(), K, wn, 1 / FS, 1.0)
    for x, y in zip(a[:3], b[:3]):
        np.testing.assert_array_equal(x, y)


def test_default_ids_and_records_do_not_change():
    assert BEST.id == "table1/alpha=1e+06_beta=0.3_sigma_r=0.9"
    assert BEST.as_dict() == {"body_model": "table1", "alpha": 1e6, "beta": 0.3, "sigma_r": 0.9, "pset": BEST.id}
    assert PSet("table1", 1e6, 0.3, 0.9, 0.0, (0, 0, 0, 0), "random_walk") == BEST
    assert parse_pset_id(BEST.id) == {"body_model": "table1", "alpha": 1e6, "beta": 0.3, "sigma_r": 0.9}


# ============================================================================ ids and config
@pytest.mark.parametrize(
    "ps",
    [
        PSet("table1", 1e6, 0.3, 0.9, 0.05),
        PSet("authors_code", 1e-4, 2.0, math.inf, 0.0, (1e-5, 0, 0.01, 0), "white"),
        PSet("table1", 1e4, 1.0, 0.5, 0.0125, (1e-4, 1e-4, 0.01, 0.01), "random_walk"),
    ],
)
def test_ids_carry_the_options_and_invert(ps):
    assert ps.id.startswith(pset_id(ps.body_model, ps.alpha, ps.beta, ps.sigma_r) + "_")
    assert PSet(**parse_pset_id(ps.id)) == ps
    assert ("_snrw=" in ps.id) == (ps.sensory_kind == "random_walk")


def test_config_keys_are_validated(tmp_path):
    cfg = yaml.safe_load((ROOT / "config/test/tiny.yaml").read_text())
    schema = ROOT / "workflow/schemas/config.schema.yaml"
    cfg["sweeps"]["table1_beta"]["delay"] = [0.0, "0.05"]
    cfg["sweeps"]["authors_code_best"]["sensory"] = {"sd": [0.001, 0.001, 0.01, 0.01]}
    st = check_config(cfg, schema, ROOT)
    ids = [p.id for p in st.psets]
    assert len(ids) == 4 * 2 + 1 and "table1/alpha=1e+06_beta=0.3_sigma_r=0.9_delay=0.05" in ids
    assert "authors_code/alpha=1e+06_beta=0.3_sigma_r=0.9_sn=0.001,0.001,0.01,0.01" in ids
    for key, value, msg in [
        ("delay", [0.0, 12.0], "sweeps.table1_beta.delay[1]: value 12.0 s is not shorter"),
        ("delay", -0.01, "must be >= 0"),
        ("sensory", {"sd": [0.001, 0.001, 0.01]}, "needs at least 4 items"),
        ("sensory", {"sd": [0, 0, 0, 0], "kind": "pink"}, "must be one of"),
    ]:
        bad = copy.deepcopy(cfg)
        bad["sweeps"]["table1_beta"][key] = value
        with pytest.raises(ConfigError, match=msg.replace("[", r"\[").replace("]", r"\]")):
            check_config(bad, schema, ROOT)
    bad = copy.deepcopy(cfg)
    bad["delay_study"] = {"body_models": ["tabel1"], "delay": [0.0]}
    with pytest.raises(ConfigError, match="delay_study.body_models.0.: value \"tabel1\" .* did you mean 'table1'"):
        check_config(bad, schema, ROOT)


def test_delay_study_cells_and_simulated_sets():
    ds = DelayStudy.from_config(
        {
            "body_models": ["table1", "authors_code"],
            "set": {"alpha": 1e6, "beta": 0.3, "sigma_r": 0.9},
            "delay": [0.0, 0.05, 0.1],
            "sensory": [{"sd": [0.001] * 4, "kind": "white"}, {"sd": [0.0] * 4, "kind": "white"}],
            "simulate": "margins",
        },
        {"table1": {}, "authors_code": {}},
    )
    assert len(ds.sensory) == 2 and len(ds.cells()) == 2 * 3 * 2  # the zero level is "none", kept once
    sim = ds.simulated()
    assert len(sim) == 2 * (3 + 1) and BEST in sim  # margins: every delay, and the level at the first delay
    assert PSet("table1", 1e6, 0.3, 0.9, 0.05, (0.001,) * 4) not in sim


# ============================================================================ the closed form with a delay
def _delayed_by_hand(body, K, f, tau):
    """The loop's linear equations at s = j w assembled and solved here, unknowns (X, U):
    s X = A X + B (U + W),  U = -K e (X + N),  Y = C X + D (U + W); columns W1, W2, N1..N4."""
    A, B = linearize(body)
    C, D = output_matrices(body)
    out = []
    for fi in f:
        s, e = 2j * np.pi * fi, np.exp(-2j * np.pi * fi * tau)
        lhs = np.block([[s * np.eye(4) - A, -B], [e * K, np.eye(2)]])
        rhs = np.block([[B, np.zeros((4, 4))], [np.zeros((2, 2)), -e * K]])
        XU = np.linalg.solve(lhs, rhs)
        out.append(C @ XU[:4] + D @ (XU[4:] + np.hstack([np.eye(2), np.zeros((2, 4))])))
    return np.array(out)


@pytest.mark.parametrize("tau", [0.0, 0.03, 0.07])
def test_delayed_responses_match_an_independent_assembly(K, tau):
    body = BodyParams()
    f = np.array([0.3, 1.1, 2.2, 5.3, 12.0])
    Hw, Hn = delayed_responses(body, K, f, tau)
    ref = _delayed_by_hand(body, K, f, tau)
    np.testing.assert_allclose(np.concatenate([Hw, Hn], axis=2), ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    # a delay changes the response (the test can fail)
    if tau:
        assert np.abs(Hw - frequency_response(body, K, f)).max() > 1e-3 * np.abs(Hw).max()


def test_sensory_spectrum_and_components(K):
    f = np.array([0.5, 2.0, 7.0])
    fac = sensory_psd_factor(f, "random_walk", FS)
    np.testing.assert_allclose(fac[:, 0], 1 / np.abs(1 - np.exp(-2j * np.pi * f / FS)) ** 2, rtol=1e-12)
    np.testing.assert_array_equal(fac[:, 2:], 1.0)
    body, w = BodyParams(), band_weights(FS, IPSettings())
    fb = Feedback(0.04, (0.002, 0.001, 0.01, 0.02), "random_walk", 10.0, FS)
    # the per-state components combine to the matrix form; sigma_r = 0.9 co-spectrum adds them to B
    A, B = loop_components(body, K, w, fb.delay, FS).combined(fb)
    A0, B0 = noise_components(body, K, w, fb.delay)
    np.testing.assert_allclose(B - B0, sensory_components(body, K, w, fb), rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(A, A0, rtol=0, atol=0)


# ============================================================================ the delay line
def test_delay_samples_rounds_half_up():
    assert [delay_samples(t, 1000.0) for t in (0.0, 0.0004, 0.0005, 0.0125, 0.0124, 0.075, 0.15)] == [
        0,
        0,
        1,
        13,
        12,
        75,
        150,
    ]
    with pytest.raises(ValueError):
        delay_samples(-0.001, 1000.0)


@pytest.mark.parametrize("d", [0, 1, 13, 75])
def test_delay_line_shifts_a_known_input_by_the_configured_samples(K, d):
    """No motor noise; a unit sensory impulse on state i at sample k0: the controller sees it at k0 + d
    exactly, u = -K[:, i], and nothing before."""
    body, n, k0 = BodyParams(), 400, 50
    for i in range(4):
        sn = np.zeros((n, 4))
        sn[k0, i] = 1e-3
        x, _, tau, fail = step_loop(body.kernel_constants(), K, np.zeros((n, 2)), 1 / FS, 1.0, d, sn)
        assert fail == -1
        nz = np.flatnonzero(np.any(tau != 0, axis=1))
        assert nz[0] == k0 + d
        np.testing.assert_array_equal(tau[k0 + d], -K[:, i] * 1e-3)
        assert not x[: k0 + d + 1].any()


def test_trial_file_applies_and_records_the_rounded_delay(tmp_path, K):
    ps = PSet("table1", 1e6, 0.3, 0.9, 0.0125, (1e-4, 1e-4, 1e-3, 1e-3), "white")
    g = gains_for_set(ps.as_dict(), SPEC, [1.0] * 4, tmp_path / "g.json", fs=FS)
    assert (g["status"], g["delay_samples"], g["noise_set"]) == ("ok", 13, BEST.id) and g["delay_stability"]["stable"]
    meta = simulate_to_file(tmp_path / "g.json", 2, SIM, tmp_path / "t.parquet")
    assert (meta["delay_samples"], meta["delay_applied"], meta["sensory_stream"]) == (13, 0.013, SENSORY)
    assert meta["set_key"] == list(set_key(BEST.id)) and meta["pset"] == ps.id
    c = read_trial_columns(tmp_path / "t.parquet", COLUMNS)
    n = meta["n_samples"]
    # the file is the step loop with this delay and the trial's sensory stream
    w = motor_noise(trial_rng(SIM["base_seed"], BEST.id, 2, MOTOR), n, 0.9, 10.0)
    sn = sensory_noise(trial_rng(SIM["base_seed"], BEST.id, 2, SENSORY), n, ps.sensory_sd, "white")
    ref = simulate_trial(BodyParams(), np.asarray(g["K"]), w, FS, 1.0, delay=13, sensory=sn)
    for col in ("q1", "dq2", "tau_ctl1", "cop"):
        np.testing.assert_array_equal(c[col], ref[col].astype(np.float32).astype(float), err_msg=col)
    np.testing.assert_array_equal(c["tau_ctl1"][:13], 0.0)
    # the motor noise of the trial is that of the paper's set (sensory noise has its own stream)
    gains_for_set(BEST.as_dict(), SPEC, [1.0] * 4, tmp_path / "g0.json", fs=FS)
    simulate_to_file(tmp_path / "g0.json", 2, SIM, tmp_path / "t0.parquet")
    c0 = read_trial_columns(tmp_path / "t0.parquet", ("w1", "w2", "q1"))
    np.testing.assert_array_equal(c0["w1"], c["w1"])
    np.testing.assert_array_equal(c0["w2"], c["w2"])
    assert not np.array_equal(c0["q1"], c["q1"])


def test_closed_form_stage_models_each_sets_feedback(tmp_path):
    """Rule closed_form's curves: a set with a delay and sensory noise gets the curves of its own loop,
    with the delay the simulation applies (12.5 ms rounds to 13 samples), the paper's set those of the
    paper's loop, and the sigma_r bounds (paper's loop) appear once per (body, alpha, beta)."""
    opt = PSet("table1", 1e6, 0.3, 0.9, 0.0125, (1e-4, 1e-4, 1e-3, 1e-3), "white")
    paths = [tmp_path / "g0.json", tmp_path / "g1.json"]
    for ps, path in zip((BEST, opt), paths):
        gains_for_set(ps.as_dict(), SPEC, [1.0] * 4, path, fs=FS)
    analysis = {"f_min": 0.5, "f_max": 7.9, "f_step": 0.2, "bandwidth": 0.2, "filter_order": 2, "window": "hamming"}
    params = {
        "simulation": {"fs": FS, "sigma2": 10.0},
        "analysis": analysis,
        "closed_form": {"f_grid": [0.2, 8.0, 0.02]},
    }
    closed_form_curves(Job({"gains": paths}, {"curves": tmp_path / "c.parquet"}, params))
    df = pd.read_parquet(tmp_path / "c.parquet")
    body = body_from_config("table1", SPEC)
    Kb, f = design(body, 1e6, 0.3).K, frequency_grid([0.2, 8.0, 0.02])
    fb = Feedback(0.013, opt.sensory_sd, "white", 10.0, FS)

    def curve(pset, kind):
        return df[(df.pset == pset) & (df.kind == kind)]["ip_m"].to_numpy()

    np.testing.assert_allclose(curve(BEST.id, "band_weighted"), ip_band_weighted(body, Kb, 0.9, FS), rtol=1e-12)
    np.testing.assert_allclose(curve(BEST.id, "pointwise"), ip_closed_form(body, Kb, f, 0.9), rtol=1e-12)
    bw = curve(opt.id, "band_weighted")
    np.testing.assert_allclose(bw, ip_band_weighted(body, Kb, 0.9, FS, feedback=fb), rtol=1e-12)
    np.testing.assert_allclose(curve(opt.id, "pointwise"), ip_closed_form(body, Kb, f, 0.9, fb), rtol=1e-12)
    assert np.max(np.abs(bw / curve(BEST.id, "band_weighted") - 1)) > 0.01  # the options matter
    as_configured = ip_band_weighted(body, Kb, 0.9, FS, feedback=Feedback(0.0125, opt.sensory_sd, "white", 10.0, FS))
    assert not np.allclose(bw, as_configured, rtol=1e-9, atol=0)  # 13 samples, not 12.5
    bounds = df[df.role != "set"].groupby(["role", "kind"]).size()
    assert dict(bounds) == {("bound_sigma_r_0", "pointwise"): len(f), ("bound_sigma_r_inf", "pointwise"): len(f)}


def test_random_walk_sensory_noise_is_integrated_angles():
    z = sensory_noise(trial_rng(3, "s", 0, SENSORY), 20000, (0.01, 0.02, 0.3, 0.4), "random_walk")
    np.testing.assert_allclose(np.diff(z[:, :2], axis=0).std(axis=0), [0.01, 0.02], rtol=0.03)
    np.testing.assert_allclose(z[:, 2:].std(axis=0), [0.3, 0.4], rtol=0.03)
    zw = sensory_noise(trial_rng(3, "s", 0, SENSORY), 20000, (0.01, 0.02, 0.3, 0.4), "white")
    np.testing.assert_allclose(np.cumsum(zw[:, :2], axis=0), z[:, :2], rtol=1e-12, atol=1e-15)


# ============================================================================ stability
def _discrete_radius(body, K, dt, d):
    """Spectral radius of the linearised semi-implicit Euler step with a d-sample delay line
    (state [x_k, x_{k-1}, ..., x_{k-d}]), written out here."""
    A, B = linearize(body)
    n = 4 * (d + 1)
    T = np.zeros((n, n))
    Tv = np.zeros((2, n))
    Tv[:, 2:4], Tv[:, 0:2] = np.eye(2), dt * A[2:, :2]
    Tv[:, 4 * d : 4 * d + 4] -= dt * B[2:, :] @ K
    T[2:4] = Tv
    T[0:2, 0:2] = np.eye(2)
    T[0:2] += dt * Tv
    for j in range(1, d + 1):
        T[4 * j : 4 * j + 4, 4 * (j - 1) : 4 * j] = np.eye(4)
    return float(np.max(np.abs(np.linalg.eigvals(T))))


@pytest.mark.parametrize("name,beta", [("table1", 0.3), ("authors_code", 0.3), ("table1", 1.0)])
def test_delay_margin_agrees_with_nyquist_and_the_discretised_loop(name, beta):
    cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    body = body_from_config(name, cfg["body_models"][name])
    Kb = design(body, 1e6, beta).K
    m = delay_margin(body, Kb).delay
    assert 0.06 < m < 0.09
    for tau in (0.0, 0.5 * m, m - 2e-4):
        assert delay_stability(body, Kb, tau).stable, tau
    for tau in (m + 2e-4, 1.3 * m, 0.15, 0.3):
        s = delay_stability(body, Kb, tau)
        assert not s.stable and s.winding != s.open_loop_rhp == 2, tau
    # the simulated (semi-implicit Euler) loop loses stability within one sample of the margin
    lo = math.floor(m * FS) - 3
    radius = [_discrete_radius(body, Kb, 1 / FS, d) for d in range(lo, lo + 8)]
    first = lo + int(np.argmax(np.array(radius) > 1))
    assert radius[0] < 1 < radius[-1] and abs(first - m * FS) <= 1, (first, m * FS)


@pytest.mark.parametrize("d", [73, 74, 75, 76])
def test_instability_check_agrees_with_the_simulated_loop_at_the_margin(K, d):
    """Noise-free nonlinear simulation of a tiny sensory impulse (linear regime): the response dies out
    exactly for the delays the Nyquist test calls stable (margin 74.7 ms: 74 samples stable, 75 not)."""
    body, n = BodyParams(), 60000
    sn = np.zeros((n, 4))
    sn[0, 0] = 1e-6
    x, _, _, fail = step_loop(body.kernel_constants(), K, np.zeros((n, 2)), 1 / FS, 1.0, d, sn)
    growth = np.abs(x[-10000:, :2]).max() / np.abs(x[5000:15000, :2]).max()
    assert fail == -1
    assert delay_stability(body, K, d / FS).stable is bool(growth < 1), growth


@pytest.mark.parametrize("d,diverges", [(72, False), (100, True)])
def test_instability_check_agrees_with_a_simulation_that_diverges(K, d, diverges):
    """The trial protocol (motor noise, angle bound 1 rad): a stable delay sways, an unstable one falls.
    (Just above the margin, 75-80 ms, the nonlinear model settles into a large limit cycle instead.)"""
    body = BodyParams()
    assert delay_stability(body, K, d / FS).stable is (not diverges)
    w = motor_noise(trial_rng(9, "diverge", 0), 50000, 0.9, 10.0)
    fail = step_loop(body.kernel_constants(), K, w, 1 / FS, 1.0, d)[3]
    assert (fail >= 0) is diverges, fail


def test_unstable_delayed_set_fails_before_any_trial(tmp_path):
    ps = PSet("table1", 1e6, 0.3, 0.9, 0.08)
    g = gains_for_set(ps.as_dict(), SPEC, [1.0] * 4, tmp_path / "g.json", fs=FS)
    assert g["status"] == "failed" and "destabilises" in g["message"] and "74.70 ms" in g["message"]
    meta = simulate_to_file(tmp_path / "g.json", 0, SIM, tmp_path / "t.parquet")
    assert meta["status"] == "failed" and "not simulated because" in meta["message"]
    assert read_trial_columns(tmp_path / "t.parquet", ["t"])["t"].size == 0


# ============================================================================ Monte Carlo
MC = {
    "delay70": (1e6, 0.07, (0, 0, 0, 0), "white"),
    "alpha1e4-delay30": (1e4, 0.03, (0, 0, 0, 0), "white"),
    "delay25-white": (1e6, 0.025, (0.005, 0.005, 0.02, 0.02), "white"),
    "delay40-random-walk": (1e6, 0.04, (1e-4, 1e-4, 0.01, 0.01), "random_walk"),
}
N_MC, T_MC = 40, 50.0


@pytest.fixture(scope="module")
def monte_carlo():
    body, n, out = BodyParams(), int(T_MC * FS), {}
    w8 = band_weights(FS, IPSettings())
    for name, (alpha, tau, sd, kind) in MC.items():
        Kb, d = design(body, alpha, 0.3).K, delay_samples(tau, FS)
        cop, th = np.empty((N_MC, n)), np.empty((N_MC, n))
        for t in range(N_MC):
            w = motor_noise(trial_rng(2021, f"mc-{name}", t, MOTOR), n, 0.9, 10.0)
            sn = sensory_noise(trial_rng(2021, f"mc-{name}", t, SENSORY), n, sd, kind) if any(sd) else None
            r = simulate_trial(body, Kb, w, FS, 1.0, delay=d, sensory=sn)
            cop[t], th[t] = r["cop"], r["theta_f"]
        # the model without the option under test: without sensory noise if it has some, else without delay
        without = Feedback(d / FS) if any(sd) else None
        out[name] = (
            estimate_ip(cop, th, FS),
            ip_band_weighted(body, Kb, 0.9, FS, weights=w8, feedback=Feedback(d / FS, sd, kind, 10.0, FS)),
            ip_band_weighted(body, Kb, 0.9, FS, weights=w8, feedback=without),
        )
    return out


@pytest.mark.parametrize("name", list(MC))
def test_monte_carlo_mean_matches_the_delayed_closed_form(monte_carlo, name):
    ip, theory, without = monte_carlo[name]
    hi = band_centers() >= 1.1 - 1e-9
    mean, se = ip.mean(axis=0), ip.std(axis=0, ddof=1) / math.sqrt(N_MC)
    z = ((mean - theory) / se)[hi]
    print(f"\n[{name}] z at bands >= 1.1 Hz: " + " ".join(f"{v:+.1f}" for v in z))
    assert np.all(np.abs(z) < 4), z
    assert np.median(se[hi] / theory[hi]) < 0.05  # power: SE of a few per cent
    # the option matters: the closed form without it (sensory noise, else the delay) is rejected by the
    # bands together (non-overlapping bands: their z are close to independent)
    z_without = ((mean - without) / se)[hi]
    print(
        f"[{name}] combined z: {z.sum() / math.sqrt(z.size):+.1f} "
        f"(without the option: {z_without.sum() / math.sqrt(z.size):+.1f})"
    )
    assert abs(z_without.sum()) / math.sqrt(z.size) > 4


# ============================================================================ refit
def test_refit_at_zero_delay_is_the_grid_fit(K):
    cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    ips = IPSettings.from_config(cfg["analysis"])
    w = band_weights(FS, ips)
    human = read_human_curve(ROOT / "config/human/boehm2019_young.csv", ips.centers())
    betas, sig = np.array([0.15, 0.2, 0.3, 0.5, 1.0]), np.array([0.5, 0.7, 0.9, 1.2])
    body = BodyParams()
    settings = GridFitSettings(1e6, FitGrid(betas, sig), Scoring("from_f_min", f_min=1.1), 1.0, False)
    g = fit_grid(
        body_problem(body, ModelSettings(FS, ips, None, None), settings, human, Layout(w, "bpf_pca")), cfg["comparison"]
    )
    loops = LoopCache(body, 1e6, None, w, FS)

    def delayed(fb):
        return refit(delay_problem(loops, fb, human, settings.grid, settings.scoring), cfg["comparison"], 1.0)

    r = delayed(Feedback())
    rm, pp = optimum_rmse(g), optimum_paper_procedure(g, 1.0)
    assert (r["beta_fit"], r["sigma_r_fit"], r["beta_fit_paper"], r["sigma_r_fit_paper"]) == (
        rm["beta"],
        rm["sigma_r"],
        pp["beta"],
        pp["sigma_r"],
    )
    assert r["rmse_fit"] == pytest.approx(rm["rmse"], rel=1e-12) and r["n_stable"] == 5
    # with 100 ms no grid beta is stable: no optimum, and nothing raises
    r = delayed(Feedback(0.1))
    assert r["n_stable"] == 0 and math.isnan(r["beta_fit"]) and math.isnan(r["beta_fit_paper"])


# ============================================================================ workflow
@pytest.mark.workflow
def test_workflow_delay_study(tiny_study):
    """The tiny study's delay_study (table1; delays 0, 50, 100 ms; one sensory level; simulate: margins)."""
    wd, _, cfgfile = tiny_study
    t = pd.read_csv(wd / "results/tables/delay_effect.csv")
    assert len(t) == 3 * 2 and {
        "crossing_hz",
        "asymptote",
        "diff_low",
        "diff_high",
        "beta_fit",
        "sigma_r_fit",
        "stable",
    } <= set(t.columns)
    assert list(t["stable"]) == [True, True, True, True, False, False]
    assert t.loc[t["delay_s"] == 0.1, "crossing_hz"].isna().all()
    assert (t["sim_status"] == "ok").sum() == 3 and t["sim_status"].str.startswith("failed").sum() == 1
    meta = read_metadata(wd / "results/sim/table1/alpha=1e+06_beta=0.3_sigma_r=0.9_delay=0.05/trial_00.parquet")
    assert meta["delay_samples"] == 50 and meta["status"] == "ok"
    text = (wd / "results/report/delay.md").read_text()
    assert "74.7 ms" in text and "## Beyond the paper: neural transmission delay and sensory noise" in text
    r = snakemake(wd, "--configfile", str(cfgfile), "-n", "--cores", "1", "--", "results/tables/delay_effect.csv")
    assert "Nothing to be done" in r.stdout + r.stderr
    # the closed form needs no simulation (so it runs while the trials do): new IP summaries rerun
    # only the join with them
    r = snakemake(
        wd, "--configfile", str(cfgfile), "-n", "--cores", "1", "-R", "ip", "--", "results/tables/delay_effect.csv"
    )
    counts = job_counts(r.stdout + r.stderr)
    assert counts.get("delay_effect") == 1 and counts.get("ip", 0) >= 1 and "delay_closed_form" not in counts
    # ... and a rerun of the closed form reruns the join, without any trial or IP job
    r = snakemake(
        wd,
        "--configfile",
        str(cfgfile),
        "-n",
        "--cores",
        "1",
        "-R",
        "delay_closed_form",
        "--",
        "results/tables/delay_effect.csv",
    )
    counts = job_counts(r.stdout + r.stderr)
    assert counts.get("delay_closed_form") == 1 and counts.get("delay_effect") == 1
    assert not {"simulate", "ip", "gains"} & set(counts)
