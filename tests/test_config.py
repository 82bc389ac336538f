"""Config validation: every bad value is caught before any job, with one message naming
the key, the value and what is allowed."""

from __future__ import annotations

import copy

import pytest
import yaml

from dipbalance.configcheck import check_config
from dipbalance.study import ConfigError, expand_sweeps, parse_pset_id, pset_id

from workflow_helpers import ROOT, copy_project, snakemake, write_config

SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
DEFAULT = yaml.safe_load((ROOT / "config/config.yaml").read_text())


def check(cfg, base=ROOT):
    return check_config(cfg, SCHEMA, base)


def test_default_config_defines_the_42_sets_of_the_study():
    study = check(DEFAULT)
    ids = [p.id for p in study.psets]
    assert len(ids) == 42 and len(set(ids)) == 42
    assert sum(p.body_model == "table1" for p in study.psets) == 33
    assert "table1/alpha=1e+06_beta=0.3_sigma_r=0.9" in ids
    assert "authors_code/alpha=0.0001_beta=0.3_sigma_r=0.9" in ids
    assert len(study.centers) == 38 and study.centers[0] == 0.5 and study.centers[-1] == 7.9


def test_tiny_config_is_valid():
    check(yaml.safe_load((ROOT / "config/test/tiny.yaml").read_text()))


def test_pset_id_round_trip():
    pid = pset_id("table1", 1e6, 0.3, 0.9)
    assert pid == "table1/alpha=1e+06_beta=0.3_sigma_r=0.9"
    assert parse_pset_id(pid) == {"body_model": "table1", "alpha": 1e6, "beta": 0.3, "sigma_r": 0.9}


def _set(cfg, dotted, value):
    d = cfg
    keys = dotted.split(".")
    for k in keys[:-1]:
        d = d[int(k)] if isinstance(d, list) else d[k]
    last = keys[-1]
    if isinstance(d, list):
        d[int(last)] = value
    else:
        d[last] = value
    return cfg


BAD = [
    # (dotted key, bad value, words the message must contain)
    ("simulation.trails", 40, ["simulation", "trails", "unknown"]),
    ("simulation.trials", 1, ["simulation.trials", "1", "2"]),
    ("simulation.trials", "forty", ["simulation.trials", "forty", "integer"]),
    ("simulation.fs", 0, ["simulation.fs", "0"]),
    ("simulation.duration", -5.0, ["simulation.duration", "-5"]),
    ("simulation.duration", 5.0, ["simulation.duration", "5", "too short"]),
    ("simulation.sigma2", 0.0, ["simulation.sigma2", "0"]),
    ("sweeps.table1_beta.alpha", [0.0, 1.0e+6], ["sweeps.table1_beta.alpha[0]", "0"]),
    ("sweeps.table1_beta.beta", [-0.3], ["sweeps.table1_beta.beta[0]", "-0.3"]),
    ("sweeps.table1_sigma_r.sigma_r", [-1.0], ["sweeps.table1_sigma_r.sigma_r[0]", "-1"]),
    ("sweeps.table1_beta.alpha", ["1e6"], ["sweeps.table1_beta.alpha[0]", "1e6", "number"]),
    ("sweeps.table1_beta.beta", [0.3, 0.3], ["sweeps.table1_beta", "twice"]),
    ("sweeps.table1_beta.body_model", "tabel1", ["body_model", "tabel1", "table1"]),
    ("analysis.f_min", 0.05, ["analysis.f_min", "0.05", "> 0"]),
    ("analysis.f_max", 499.95, ["analysis.f_max", "499.95", "fs/2"]),
    ("analysis.window", "hamm", ["analysis.window", "hamm", "hamming"]),
    ("comparison.low_window", [2.6, 1.2], ["comparison.low_window", "2.6", "low < high"]),
    ("comparison.high_window", [8.0, 9.0], ["comparison.high_window", "8", "at least 2"]),
    ("human_data", "config/human/missing.csv", ["human_data", "missing.csv", "does not exist"]),
    ("figures.body_model", "nobody", ["figures.body_model", "nobody", "table1"]),
]


@pytest.mark.parametrize("key,value,words", BAD, ids=[f"{k}={v}" for k, v, _ in BAD])
def test_bad_value_gives_one_clear_message(key, value, words):
    cfg = _set(copy.deepcopy(DEFAULT), key, value)
    with pytest.raises(ConfigError) as e:
        check(cfg)
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def _human(tmp_path, text):
    p = tmp_path / "human.csv"
    p.write_text(text)
    cfg = copy.deepcopy(DEFAULT)
    cfg["human_data"] = str(p)
    return cfg


def _rows(values, centers=None):
    centers = centers or [round(0.5 + 0.2 * i, 1) for i in range(len(values))]
    return "f_center_hz,ip_ratio\n" + "".join(f"{f},{v}\n" for f, v in zip(centers, values))


@pytest.mark.parametrize("case,words", [
    ("short", ["37 rows", "38 bands"]),
    ("shifted", ["0.6", "does not match", "0.5"]),
    ("text", ["row 3", "abc"]),
    ("nan", ["row 5", "NaN"]),
    ("negative", ["-0.4", "row 2", "> 0"]),
    ("columns", ["f_center_hz", "required columns"]),
])
def test_malformed_human_data_is_rejected(tmp_path, case, words):
    good = [1.0] * 38
    text = {
        "short": _rows(good[:37]),
        "shifted": _rows(good, [round(0.6 + 0.2 * i, 1) for i in range(38)]),
        "text": _rows(good).replace("\n0.9,1.0\n", "\n0.9,abc\n"),
        "nan": _rows(good).replace("\n1.3,1.0\n", "\n1.3,nan\n"),
        "negative": _rows(good).replace("\n0.7,1.0\n", "\n0.7,-0.4\n"),
        "columns": "freq,ratio\n" + "".join(f"{0.5 + 0.2 * i:.1f},1\n" for i in range(38)),
    }[case]
    with pytest.raises(ConfigError) as e:
        check(_human(tmp_path, text))
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_sets_shared_by_sweeps_are_kept_once():
    sweeps = {"a": {"body_model": "table1", "alpha": [1.0], "beta": [0.3, 1.0], "sigma_r": [0.9]},
              "b": {"body_model": "table1", "points": [{"alpha": 1.0, "beta": 0.3, "sigma_r": 0.9}]}}
    ps = expand_sweeps(sweeps, {"table1": {}})
    assert [p.id for p in ps] == ["table1/alpha=1_beta=0.3_sigma_r=0.9", "table1/alpha=1_beta=1_sigma_r=0.9"]


def test_snakemake_stops_before_any_job_with_the_message(tmp_path):
    wd = copy_project(tmp_path / "wf")
    cfg = _set(copy.deepcopy(DEFAULT), "simulation.trials", 1)
    r = snakemake(wd, "--configfile", str(write_config(wd, cfg)), "--cores", "1", check=False)
    assert r.returncode != 0
    out = r.stdout + r.stderr
    assert "Invalid config: config key simulation.trials: value 1 is not allowed" in out
    assert not (wd / "results").exists()
