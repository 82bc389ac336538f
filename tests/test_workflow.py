"""The real Snakemake workflow on the tiny config, end to end, and its rerun behaviour."""

from __future__ import annotations

import copy
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import workflow_helpers
from workflow_helpers import dry_run_jobs, job_counts, snakemake, stage_functions, write_config

from dipbalance.core.noise import MOTOR, motor_noise, set_key, trial_rng
from dipbalance.core.simulate import COLUMNS
from dipbalance.core.study import expand_sweeps
from dipbalance.io import read_metadata

PNG = b"\x89PNG\r\n\x1a\n"
# what reruns after one set's IP: the tables, the figures drawn from them and the report
AFTER_A_SET = {"tables": 1, "fig4": 1, "fig5": 1, "fig6": 1, "reproduction": 1, "all": 1}


pytestmark = pytest.mark.workflow


@pytest.fixture
def study(tiny_study):
    """The tiny study of the session (tests/conftest.py)."""
    return tiny_study


def _psets(cfg):
    return expand_sweeps(cfg["sweeps"], cfg["body_models"])


def _files(wd: Path) -> dict[Path, int]:
    return {p.relative_to(wd): p.stat().st_mtime_ns for p in (wd / "results").rglob("*") if p.is_file()}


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
    n = int(sim["fs"] * sim["duration"])
    for ps in _psets(cfg):
        for k in range(sim["trials"]):
            path = wd / f"results/sim/{ps.id}/trial_{k:02d}.parquet"
            table = pq.read_table(path)
            assert table.column_names == list(COLUMNS)
            assert table.num_rows == n
            meta = read_metadata(path)
            assert meta["pset"] == ps.id and meta["trial"] == k and meta["status"] == "ok"
            assert meta["alpha"] == ps.alpha and meta["beta"] == ps.beta and meta["sigma_r"] == ps.sigma_r
            assert meta["fs"] == sim["fs"] and meta["duration"] == sim["duration"]
            assert np.asarray(meta["K"]).shape == (2, 4) and "package_version" in meta and "kernel" in meta
            # the noise is a function of (base seed, set id, trial) only, and the file says so
            assert meta["base_seed"] == sim["base_seed"] and meta["stream"] == MOTOR
            assert meta["set_key"] == list(set_key(ps.id)) and "PCG64" in meta["rng"]
        # the job ran the seeded generator of dipbalance.core.noise for its own trial index
        w = motor_noise(trial_rng(sim["base_seed"], ps.id, 1), n, ps.sigma_r, sim["sigma2"])
        last = pq.read_table(wd / f"results/sim/{ps.id}/trial_01.parquet", columns=["w1", "w2"])
        np.testing.assert_array_equal(
            np.column_stack([last["w1"].to_numpy(), last["w2"].to_numpy()]), w.astype(np.float32)
        )


def test_tables_cover_every_set_and_band(study):
    wd, cfg, _ = study
    ids = [p.id for p in _psets(cfg)]
    summ = pd.read_csv(wd / "results/tables/ip_summary.csv")
    expected_cols = [
        "pset",
        "body_model",
        "alpha",
        "beta",
        "sigma_r",
        "f_center_hz",
        "n_trials",
        "ip_ratio_mean",
        "ip_ratio_sd",
        "ip_ratio_ci95_low",
        "ip_ratio_ci95_high",
        "t_stat",
        "p_value",
    ]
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
    hd = cfg["human_data"]  # a path (tiny.yaml) or named groups
    human_file = hd if isinstance(hd, str) else hd[cfg["comparison"]["human_group"]]["file"]
    h = pd.read_csv(wd / human_file, comment="#")["ip_ratio"].to_numpy()
    inside = (one["f_center_hz"] > 3.0) & (one["f_center_hz"] < 8.0)
    d = one["ip_ratio_mean"].to_numpy()[inside.to_numpy()] - h[inside.to_numpy()]
    assert comp.set_index("pset").loc[ids[0], "diff_high_mean"] == pytest.approx(d.mean(), rel=1e-9)


def test_noop_rerun_does_nothing(study):
    wd, _, cfgfile = study
    counts, _ = dry_run_jobs(wd, cfgfile)
    assert counts == {}


