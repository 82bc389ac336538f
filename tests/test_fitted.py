"""Fitted sets of fixed names (``fitted/<kind>-<name>[-<key>]``): their gains job reads the fit's optimum,
and their trials are those of the same set named by its parameter-set id (bit for bit, on one machine)."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
from conftest import TABLE1
from workflow_helpers import ROOT

from dipbalance.core.anthropometry import body_from_anthropometry, body_from_spec
from dipbalance.core.model import body_from_config
from dipbalance.core.simulate import COLUMNS
from dipbalance.core.study import FITTED_ID_PATTERN, PSet, fitted_set_id, parse_pset_id, pset_id
from dipbalance.io import read_json, read_metadata, read_table, read_trial_columns, write_json, write_table, write_trial
from dipbalance.pipeline.gains import fitted_gains, fitted_parameters, gains_for_set
from dipbalance.pipeline.job import Job
from dipbalance.pipeline.trials import simulate_to_file

Q = [1.0, 1.0, 1.0, 1.0]
# a short protocol: two trials of 2 s are enough to compare arrays bit for bit
SIM = {"fs": 1000.0, "duration": 2.0, "sigma2": 10.0, "base_seed": 20210601, "angle_bound": 1.0, "on_failure": "record"}


def _trials(gains, tmp_path, tag):
    out = []
    for k in range(2):
        p = tmp_path / f"{tag}_{k}.parquet"
        simulate_to_file(gains, k, SIM, p)
        out.append(read_trial_columns(p, COLUMNS))
    return out


def _same_trials(a, b):
    for ta, tb in zip(a, b, strict=True):
        assert set(ta) == set(tb)
        for c in ta:
            np.testing.assert_array_equal(np.asarray(ta[c]), np.asarray(tb[c]), err_msg=c)


def test_fitted_ids_are_fixed_and_never_parameter_set_ids():
    assert fitted_set_id("fit", "table1", "rmse") == "fitted/fit-table1-rmse"
    assert fitted_set_id("group", "dossantos2017_old") == "fitted/group-dossantos2017_old"
    assert fitted_set_id("recording", "paretic") == "fitted/recording-paretic"
    pid = pset_id("table1", 1e6, 0.3, 0.9)
    assert not re.fullmatch(FITTED_ID_PATTERN, pid)
    assert not re.fullmatch(FITTED_ID_PATTERN, "fitted/alpha=1e+06_beta=0.3_sigma_r=0.9")  # a body named fitted
    with pytest.raises(ValueError, match="kind"):
        fitted_set_id("sweep", "table1")
    with pytest.raises(ValueError, match="letters"):
        fitted_set_id("group", "a/b")


def _fitted_gains(name, fitted, source, body, tmp_path):
    """Rule gains_fitted's stage: the fitted set ``name`` of the fit output ``source`` -> ``tmp_path/f.json``."""
    params = {"fitted": fitted, "body": body, "controller": {"Q": Q}, "simulation": {"fs": 1000.0}}
    return fitted_gains(Job({"source": source}, {"gains": tmp_path / "f.json"}, params, {"pset": name}))


def test_grid_fit_optimum_gives_the_trials_of_its_parameter_set(tmp_path):
    """A refined optimum off the grid: the fitted set is designed at the values of its id (6 digits), as a set
    named by that id is, so its K and its trials equal that set's (the checkpointed design simulated it)."""
    pid = pset_id("table1", 1e6, 0.312345678, 0.87654321)
    opt = {"alpha": 1e6, "body_model": "table1", "rmse_refined": {"pset": pid, "beta": 0.312345678, "sigma_r": 0.87}}
    write_json(tmp_path / "optimum.json", opt)
    fitted = {"kind": "fit", "key": "rmse_refined", "alpha": None}
    rec = _fitted_gains("fitted/fit-table1-rmse_refined", fitted, tmp_path / "optimum.json", dict(TABLE1), tmp_path)
    ref = gains_for_set(PSet(**parse_pset_id(pid)).as_dict(), dict(TABLE1), Q, tmp_path / "r.json", fs=1000.0)
    assert rec["pset"] == ref["pset"] == pid and rec["beta"] == 0.312346
    assert rec["set"] == "fitted/fit-table1-rmse_refined" and rec["fitted_from"]["key"] == "rmse_refined"
    assert {k: v for k, v in rec.items() if k not in ("set", "fitted_from")} == ref
    _same_trials(_trials(tmp_path / "f.json", tmp_path, "f"), _trials(tmp_path / "r.json", tmp_path, "r"))


