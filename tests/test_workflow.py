"""The real Snakemake workflow on the tiny config, end to end, and its rerun behaviour."""

from __future__ import annotations

import copy
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from dipbalance.io import read_metadata
from dipbalance.simulate import COLUMNS
from dipbalance.study import expand_sweeps

import workflow_helpers
from workflow_helpers import dry_run_jobs, load_tiny, snakemake, write_config, copy_project

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The tiny study run to completion once, plus its HTML report."""
    wd = copy_project(tmp_path_factory.mktemp("wf"))
    cfg = load_tiny()
    cfgfile = write_config(wd, cfg)
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "2")
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "1", "--report", "results/report.html")
    return wd, cfg, cfgfile


def _psets(cfg):
    return expand_sweeps(cfg["sweeps"], cfg["body_models"])


def test_every_final_artifact_is_written(study):
    wd, cfg, _ = study
    for name in ("ip_summary.csv", "ip_summary.parquet", "human_comparison.csv"):
        assert (wd / "results/tables" / name).stat().st_size > 0
    assert (wd / "results/closed_form/ip_curves.parquet").is_file()
    for fig in ("fig4", "fig5", "fig6", "figA1"):
        for ext in cfg["figures"]["formats"]:
            data = (wd / f"results/figures/{fig}.{ext}").read_bytes()
            assert data.startswith(PNG if ext == "png" else b"%PDF")
    html = (wd / "results/report.html").read_text(errors="replace")
    assert "fig4" in html and "human_comparison" in html


def test_trial_files_have_columns_metadata_and_size(study):
    wd, cfg, _ = study
    sim = cfg["simulation"]
    for ps in _psets(cfg):
        for k in range(sim["trials"]):
            path = wd / f"results/sim/{ps.id}/trial_{k:02d}.parquet"
            table = pq.read_table(path)
            assert table.column_names == list(COLUMNS)
            assert table.num_rows == int(sim["fs"] * sim["duration"])
            meta = read_metadata(path)
            assert meta["pset"] == ps.id and meta["trial"] == k and meta["status"] == "ok"
            assert meta["alpha"] == ps.alpha and meta["beta"] == ps.beta and meta["sigma_r"] == ps.sigma_r
            assert meta["fs"] == sim["fs"] and meta["duration"] == sim["duration"]
            assert np.asarray(meta["K"]).shape == (2, 4) and "package_version" in meta and "seed_sha256" in meta


def test_tables_cover_every_set_and_band(study):
    wd, cfg, _ = study
    ids = [p.id for p in _psets(cfg)]
    summ = pd.read_csv(wd / "results/tables/ip_summary.csv")
    expected_cols = ["pset", "body_model", "alpha", "beta", "sigma_r", "f_center_hz", "n_trials", "ip_ratio_mean",
                     "ip_ratio_sd", "ip_ratio_ci95_low", "ip_ratio_ci95_high", "t_stat", "p_value"]
    assert all(c in summ.columns for c in expected_cols)
    assert sorted(summ["pset"].unique()) == sorted(ids)
    assert len(summ) == len(ids) * 38
    assert (summ["n_trials"] == cfg["simulation"]["trials"]).all()
    assert (summ["ip_ratio_ci95_low"] < summ["ip_ratio_mean"]).all()
    comp = pd.read_csv(wd / "results/tables/human_comparison.csv")
    assert list(comp["pset"]) == ["human", *ids]
    human = comp.set_index("pset").loc["human"]
    assert human["asymptote_mean"] == pytest.approx(0.479, abs=5e-4)  # Fig. 4 caption
    # the table's differences follow from the summary table by the stated formula
    one = summ[summ["pset"] == ids[0]].sort_values("f_center_hz")
    h = pd.read_csv(wd / cfg["human_data"], comment="#")["ip_ratio"].to_numpy()
    inside = (one["f_center_hz"] > 3.0) & (one["f_center_hz"] < 8.0)
    d = one["ip_ratio_mean"].to_numpy()[inside.to_numpy()] - h[inside.to_numpy()]
    assert comp.set_index("pset").loc[ids[0], "diff_high_mean"] == pytest.approx(d.mean(), rel=1e-9)


def test_noop_rerun_does_nothing(study):
    wd, _, cfgfile = study
    counts, _ = dry_run_jobs(wd, cfgfile)
    assert counts == {}


def test_noop_whichever_interpreter_name_starts_snakemake(study):
    # python, python3 and the `snakemake` script of the same environment name one interpreter;
    # the trial rule's params must not change with the name, or every trial would rerun
    wd, _, cfgfile = study
    bindir = Path(sys.executable).parent
    for cmd in ([str(bindir / "python3"), "-m", "snakemake"], [str(bindir / "snakemake")]):
        r = subprocess.run([*cmd, "--configfile", str(cfgfile), "-n", "--cores", "1"], cwd=wd,
                           env=workflow_helpers.env(), capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-3000:]
        assert "Nothing to be done" in r.stdout + r.stderr, (cmd, (r.stdout + r.stderr)[-3000:])


def test_changing_one_set_reruns_only_its_trials(study):
    wd, cfg, _ = study
    new = copy.deepcopy(cfg)
    new["sweeps"]["authors_code_best"]["points"][0]["sigma_r"] = 0.8
    counts, outputs = dry_run_jobs(wd, write_config(wd, new, "changed.yaml"))
    n = cfg["simulation"]["trials"]
    assert counts["simulate"] == n and counts["gains"] == 1 and counts["ip"] == 1
    sims = [o for o in outputs if o.startswith("results/sim/")]
    assert sorted(sims) == [f"results/sim/authors_code/alpha=1e+06_beta=0.3_sigma_r=0.8/trial_{k:02d}.parquet"
                            for k in range(n)]


def test_analysis_change_reruns_no_simulation(study):
    wd, cfg, _ = study
    new = copy.deepcopy(cfg)
    new["analysis"]["window"] = "hann"
    counts, _ = dry_run_jobs(wd, write_config(wd, new, "hann.yaml"))
    assert "simulate" not in counts and "gains" not in counts
    assert counts["ip"] == len(_psets(cfg))


def test_adding_a_trial_runs_only_the_new_trial(study):
    wd, cfg, _ = study
    new = copy.deepcopy(cfg)
    n = cfg["simulation"]["trials"]
    new["simulation"]["trials"] = n + 1
    counts, outputs = dry_run_jobs(wd, write_config(wd, new, "more.yaml"))
    sims = [o for o in outputs if o.startswith("results/sim/")]
    # every simulated set: the configured ones plus the fitted optimum the workflow adds
    n_sets = len(list((wd / "results/sim").glob("*/*")))
    assert n_sets == len(_psets(cfg)) + 1
    assert counts["simulate"] == n_sets
    assert all(s.endswith(f"trial_{n:02d}.parquet") for s in sims)


def test_inspect_prints_metadata_schema_and_summary(study):
    wd, cfg, _ = study
    path = wd / f"results/sim/{_psets(cfg)[0].id}/trial_00.parquet"
    r = subprocess.run([sys.executable, "-m", "dipbalance", "inspect", str(path)], capture_output=True, text=True,
                       check=True)
    out = r.stdout
    assert f"rows: {int(cfg['simulation']['fs'] * cfg['simulation']['duration'])}" in out
    assert f"duration: {cfg['simulation']['duration']:g} s" in out
    assert "pset:" in out and "theta_f: float" in out
    line = next(ln for ln in out.splitlines() if ln.startswith("com_z"))
    assert 0.95 < float(line.split()[2]) < 0.98  # mean CoM height near the upright 0.967 m


def test_lint_has_only_software_deployment_findings(study):
    wd, _, cfgfile = study
    r = snakemake(wd, "--configfile", str(cfgfile), "--lint", check=False)
    text = r.stdout + r.stderr
    findings = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("* ")]
    assert findings, "lint printed nothing: the check below would be vacuous"
    assert all("conda environment or container" in f for f in findings), findings


def test_reproduction_report_has_every_claim_row(study):
    wd, _, _ = study
    text = (wd / "results/report/reproduction.md").read_text()
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and ln.split("|")[1].strip().isdigit()]
    numbers = sorted({int(r.split("|")[1]) for r in rows})
    assert numbers == list(range(1, 14))
    for r in rows:  # a paper value, and for each body model a value and a verdict
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", r.strip().strip("|"))]
        assert len(cells) == 8 and cells[3]
        assert cells[5] in ("reproduced", "differs", "n/a") and cells[7] in ("reproduced", "differs", "n/a")
    assert "## Where the paper contradicts itself" in text
    assert "## Beyond the paper: a systematic fit" in text and "## Body-parameter sensitivity" in text
    html = (wd / "results/report.html").read_text(errors="replace")
    assert "reproduction.md" in html
