"""Fitted sets of fixed names (``fitted/<kind>-<name>[-<key>]``): their gains job reads the fit's optimum,
and their trials are those of the same set named by its parameter-set id (bit for bit, on one machine)."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
from conftest import TABLE1

from dipbalance.core.anthropometry import body_from_anthropometry, body_from_spec
from dipbalance.core.model import body_from_config
from dipbalance.core.simulate import COLUMNS
from dipbalance.core.study import FITTED_ID_PATTERN, PSet, fitted_set_id, parse_pset_id, pset_id
from dipbalance.io import read_json, read_trial_columns, write_json, write_table
from dipbalance.pipeline.gains import fitted_gains, fitted_parameters, gains_for_set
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


def test_grid_fit_optimum_gives_the_trials_of_its_parameter_set(tmp_path):
    """A refined optimum off the grid: the fitted set is designed at the values of its id (6 digits), as a set
    named by that id is, so its K and its trials equal that set's (the checkpointed design simulated it)."""
    pid = pset_id("table1", 1e6, 0.312345678, 0.87654321)
    opt = {"alpha": 1e6, "body_model": "table1", "rmse_refined": {"pset": pid, "beta": 0.312345678, "sigma_r": 0.87}}
    write_json(tmp_path / "optimum.json", opt)
    fitted = {"kind": "fit", "source": tmp_path / "optimum.json", "key": "rmse_refined", "alpha": None}
    rec = fitted_gains("fitted/fit-table1-rmse_refined", fitted, dict(TABLE1), Q, tmp_path / "f.json", fs=1000.0)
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
    fitted = {"kind": "recording", "source": tmp_path / "fit.csv", "key": None, "alpha": 1e6}
    rec = fitted_gains("fitted/recording-paretic", fitted, spec, Q, tmp_path / "f.json", fs=1000.0)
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