def test_group_optimum_is_read_from_its_optimum_entry(tmp_path):
    pid = pset_id("table1", 1e6, 0.42, 1.3)
    write_json(tmp_path / "o.json", {"alpha": 1e6, "optimum": {"pset": pid, "beta": 0.42, "sigma_r": 1.3}})
    p = fitted_parameters("group", tmp_path / "o.json")
    assert p == {"body_model": "table1", "alpha": 1e6, "beta": 0.42, "sigma_r": 1.3, "pset": pid}


def test_recording_fit_with_omega_and_a_body_from_mass_and_height(tmp_path):
    """A recording group's fit row (beta, sigma_r, omega) with alpha from the config and the de Leva body of
    {mass_kg, height_m}: the same K and trials as the set built directly from those values."""
    write_table(
        pd.DataFrame([{"group": "paretic", "beta": 0.8123456789, "sigma_r": 1.7, "omega": -0.35, "rmse": 0.1}]),
        tmp_path / "fit.csv",
    )
    spec = {"mass_kg": 86.0, "height_m": 1.69}
    fitted = {"kind": "recording", "key": None, "alpha": 1e6}
    rec = _fitted_gains("fitted/recording-paretic", fitted, tmp_path / "fit.csv", spec, tmp_path)
    assert rec["status"] == "ok" and rec["omega"] == -0.35 and rec["pset"].endswith("_omega=-0.35")
    assert rec["body"] == body_from_anthropometry(86.0, 1.69, name="paretic").as_dict()
    ps = PSet("paretic", 1e6, 0.812346, 1.7, omega=-0.35)
    ref = gains_for_set(ps.as_dict(), spec, Q, tmp_path / "r.json", fs=1000.0)
    assert ref["pset"] == rec["pset"]
    np.testing.assert_array_equal(rec["K"], ref["K"])
    _same_trials(_trials(tmp_path / "f.json", tmp_path, "f"), _trials(tmp_path / "r.json", tmp_path, "r"))
    assert read_json(tmp_path / "f.json")["fitted_from"] == {
        "kind": "recording",
        "source": str(tmp_path / "fit.csv"),
        "key": None,
    }


def test_body_spec_takes_mass_and_height_or_a_body_model():
    assert body_from_spec("x", {"mass_kg": 68.7, "height_m": 1.61}) == body_from_anthropometry(68.7, 1.61, name="x")
    assert body_from_spec("table1", dict(TABLE1)) == body_from_config("table1", dict(TABLE1))
    with pytest.raises(ValueError, match="mass_kg and height_m"):
        body_from_spec("x", {"mass_kg": 68.7})
    with pytest.raises(ValueError, match="m1"):
        body_from_spec("x", {"mass_kg": 68.7, "height_m": 1.61, "m1": 3.0})


# ============================================================================ post-stroke best-fit sets
REC_PSET = "paretic/alpha=1e+06_beta=1_sigma_r=1"


def _synthetic_trial(path, k, z_ip, fs=1000.0, duration=20.0, status="ok"):
    """A trial whose CoP is z_ip x theta_F plus independent noise, theta_F = -fx / fz: IP = z_ip in every band."""
    rng = np.random.default_rng(100 + k)
    n = int(fs * duration)
    fz = 700.0 + rng.normal(0, 5, n)
    fx = rng.normal(0, 5.0, n)  # white: every band has the same power
    fx -= fx.mean()
    theta = -fx / fz
    cop = z_ip * theta + rng.normal(0, 1e-6, n)
    meta = {"pset": REC_PSET, "trial": k, "base_seed": SIM["base_seed"], "fs": fs, "status": status}
    cols = {"t": np.arange(n) / fs, "fx": fx, "fz": fz, "cop": cop} if status == "ok" else {}
    write_trial(path, cols, meta)


