"""One user curve, one answer (issue 21, item 4): a curve added as a human_data group the documented way
(a filter-method CSV, body table1) and fitted by rule group_fit gets the optimum that rule fit_grid gives
the same curve, because both score config ``fit.scoring`` (here the schema's default, from fit.rmse_f_min).
The two rules have different grids and refinements; the optima are compared off the grid."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml
from workflow_helpers import ROOT

from dipbalance.fit.scoring import objective
from dipbalance.pipeline.config import check_config
from dipbalance.pipeline.fit import run_fit_grid
from dipbalance.pipeline.groups import run_group_fit
from dipbalance.pipeline.job import Job


def _config(user_csv, **fit) -> dict:
    """The default study's validated config with the user's curve added as a group the documented way
    (config/README.md, ``human_data``) and coarser fit grids; ``fit.scoring`` left to the schema's default."""
    raw = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    raw["human_data"]["my_curve"] = {
        "file": str(user_csv),
        "estimator": "bpf_pca",
        "body_model": "table1",
        "source": "x",
    }
    raw["fit"].pop("scoring", None)
    raw["fit"].update(
        beta={"min": 0.1, "max": 2.0, "n": 13, "include": [0.3, 1.0]},
        sigma_r={"min": 0.3, "max": 3.0, "n": 13, "include": [0.9]},
        groups={"beta": {"min": 0.05, "max": 10.0, "n": 17}, "sigma_r": {"min": 0.02, "max": 20.0, "n": 17}},
        **fit,
    )
    return check_config(raw, ROOT / "workflow/schemas/config.schema.yaml", ROOT).config


@pytest.fixture(scope="module")
def user_curve(tmp_path_factory):
    """Boehm's curve x 1.1, the issue's example of a user's own curve, written as config/README.md asks."""
    src = pd.read_csv(ROOT / "config/human/boehm2019_young.csv", comment="#")
    path = tmp_path_factory.mktemp("user") / "my_curve.csv"
    with open(path, "w") as fh:
        fh.write("# a user's curve: Boehm et al. (2019) x 1.1\n")
        src.assign(ip_ratio=1.1 * src["ip_ratio"]).to_csv(fh, index=False)
    return path


def _both(path, tmp, **fit):
    c = _config(path, **fit)
    body, fc = c["body_models"]["table1"], c["fit"]
    params = {k: c[k] for k in ("simulation", "analysis", "controller", "fit", "comparison", "figures")}
    grid = run_fit_grid(
        Job({"human": path}, {"grid": tmp / "grid.parquet", "optimum": tmp / "opt.json"}, {**params, "body_spec": body},
            {"body": "table1"})
    )  # fmt: skip
    group = {"group": c["human_data"]["my_curve"], "body_spec": body}
    gfit = run_group_fit(
        Job({"human": path}, {"grid": tmp / "g.parquet", "optimum": tmp / "g.json"}, {**params, **group},
            {"group": "my_curve"})
    )  # fmt: skip
    return grid["rmse_refined"], gfit["refined"], fc["scoring"]


def test_a_user_curve_gets_one_optimum_from_both_rules(user_curve, tmp_path):
    a, b, scoring = _both(user_curve, tmp_path)
    assert scoring == "from_f_min"  # the schema's default
    # off the grid both refinements stop within xatol 1e-4 of log beta of the same minimum; sigma_r follows
    assert b["beta"] == pytest.approx(a["beta"], rel=2e-3)
    assert b["sigma_r"] == pytest.approx(a["sigma_r"], rel=2e-3)
    assert b["rmse"] == pytest.approx(a["rmse"], rel=1e-4)
    assert 0.1 < a["beta"] < 2.0 and 0.3 < a["sigma_r"] < 3.0  # an interior optimum of both grids


def test_objective_names_and_masks():
    assert objective("from_f_min", 1.1).f_min == 1.1 and objective("all_bins", 1.1).f_min is None
    assert objective("all_bins", 1.1).floor == 0.0 and objective("from_f_min", 0.9).floor == 0.9
    f = np.array([0.5, 0.9, 1.1, 1.3])
    got = objective("from_f_min", 1.1).bin_weights(f, np.ones((2, 4)))
    assert (got[:, :2] == 0).all() and (got[:, 2:] == 1).all()
    assert (objective("all_bins", 1.1).bin_weights(f, np.ones((2, 4))) == 1).all()
    with pytest.raises(ValueError, match="fit.scoring: 'log' is not one of"):
        objective("log", 1.1)