def test_noop_whichever_launcher_starts_snakemake(study):
    # `snakemake`, `python -m snakemake` and `python3 -m snakemake` of the same environment: no param
    # of any rule may depend on how Snakemake was started, or a change of launcher would rerun jobs
    # (a rule that named the interpreter in its params would rerun every job)
    wd, _, cfgfile = study
    bindir = Path(sys.executable).parent
    for cmd in ([str(bindir / "python3"), "-m", "snakemake"], [str(bindir / "snakemake")]):
        r = subprocess.run(
            [*cmd, "--configfile", str(cfgfile), "-n", "--cores", "1"],
            cwd=wd,
            env=workflow_helpers.env(wd),
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert r.returncode == 0, r.stderr[-3000:]
        assert "Nothing to be done" in r.stdout + r.stderr, (cmd, (r.stdout + r.stderr)[-3000:])


def test_changing_one_set_reruns_only_its_trials(study):
    wd, cfg, _ = study
    new = copy.deepcopy(cfg)
    new["sweeps"]["authors_code_best"]["points"][0]["sigma_r"] = 0.8
    counts, outputs = dry_run_jobs(wd, write_config(wd, new, "changed.yaml"))
    n = cfg["simulation"]["trials"]
    new_set = "authors_code/alpha=1e+06_beta=0.3_sigma_r=0.8"
    # the new set's gains, trials and IP (both estimators), and its trials and IP under the replicate
    # seed; then what reads every set: the closed form (gains of every set), the tables, the figures
    # drawn from them and the report. Not the fit, App. 1, the groups, the delay study or their figures.
    assert counts == {
        "gains": 1,
        "simulate": n,
        "ip": 1,
        "spectral": 1,
        "spectral_tables": 1,
        "simulate_replicate": n,
        "ip_replicate": 1,
        "closed_form": 1,
        **AFTER_A_SET,
    }
    sims = [o for o in outputs if o.startswith("results/sim/")]
    assert sorted(sims) == [f"results/sim/{new_set}/trial_{k:02d}.parquet" for k in range(n)]
    assert [o for o in outputs if o.startswith("results/gains/")] == [f"results/gains/{new_set}.json"]
    assert sorted(o for o in outputs if o.startswith("results/ip/")) == [
        f"results/ip/{new_set}/bands.parquet, results/ip/{new_set}/summary.parquet",
        f"results/ip/{new_set}/spectral_trials.parquet, results/ip/{new_set}/spectral.parquet",
    ]


def test_analysis_change_reruns_no_simulation(study):
    wd, cfg, _ = study
    new = copy.deepcopy(cfg)
    new["analysis"]["window"] = "hann"
    counts, outputs = dry_run_jobs(wd, write_config(wd, new, "hann.yaml"))
    assert "gains" not in counts
    # but the fits read the window too: they rerun and rewrite their optima, so the fitted sets' trials
    # rerun (their gains and IP, the co-spectral one of a co-spectral group too), and no other set's
    spectral = [o for o in outputs if o.startswith("results/ip/") and o.endswith("/spectral.parquet")]
    assert spectral and all(o.startswith("results/ip/fitted/") for o in spectral)
    sims = [o for o in outputs if o.startswith("results/sim/")]
    fitted = {o.split("/trial_")[0] for o in sims}
    assert fitted and all(f.startswith("results/sim/fitted/") for f in fitted)
    assert (
        counts["simulate"]
        == len(fitted) * cfg["simulation"]["trials"]
        == counts["gains_fitted"] * cfg["simulation"]["trials"]
    )
    # the filter-method IP of every configured set, and of the sets the workflow adds (delay cells, optima)
    ips = {o.split(", ")[0] for o in outputs if o.startswith("results/ip/") and o.endswith("/summary.parquet")}
    assert {f"results/ip/{p.id}/bands.parquet" for p in _psets(cfg)} < ips and counts["ip"] == len(ips)


def test_editing_a_stage_module_reruns_only_its_rules(study):
    """An edit of a stage module (pipeline/figures.py: the figure rules' stage functions) reruns the rules whose
    stage function is there, and only what follows, although Snakemake does not track the module (the rules'
    stage=stage(...) param: the code of the stage script and of the library modules the stage can import). The
    file's time is put back after each change. A comment alone changes nothing."""
    wd, _, cfgfile = study
    script = wd / workflow_helpers.LIB / "dipbalance/pipeline/figures.py"
    figures = {r for r, s in stage_functions(wd).items() if s.startswith("figures.")}
    assert {"fig4", "fig5", "fig6", "figA1"} <= figures
    original, stat = script.read_text(), script.stat()
    try:
        script.write_text(original + "# a comment\n")
        os.utime(script, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        assert dry_run_jobs(wd, cfgfile)[0] == {}
        script.write_text(original + "_AN_EDIT = 1\n")
        os.utime(script, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        counts, _ = dry_run_jobs(wd, cfgfile)
    finally:
        script.write_text(original)
        os.utime(script, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert counts == {**{r: 1 for r in figures}, "all": 1}
    assert dry_run_jobs(wd, cfgfile)[0] == {}


def test_adding_a_trial_runs_only_the_new_trial(study):
    wd, cfg, _ = study
    new = copy.deepcopy(cfg)
    n = cfg["simulation"]["trials"]
    new["simulation"]["trials"] = n + 1
    counts, outputs = dry_run_jobs(wd, write_config(wd, new, "more.yaml"))
    sims = [o for o in outputs if o.startswith("results/sim/")]
    # every simulated set: the configured ones plus those the workflow adds (fitted optima, delay cells),
    # and the configured ones again under the replicate seed
    n_sets = len(list((wd / "results/sim").glob("*/*")))
    assert n_sets > len(_psets(cfg))
    assert all(s.endswith(f"trial_{n:02d}.parquet") for s in sims), sorted(set(sims))[:5]
    assert counts["simulate"] == n_sets and "gains" not in counts
    assert counts["simulate_replicate"] == len(_psets(cfg)) * len(cfg["report"]["replicate_seeds"])


def test_deleted_trial_file_is_not_regenerated_unless_asked_for(study, tmp_path):
    """Pins what Snakemake 9.27 does with a deleted trial whose consumers are up to date.

    1. `snakemake --cores 2`: nothing (the trial is not regenerated, no consumer reruns, exit 0);
    2. when a consumer has to rerun anyway (here: an analysis edit), the missing trial is simulated
       again first, and only it;
    3. `snakemake <the trial file>`: that one trial job, bit-identical data and metadata; the next
       plain run does nothing *because the file is under 1 MB*: Snakemake records input checksums
       only for files up to --max-checksum-file-size (1,000,000 bytes), and a regenerated input
       newer than its consumers' outputs reruns them unless its checksum matches. The default study's
       trial files (50 s, about 2.2 MB) are over the limit: there the set's ip and everything
       downstream of the tables rerun, as emulated here with a lower limit.
    """
    src, cfg, cfgfile = study
    wd = tmp_path / "wf"
    shutil.copytree(src, wd, symlinks=True)
    shutil.copy(cfgfile, wd / "config/config.yaml")  # a plain `snakemake` runs the tiny study
    pset = _psets(cfg)[0].id
    rel = f"results/sim/{pset}/trial_01.parquet"
    victim = wd / rel
    original = pq.read_table(victim)
    size = victim.stat().st_size
    victim.unlink()
    before = _files(wd)

    r = snakemake(wd, "--cores", "2")
    assert "Nothing to be done" in r.stdout + r.stderr
    assert not victim.exists() and _files(wd) == before

    hann = copy.deepcopy(cfg)
    hann["analysis"]["window"] = "hann"
    counts, outputs = dry_run_jobs(wd, write_config(wd, hann, "hann.yaml"))
    # the deleted trial, and the trials of the fitted sets whose fits read the window (test above)
    sims = [o for o in outputs if o.startswith("results/sim/")]
    assert [o for o in sims if not o.startswith("results/sim/fitted/")] == [rel]
    assert counts["simulate"] == len(sims) == 1 + counts["gains_fitted"] * cfg["simulation"]["trials"]

    r = snakemake(wd, "--cores", "2", rel)
    assert job_counts(r.stdout + r.stderr) == {"simulate": 1}
    regenerated = pq.read_table(victim)
    assert regenerated.equals(original) and regenerated.schema.metadata == original.schema.metadata
    assert {p: m for p, m in _files(wd).items() if p != Path(rel)} == before

    counts, _ = dry_run_jobs(wd)
    assert size < 1_000_000 and counts == {}
    counts, outputs = dry_run_jobs(wd, None, "--max-checksum-file-size", str(size // 2))
    assert counts == {"ip": 1, "spectral": 1, "spectral_tables": 1, **AFTER_A_SET}
    assert sorted(o for o in outputs if o.startswith("results/ip/")) == [
        f"results/ip/{pset}/bands.parquet, results/ip/{pset}/summary.parquet",
        f"results/ip/{pset}/spectral_trials.parquet, results/ip/{pset}/spectral.parquet",
    ]


def test_inspect_prints_metadata_schema_and_summary(study):
    wd, cfg, _ = study
    path = wd / f"results/sim/{_psets(cfg)[0].id}/trial_00.parquet"
    r = subprocess.run(
        [sys.executable, "-m", "dipbalance", "inspect", str(path)],
        capture_output=True,
        text=True,
        check=True,
        env=workflow_helpers.env(wd),
    )
    out = r.stdout
    assert f"rows: {int(cfg['simulation']['fs'] * cfg['simulation']['duration'])}" in out
    assert f"duration: {cfg['simulation']['duration']:g} s" in out
    assert "pset:" in out and "theta_f: float" in out
    line = next(ln for ln in out.splitlines() if ln.startswith("com_z"))
    assert 0.95 < float(line.split()[2]) < 0.98  # mean CoM height near the upright 0.967 m


def test_lint_has_only_software_deployment_findings(study):
    """``snakemake --lint`` finds nothing but, at most, rules without a conda env or container."""
    wd, _, cfgfile = study
    r = snakemake(wd, "--configfile", str(cfgfile), "--lint", check=False)
    text = r.stdout + r.stderr
    findings, where = [], ""
    for ln in text.splitlines():
        if ln.startswith("Lints for "):
            where = ln[len("Lints for ") :].split(" (")[0].rstrip(":")
        elif ln.strip().startswith("* "):
            findings.append((where, ln.strip()[2:].rstrip(":")))
    # every rule is a script: rule without a conda env or container: those findings are expected
    clean = "your workflow is in a good condition" in text
    assert findings or clean, f"lint printed neither findings nor its all-clear:\n{text[-2000:]}"
    others = [f"{w}: {f}" for w, f in findings if "conda environment or container" not in f]
    assert not others, "\n".join(others)


def _table(text: str, heading: str) -> list[list[str]]:
    """The body rows of the first Markdown table under ``## heading``, as lists of cells."""
    part = text.split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in part.splitlines() if ln.startswith("|")][2:]
    return [[c.strip() for c in re.split(r"(?<!\\)\|", r.strip().strip("|"))] for r in rows]


def test_reproduction_report_has_every_claim_row(study):
    wd, cfg, _ = study
    text = (wd / "results/report/reproduction.md").read_text()
    claims = _table(text, "Claims")
    assert [int(c[0]) for c in claims] == list(range(1, 14)) and all(c[1] and c[2] for c in claims)
    bodies = {p.body_model for p in _psets(cfg)}
    results = _table(text, "Results")
    header = text.split("\n## Results\n", 1)[1].split("\n|---", 1)[0].strip().splitlines()[-1]
    n_cols = header.count("|") - 1
    assert n_cols >= 9 and "outcome" in header
    outcome = [c.strip() for c in header.strip("|").split("|")].index("outcome")
    kinds = ("reproduced", "differs", "inconclusive", "n/a")
    for r in results:  # a quantity, a paper value, an outcome for each claim and body model
        assert len(r) == n_cols and r[1] in bodies and r[2] and r[3], r
        assert r[outcome].split(" ")[0].strip("*") in kinds, r
    assert {(int(r[0]), r[1]) for r in results} == {(k, b) for k in range(1, 14) for b in bodies}
    csv = pd.read_csv(wd / "results/tables/claims.csv", keep_default_na=False)  # "n/a" is a verdict
    assert len(csv) == len(results) and set(csv["verdict"]) <= {"reproduced", "differs", "n/a"}
    assert set(csv["outcome"]) <= set(kinds) and set(csv["quantity_kind"]) <= {"continuous", "category"}
    assert set(csv["agreement_kind"]) <= {"bootstrap", "seeds"} and "## Headline" in text
    assert "## Where the paper contradicts itself" in text
    assert "## Beyond the paper: a systematic fit" in text and "## Body-parameter sensitivity" in text
    html = (wd / "results/report.html").read_text(errors="replace")
    assert "reproduction.md" in html