def test_recording_estimator_on_simulated_trials_recovers_a_known_slope(tmp_path):
    from dipbalance.core.recordings import RecordingSettings
    from dipbalance.fit.recordings import GroupBody
    from dipbalance.pipeline.recordings import simulated_recording_ip

    z_ip, height = 0.8, 1.69
    paths = []
    for k in range(4):
        paths.append(tmp_path / f"trial_{k:02d}.parquet")
        _synthetic_trial(paths[-1], k, z_ip, status="ok" if k < 3 else "failed")
    est = RecordingSettings()
    body = GroupBody.from_config({"mass_kg": 86.0, "height_m": height}, None, est.com_height_factor)
    t = simulated_recording_ip("paretic", paths, REC_PSET, SIM["base_seed"], est, body, tmp_path / "sim.parquet")
    ok = t[t["status"] == "ok"]
    assert len(ok) == 3 * len(est.centers()) and t[t["status"] != "ok"]["ip_ratio"].isna().all()
    # the slope over the ratio's denominator 0.56 x height. The CoP noise (SD 1e-6 m against z_ip theta_F,
    # SD ~ 0.8 x 5 / 700 = 5.7e-3 m) moves a band's slope by ~ (1e-6 / 5.7e-3) / sqrt(2 x 0.5 Hz x 18.8 s)
    # = 4e-5 relative (one SE), float32 storage by ~1e-7: rtol 1e-3 is > 20 SE
    np.testing.assert_allclose(ok["ip_ratio"], z_ip / (0.56 * height), rtol=1e-3)


def test_simulated_rmse_beside_the_closed_form(tmp_path):
    from dipbalance.fit.poststroke import simulated_mean_ci, with_simulated_rmse

    f = [1.0, 1.5, 2.0]
    ip = pd.DataFrame(
        [{"group": "g", "f_hz": x, "ip_ratio": v, "excluded": False} for x in f for v in (0.9, 1.1)]
    )  # group mean 1.0 at every band
    sim = pd.DataFrame(
        [
            {
                "group": "g",
                "pset": "p",
                "trial": k,
                "f_hz": x,
                "ip_ratio": 1.0 + d + 0.1 * (k - 1),
                "excluded": False,
                "status": "ok",
            }
            for k in range(3)
            for x, d in zip(f, (0.3, -0.4, 0.0), strict=True)
        ]
    )  # simulated mean 1.3, 0.6, 1.0: RMSE sqrt((0.09 + 0.16) / 3)
    out = with_simulated_rmse(pd.DataFrame([{"group": "g", "rmse": 0.2}]), ip, sim)
    assert out["sim_rmse"].iloc[0] == pytest.approx(np.sqrt(0.25 / 3))
    assert out["sim_n_trials"].iloc[0] == 3 and out["sim_status"].iloc[0] == "ok" and out["rmse"].iloc[0] == 0.2
    ci = simulated_mean_ci(sim)
    # t_{2, 0.975} x SD 0.1 / sqrt(3)
    assert (ci["hi"] - ci["mean"]).to_numpy() == pytest.approx(np.full(3, 4.302652729911275 * 0.1 / np.sqrt(3)))


def test_no_rule_is_a_checkpoint():
    """The fitted sets have fixed names known at parse time: no checkpoint (a second DAG pass at every start)."""
    assert not re.search(r"^checkpoint ", "".join(p.read_text() for p in (ROOT / "workflow/rules").glob("*.smk")), re.M)


# ============================================================================ in the tiny study
@pytest.mark.workflow
def test_tiny_study_simulates_every_fitted_set_under_its_fixed_name(tiny_study):
    wd, cfg, _ = tiny_study
    expect = {}
    for b in cfg["fit"]["body_models"]:
        opt = read_json(wd / f"results/fit/{b}/optimum.json")
        expect.update({fitted_set_id("fit", b, k): opt[k]["pset"] for k in cfg["fit"]["confirm"]})
    for g in cfg["human_data"]:
        expect[fitted_set_id("group", g)] = read_json(wd / f"results/fit/groups/{g}/optimum.json")["optimum"]["pset"]
    fits = read_table(wd / "results/tables/poststroke_fits.csv").set_index("group")
    for g in cfg["recordings"]["groups"]:
        r = fits.loc[g]
        expect[fitted_set_id("recording", g)] = pset_id(g, 1e6, r["beta"], r["sigma_r"], omega=r["omega"])
        assert r["sim_pset"] == expect[fitted_set_id("recording", g)] and r["sim_status"] == "ok"
        assert np.isfinite(r["sim_rmse"]) and r["sim_n_trials"] == cfg["simulation"]["trials"]
    for name, pid in expect.items():
        g = read_json(wd / f"results/gains/{name}.json")
        assert (g["set"], g["pset"], g["status"]) == (name, pid, "ok")
        meta = read_metadata(wd / f"results/sim/{name}/trial_00.parquet")
        assert meta["pset"] == pid and meta["K"] == g["K"]
