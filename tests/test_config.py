"""Config validation: every bad value is caught before any job, with one message naming
the key, the value and what is allowed."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml
from workflow_helpers import ROOT, copy_project, snakemake, write_config

from dipbalance.core.errors import ConfigError
from dipbalance.core.study import expand_sweeps, parse_pset_id, pset_id
from dipbalance.pipeline.config import check_config, normalise_config, show_value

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


@pytest.mark.parametrize("name", ["tiny.yaml", "slurm.yaml"])
def test_test_configs_are_valid(name):
    check(yaml.safe_load((ROOT / "config/test" / name).read_text()))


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
    ("sweeps.table1_beta.alpha", [0.0, 1.0e6], ["sweeps.table1_beta.alpha[0]", "0"]),
    ("sweeps.table1_beta.beta", [-0.3], ["sweeps.table1_beta.beta[0]", "-0.3"]),
    ("sweeps.table1_sigma_r.sigma_r", [-1.0], ["sweeps.table1_sigma_r.sigma_r[0]", "-1"]),
    ("sweeps.table1_beta.alpha", ["abc"], ["sweeps.table1_beta.alpha[0]", '"abc"', "is not a number", "1.0e+6"]),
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


@pytest.mark.parametrize(
    "case,words",
    [
        ("short", ["37 rows", "38 bands", "missing: 7.9 Hz"]),
        ("gap", ["37 rows", "38 bands", "missing: 1.3 Hz"]),
        ("extra", ["39 rows", "38 bands", "not in the analysis: 8.1 Hz"]),
        ("shifted", ["0.6", "does not match", "0.5", "line 2"]),
        # lines as an editor numbers them: the header is line 1
        ("text", ["line 4", "'abc'", "ip_ratio is not a finite number"]),
        ("nan", ["line 6", "'nan'"]),
        ("negative", ["-0.4", "line 3", "> 0"]),
        ("columns", ["f_center_hz", "required columns"]),
    ],
)
def test_malformed_human_data_is_rejected(tmp_path, case, words):
    good = [1.0] * 38
    text = {
        "short": _rows(good[:37]),
        "gap": _rows(good).replace("\n1.3,1.0\n", "\n"),
        "extra": _rows(good) + "8.1,1.0\n",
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
    sweeps = {
        "a": {"body_model": "table1", "alpha": [1.0], "beta": [0.3, 1.0], "sigma_r": [0.9]},
        "b": {"body_model": "table1", "points": [{"alpha": 1.0, "beta": 0.3, "sigma_r": 0.9}]},
    }
    ps = expand_sweeps(sweeps, {"table1": {}})
    assert [p.id for p in ps] == ["table1/alpha=1_beta=0.3_sigma_r=0.9", "table1/alpha=1_beta=1_sigma_r=0.9"]


@pytest.mark.workflow
def test_snakemake_stops_before_any_job_with_the_message(tmp_path):
    wd = copy_project(tmp_path / "wf")
    cfg = _set(copy.deepcopy(DEFAULT), "simulation.trials", 1)
    r = snakemake(wd, "--configfile", str(write_config(wd, cfg)), "--cores", "1", check=False)
    assert r.returncode != 0
    out = r.stdout + r.stderr
    assert any(ln.startswith("config key simulation.trials: value 1 is not allowed") for ln in out.splitlines())
    assert not (wd / "results").exists()


# ---------------------------------------------------------------- numbers written as text (YAML 1.1 reads 1e6 as text)
def _plain_only(v, path="config"):
    """Every value of a normalised config is a plain Python builtin."""
    assert type(v) in (dict, list, str, int, float, bool, type(None)), (path, type(v))
    if isinstance(v, dict):
        for k, x in v.items():
            assert type(k) is str, (path, k)
            _plain_only(x, f"{path}.{k}")
    elif isinstance(v, list):
        for i, x in enumerate(v):
            _plain_only(x, f"{path}[{i}]")


@pytest.mark.parametrize(
    "key,text,expected",
    [
        ("sweeps.table1_beta.alpha", ["1e-4", "1E4", "1e6"], [1e-4, 1e4, 1e6]),  # array items through $ref
        ("sweeps.authors_code_claims.points.0.alpha", "1e+6", 1e6),  # array of objects
        ("simulation.fs", "1e3", 1000.0),
        ("simulation.trials", "4e1", 40),  # integer key: an int
        ("simulation.base_seed", "20210601", 20210601),
        ("analysis.outlier_sd", "3", 3),  # oneOf [null, number]
        ("body_models.table1.m1", "2.63E+1", 26.3),  # additionalProperties + $ref
        ("body_models.authors_code.mass_matrix_upright.0.1", "1.9197e1", 19.197),  # nested arrays
        ("fit.beta.max", "2e0", 2.0),  # $ref -> oneOf, object form
        ("fit.sigma_r", ["3e-1", "9E-1", "3e0"], [0.3, 0.9, 3.0]),  # $ref -> oneOf, list form
        ("controller.Q.3", "inf", math.inf),
        ("figures.best_fit.alpha", "1e6", 1e6),
    ],
)
def test_numbers_written_as_text_are_converted_where_a_number_is_expected(key, text, expected):
    cfg = _set(copy.deepcopy(DEFAULT), key, text)
    before = copy.deepcopy(cfg)
    study = check(cfg)
    assert cfg == before  # the input is left alone
    got = study.config
    for k in key.split("."):
        got = got[int(k)] if isinstance(got, list) else got[k]
    assert got == expected and type(got) is type(expected), (got, expected)
    _plain_only(study.config)


def test_alpha_1e6_written_as_yaml_1_1_text_gives_the_same_sets():
    text = (ROOT / "config/config.yaml").read_text().replace("1.0e+6", "1e6").replace("1.0e-4", "1E-4")
    cfg = yaml.safe_load(text)
    assert cfg["sweeps"]["table1_beta"]["alpha"] == ["1E-4", 1e4, "1e6"]  # what PyYAML makes of it
    study = check(cfg)
    assert [p.id for p in study.psets] == [p.id for p in check(DEFAULT).psets]
    assert study.config["sweeps"] == DEFAULT["sweeps"] and study.config["fit"]["alpha"] == 1e6


def test_numpy_values_in_the_config_come_back_plain():
    cfg = copy.deepcopy(DEFAULT)
    cfg["simulation"]["trials"] = np.int64(40)
    cfg["simulation"]["fs"] = np.float64(1000.0)
    cfg["sweeps"]["table1_beta"]["alpha"] = np.array([1e-4, 1e4, 1e6])
    cfg["figures"]["body_model"] = np.str_("table1")
    study = check(cfg)
    _plain_only(study.config)
    assert study.config["simulation"]["trials"] == 40 and study.config["sweeps"]["table1_beta"]["alpha"][2] == 1e6


@pytest.mark.parametrize(
    "key,text,msg",
    [
        (
            "simulation.fs",
            "abc",
            'config key simulation.fs: value "abc" is not a number; write numbers like 1000 or 1.0e+6',
        ),
        (
            "simulation.fs",
            "nan",
            'config key simulation.fs: value "nan" is not a number; write numbers like 1000 or 1.0e+6',
        ),
        (
            "analysis.outlier_sd",
            "three",
            'config key analysis.outlier_sd: value "three" is not a number; write numbers like 1000 or 1.0e+6',
        ),
        (
            "fit.beta",
            [0.3, "1,0"],
            'config key fit.beta[1]: value "1,0" is not a number; write numbers like 1000 or 1.0e+6',
        ),
        (
            "simulation.trials",
            "forty",
            'config key simulation.trials: value "forty" is not an integer; write whole numbers like 40 or 20210601',
        ),
        (
            "simulation.trials",
            "2.5",
            "config key simulation.trials: value 2.5 is not an integer; write whole numbers like 40 or 20210601",
        ),
    ],
)
def test_text_that_is_not_a_number_says_how_to_write_one(key, text, msg):
    with pytest.raises(ConfigError) as e:
        check(_set(copy.deepcopy(DEFAULT), key, text))
    assert str(e.value) == msg


def test_conversion_follows_the_schema():
    schema = {
        "$defs": {"pos": {"type": "number", "exclusiveMinimum": 0}},
        "type": "object",
        "properties": {
            "name": {"type": "string"},
            "mode": {"enum": ["1e6", "fast"]},
            "either": {"anyOf": [{"type": "string"}, {"type": "number"}]},
            "n": {"anyOf": [{"type": "null"}, {"type": "integer"}]},
            "grid": {"type": "array", "items": {"$ref": "#/$defs/pos"}},
            "pair": {"type": "array", "prefixItems": [{"type": "string"}, {"type": "number"}]},
        },
        "patternProperties": {"^w_": {"$ref": "#/$defs/pos"}},
        "additionalProperties": {"type": "object", "additionalProperties": {"type": "integer"}},
    }
    cfg = {
        "name": "1e6",
        "mode": "1e6",
        "either": "1e6",
        "n": "1.0e2",
        "grid": ["1e6", ".inf", "x"],
        "pair": ["2e0", "2e0"],
        "w_a": "-1E-4",
        "other": {"k": "7", "j": 3.0, "l": "7.5"},
    }
    out = normalise_config(cfg, schema)
    assert out == {
        "name": "1e6",
        "mode": "1e6",
        "either": "1e6",
        "n": 100,
        "grid": [1e6, math.inf, "x"],
        "pair": ["2e0", 2.0],
        "w_a": -1e-4,
        "other": {"k": 7, "j": 3, "l": 7.5},
    }
    assert type(out["other"]["j"]) is int and type(out["n"]) is int
    assert cfg["grid"] == ["1e6", ".inf", "x"]  # a new config, the input unchanged


# ---------------------------------------------------------------- misspelt keys: named, with the closest allowed key
def _rename(cfg, dotted, new):
    keys = dotted.split(".")
    d = cfg
    for k in keys[:-1]:
        d = d[k]
    d[new] = d.pop(keys[-1])
    return cfg


@pytest.mark.parametrize(
    "key,typo,msg",
    [
        ("simulation", "simulaton", "config key (top level): unknown key 'simulaton' — did you mean 'simulation'?"),
        ("comparison", "comparision", "config key (top level): unknown key 'comparision' — did you mean 'comparison'?"),
        ("simulation.trials", "trails", "config key simulation: unknown key 'trails' — did you mean 'trials'?"),
        (
            "sweeps.table1_beta.sigma_r",
            "sigma_R",
            "config key sweeps.table1_beta: unknown key 'sigma_R' — did you mean 'sigma_r'?",
        ),
        ("body_models.table1.m2", "mm2", "config key body_models.table1: unknown key 'mm2' — did you mean 'm2'?"),
        ("fit.beta.min", "mn", "config key fit.beta: unknown key 'mn' — did you mean 'min'?"),
        (
            "analysis.bandwidth",
            "band_width",
            "config key analysis: unknown key 'band_width' — did you mean 'bandwidth'?",
        ),
    ],
)
def test_misspelt_key_is_named_with_a_suggestion_before_the_missing_key(key, typo, msg):
    # the rename also removes a required key: the typo must be what is reported
    with pytest.raises(ConfigError) as e:
        check(_rename(copy.deepcopy(DEFAULT), key, typo))
    assert str(e.value) == msg


def test_misspelt_report_key_is_named_with_a_suggestion():
    cfg = copy.deepcopy(DEFAULT)
    cfg["report"] = {"bootstrapp": 500}
    with pytest.raises(ConfigError) as e:
        check(cfg)
    assert str(e.value) == "config key report: unknown key 'bootstrapp' — did you mean 'bootstrap'?"


def test_unknown_key_without_a_close_match_lists_the_allowed_keys():
    cfg = copy.deepcopy(DEFAULT)
    cfg["simulation"]["zzz"] = 1
    with pytest.raises(ConfigError) as e:
        check(cfg)
    msg = str(e.value)
    assert msg.startswith("config key simulation: unknown key 'zzz'; allowed keys: fs, duration, trials")
    assert "did you mean" not in msg


def test_missing_key_alone_is_reported_as_missing():
    cfg = copy.deepcopy(DEFAULT)
    del cfg["simulation"]
    with pytest.raises(ConfigError) as e:
        check(cfg)
    assert str(e.value) == "config key (top level): missing required key 'simulation'"


def test_misspelt_value_is_named_with_a_suggestion():
    with pytest.raises(ConfigError) as e:
        check(_set(copy.deepcopy(DEFAULT), "analysis.window", "hamm"))
    assert str(e.value) == (
        'config key analysis.window: value "hamm" is not allowed: must be one of '
        '"hamming", "hann", "none" — did you mean "hamming"?'
    )
    with pytest.raises(ConfigError) as e:
        check(_set(copy.deepcopy(DEFAULT), "figures.body_model", "tabel1"))
    assert str(e.value) == (
        'config key figures.body_model: value "tabel1" is not a defined body model; '
        "allowed: authors_code, dossantos2017_old, dossantos2017_young, table1 — did you mean 'table1'?"
    )


# ---------------------------------------------------------------- fit grids {min, max, n, include}
@pytest.mark.parametrize(
    "key,value,msg",
    [
        (
            "fit.beta",
            {"min": 2.0, "max": 0.1, "n": 9},
            "config key fit.beta: value {min: 2.0, max: 0.1, n: 9} has min = 2.0 and max = 0.1; "
            "need finite 0 < min < max (n = 9 log-spaced values from min to max)",
        ),
        (
            "fit.sigma_r",
            {"min": 0.9, "max": 0.9, "n": 1, "include": [0.9]},
            "config key fit.sigma_r: value {min: 0.9, max: 0.9, n: 1, include: [0.9]} has min = 0.9 and max = 0.9; "
            "need finite 0 < min < max (n = 1 log-spaced values from min to max)",
        ),
        (
            "fit.beta",
            {"min": 0.1, "max": "inf", "n": 9},
            "config key fit.beta: value {min: 0.1, max: inf, n: 9} has min = 0.1 and max = inf; "
            "need finite 0 < min < max (n = 9 log-spaced values from min to max)",
        ),
        ("fit.beta", {"min": 0.1, "max": 2.0, "n": 0}, "config key fit.beta.n: value 0 is not allowed: must be >= 1"),
        (
            "fit.sigma_r",
            {"min": 0.1, "max": 2.0, "n": 2.5},
            "config key fit.sigma_r.n: value 2.5 is not an integer; write whole numbers like 40 or 20210601",
        ),
        (
            "fit.sigma_r",
            {"min": 0.0, "max": 2.0, "n": 9},
            "config key fit.sigma_r.min: value 0.0 is not allowed: must be > 0",
        ),
        (
            "fit.beta",
            {"min": -1.0, "max": 2.0, "n": 9},
            "config key fit.beta.min: value -1.0 is not allowed: must be > 0",
        ),
        (
            "fit.beta",
            {"min": 0.1, "max": 2.0, "n": 9, "include": [0.3, -0.5]},
            "config key fit.beta.include[1]: value -0.5 is not allowed: must be > 0",
        ),
        ("fit.beta", [0.3, 0.0], "config key fit.beta[1]: value 0.0 is not allowed: must be > 0"),
    ],
)
def test_bad_fit_grid_is_rejected_before_any_job(key, value, msg):
    with pytest.raises(ConfigError) as e:
        check(_set(copy.deepcopy(DEFAULT), key, value))
    assert str(e.value) == msg


# ---------------------------------------------------------------- values in messages are plain, never numpy reprs
def test_show_value_never_shows_numpy_reprs():
    assert show_value(np.float64(0.5)) == "0.5"
    assert show_value([np.float64(2.6), np.int64(3)]) == "[2.6, 3]"
    assert show_value(np.array([1.0, np.inf])) == "[1.0, inf]"
    assert show_value({"min": np.float32(2.0), "on": np.bool_(True)}) == "{min: 2.0, on: true}"
    assert show_value(np.str_("table1")) == '"table1"'
    assert show_value("x" * 500).endswith("...") and len(show_value("x" * 500)) == 160


@pytest.mark.parametrize(
    "key,value,expect",
    [
        ("comparison.low_window", [np.float64(2.6), np.float64(1.2)], "value [2.6, 1.2] is empty"),
        ("comparison.high_window", np.array([8.0, 9.0]), "value [8.0, 9.0] contains 0 band"),
        ("simulation.duration", np.float64(5.0), "value 5.0 s is too short"),
        ("analysis.f_max", np.float64(0.3), "value 0.3 is below analysis.f_min = 0.5"),
        ("simulation.sigma2", np.float64(-1.0), "value -1.0 is not allowed: must be > 0"),
        ("figures.body_model", np.str_("nobody"), 'value "nobody" is not a defined body model'),
        (
            "fit.beta",
            {"min": np.float64(2.0), "max": np.float64(0.1), "n": np.int64(9)},
            "value {min: 2.0, max: 0.1, n: 9} has min = 2.0 and max = 0.1",
        ),
    ],
)
def test_messages_show_numpy_values_as_plain_numbers(key, value, expect):
    with pytest.raises(ConfigError) as e:
        check(_set(copy.deepcopy(DEFAULT), key, value))
    msg = str(e.value)
    assert expect in msg, msg
    assert "np." not in msg and "float64" not in msg and "array(" not in msg, msg


# ---------------------------------------------------------------- the optional report section
REPORT_DEFAULTS = {
    "bootstrap": 2000,
    "bootstrap_seed": 20211201,
    "stability": 0.9,
    "replicate_seeds": [],
    "level": 0.05,
    "margins": {"ip_ratio": 0.02, "crossing_hz": 0.2},
}


@pytest.mark.parametrize("given", ["omitted", None, {}])
def test_report_defaults_are_filled_in(given):
    cfg = copy.deepcopy(DEFAULT)
    cfg.pop("report", None)
    if given != "omitted":
        cfg["report"] = given
    study = check(cfg)
    assert study.config["report"] == REPORT_DEFAULTS
    assert ("report" in cfg) == (given != "omitted")  # the input is left alone


def test_report_values_are_kept_and_converted():
    cfg = copy.deepcopy(DEFAULT)
    cfg["report"] = {"bootstrap": "1e4", "stability": "0.95", "replicate_seeds": [1, "2", 3.0]}
    rep = check(cfg).config["report"]
    assert rep == {**REPORT_DEFAULTS, "bootstrap": 10000, "stability": 0.95, "replicate_seeds": [1, 2, 3]}
    assert type(rep["bootstrap"]) is int and all(type(s) is int for s in rep["replicate_seeds"])


@pytest.mark.parametrize(
    "report,msg",
    [
        ({"bootstrap": 99}, "config key report.bootstrap: value 99 is not allowed: must be >= 100"),
        (
            {"bootstrap": 500.5},
            "config key report.bootstrap: value 500.5 is not an integer; write whole numbers like 40 or 20210601",
        ),
        ({"bootstrap_seed": -1}, "config key report.bootstrap_seed: value -1 is not allowed: must be >= 0"),
        ({"stability": 0.5}, "config key report.stability: value 0.5 is not allowed: must be > 0.5"),
        ({"stability": 1}, "config key report.stability: value 1 is not allowed: must be < 1"),
        (
            {"stability": "high"},
            'config key report.stability: value "high" is not a number; write numbers like 1000 or 1.0e+6',
        ),
        (
            {"replicate_seeds": [1, 2, 1]},
            "config key report.replicate_seeds: value [1, 2, 1] is not allowed: values must be distinct "
            "(1 appears more than once)",
        ),
        ({"replicate_seeds": [-3]}, "config key report.replicate_seeds[0]: value -3 is not allowed: must be >= 0"),
        ({"replicate_seeds": 5}, "config key report.replicate_seeds: value 5 is not allowed: must be a list"),
        (
            {"replicate_seeds": [1, 20210601]},
            "config key report.replicate_seeds[1]: value 20210601 is simulation.base_seed; replicate seeds must "
            "differ from it (the study itself is simulated under base_seed)",
        ),
    ],
)
def test_bad_report_value_is_rejected(report, msg):
    cfg = copy.deepcopy(DEFAULT)
    cfg["report"] = report
    with pytest.raises(ConfigError) as e:
        check(cfg)
    assert str(e.value) == msg


def test_replicate_seed_equal_to_the_tiny_base_seed_is_rejected():
    cfg = yaml.safe_load((ROOT / "config/test/tiny.yaml").read_text())
    cfg["report"] = {"replicate_seeds": [8, 9]}
    assert check(cfg).config["report"]["replicate_seeds"] == [8, 9]
    cfg["report"] = {"replicate_seeds": [8, "7"]}
    with pytest.raises(ConfigError) as e:
        check(cfg)
    assert str(e.value).startswith("config key report.replicate_seeds[1]: value 7 is simulation.base_seed")


def test_every_report_key_and_default_is_documented():
    schema = yaml.safe_load(SCHEMA.read_text())
    props = schema["properties"]["report"]["properties"]

    def filled(v):  # an object's default is {} and its keys' defaults fill it
        return {k: filled(p) for k, p in v["properties"].items()} if v.get("type") == "object" else v["default"]

    assert {k: filled(v) for k, v in props.items()} == REPORT_DEFAULTS
    assert all(v.get("description") for v in props.values())
    readme = (ROOT / "config/README.md").read_text()
    section = readme.split("## `report`", 1)[1].split("\n## ", 1)[0]
    flat = {
        f"{k}.{j}" if isinstance(v, dict) else k: w
        for k, v in REPORT_DEFAULTS.items()
        for j, w in (v.items() if isinstance(v, dict) else [(None, v)])
    }
    for k, v in flat.items():
        assert f"| `{k}` | {json_default(v)} |" in section, k


def json_default(v):
    return "[]" if v == [] else str(v)


# ---------------------------------------------------------------- the six IP definitions as estimator names
SIX = '"cpsd_gain", "cpsd_sdratio", "cpsd_geom", "cpsd_pca", "bpf_geom", "bpf_pca"'


@pytest.mark.parametrize(
    "key,value,msg",
    [
        (
            "human_data.boehm2019_young.estimator",
            "filter",
            f'config key human_data.boehm2019_young.estimator: value "filter" is not allowed: must be one of {SIX}',
        ),
        (
            "recordings.estimator.estimator",
            "bandpass",
            f'config key recordings.estimator.estimator: value "bandpass" is not allowed: must be one of {SIX}',
        ),
        (
            "analysis.spectral.estimator",
            "tls",
            'config key analysis.spectral.estimator: value "tls" is not allowed: must be one of "cpsd_gain", '
            '"cpsd_sdratio", "cpsd_geom", "cpsd_pca"',
        ),
        (
            "recordings.estimator.estimator",
            "cpsd_gain",
            'config key recordings.estimator.estimator: value "cpsd_gain" has no closed form in this model, which '
            "every recording group's fit needs (its |G_thetaP| needs the quadrature spectrum Im G_thetaP, and the "
            "curve model's noise components are co-spectra (Re, App. 4))",
        ),
        (
            "analysis.spectral.estimator",
            "cpsd_gain",
            'config key analysis.spectral.estimator: value "cpsd_gain" has no closed form in this model, which rule '
            "estimator_bias needs (its |G_thetaP| needs the quadrature spectrum Im G_thetaP, and the curve model's "
            "noise components are co-spectra (Re, App. 4))",
        ),
        (
            "human_data.dossantos2017_old.estimator",
            "cpsd_geom",
            'config key human_data.dossantos2017_old.estimator: value "cpsd_geom" is not an estimator the study\'s '
            "simulated sets are analysed with, which the group's fitted set needs; allowed: 'bpf_pca' (rule ip, "
            'eqs. 9-10) or analysis.spectral.estimator = "cpsd_pca"',
        ),
        (
            "comparison.human_group",
            "dossantos2017_old",
            'config key comparison.human_group: value "dossantos2017_old" is not a human_data group made with '
            "estimator bpf_pca (the filter method of eqs. 9-10); allowed: ['boehm2019_young']",
        ),
        (
            "recordings.estimator.min_gof",
            1.5,
            "config key recordings.estimator.min_gof: value 1.5 is not allowed: must be <= 1",
        ),
    ],
)
def test_estimator_names_are_the_six_definitions(key, value, msg):
    """A bad estimator name is one line naming the key, the value and the definitions allowed there; a
    definition without a closed form, or one the simulated sets are not analysed with, says why."""
    with pytest.raises(ConfigError) as e:
        check(_set(copy.deepcopy(DEFAULT), key, value))
    assert str(e.value) == msg


def test_masking_threshold_needs_a_goodness_of_fit():
    cfg = _set(copy.deepcopy(DEFAULT), "recordings.estimator.estimator", "cpsd_sdratio")
    _set(cfg, "recordings.estimator.min_gof", 0.8)
    with pytest.raises(ConfigError) as e:
        check(cfg)
    assert str(e.value) == (
        "config key recordings.estimator.min_gof: 0.8 needs a goodness of fit, and estimator 'cpsd_sdratio' has "
        "none (rikasd/zIP_methods defines none for it); allowed with it: null"
    )
    ok = check(_set(copy.deepcopy(DEFAULT), "recordings.estimator.min_gof", 0.8)).config
    assert ok["recordings"]["estimator"]["min_gof"] == 0.8
    assert check(DEFAULT).config["recordings"]["estimator"]["min_gof"] is None  # off by default


@pytest.mark.parametrize(
    "fmt, columns, msg",
    [
        ("c3d", None, "config key recordings.groups.paretic.columns.paretic: keys ['cop', 'fap', 'fvert'] do not fit "
         "format 'c3d'; allowed: ['platform'] (required) and ['ap_axis', 'ap_sign']"),
        ("parquet", {"platform": 1, "ap_axis": "x", "ap_sign": 1}, "config key recordings.groups.paretic.columns."
         "paretic: keys ['ap_axis', 'ap_sign', 'platform'] do not fit format 'parquet'; allowed: ['fap', 'fvert', "
         "'cop'] (required)"),
    ],
)  # fmt: skip
def test_a_legs_columns_that_do_not_fit_the_format_are_one_line(fmt, columns, msg):
    """The schema allows both kinds of a leg's columns; the check matches them to the group's format."""
    cfg = _set(copy.deepcopy(DEFAULT), "recordings.groups.paretic.format", fmt)
    if columns is not None:
        _set(cfg, "recordings.groups.paretic.columns.paretic", columns)
    with pytest.raises(ConfigError) as e:
        check(cfg)
    assert str(e.value) == msg
