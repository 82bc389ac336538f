"""A study of one's own recordings alone (config/examples/my_recordings.yaml): the config needs no section of the
paper's study, plans only the recordings stages, and writes under its own folder (config pathvars)."""

from __future__ import annotations

import shutil
import statistics
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from workflow_helpers import ROOT, copy_project, dry_run_jobs, snakemake

from dipbalance.core.errors import ConfigError
from dipbalance.core.recordings import group_curve
from dipbalance.fit.poststroke import group_mean_sd
from dipbalance.pipeline.config import check_config
from dipbalance.report.poststroke import poststroke_markdown
from dipbalance.report.sections import section_from_markdown

SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
EXAMPLE = ROOT / "config/examples/my_recordings.yaml"
OWN_DIR = "studies/my_recordings"
#: the rules of a recordings study without config simulation (workflow/rules/recordings.smk)
OWN_RULES = {
    *("recording_ip", "recording_fit", "poststroke_tables", "fig_poststroke", "fig_records", "poststroke_report", "all")
}


def _load(path):
    return yaml.safe_load(Path(path).read_text())


def test_a_recordings_study_needs_no_section_of_the_papers():
    study = check_config(_load(EXAMPLE), SCHEMA, ROOT)
    assert study.psets == () and set(study.config["recordings"]["groups"]) == {"stroke", "control"}
    assert study.config["figures"] == {"formats": ["png", "pdf"]}  # the schema's default


@pytest.mark.parametrize(
    "drop, message",
    [
        (["fit"], r"^config key \(top level\): missing required key 'fit'$"),
        (
            ["sweeps", "recordings"],
            r"^config key \(top level\): missing required key 'sweeps' or 'recordings' \(a study needs one\)$",
        ),
        (["controller"], r"^config key \(top level\): missing required key 'controller'$"),
    ],
)
def test_a_study_of_the_papers_sets_still_needs_every_section_they_use(drop, message):
    cfg = {k: v for k, v in _load(ROOT / "config/config.yaml").items() if k not in drop}
    with pytest.raises(ConfigError, match=message):
        check_config(cfg, SCHEMA, ROOT)


def test_the_figures_of_the_papers_study_still_need_its_best_fit():
    cfg = _load(ROOT / "config/config.yaml")
    del cfg["figures"]["best_fit"]
    with pytest.raises(ConfigError, match=r"^config key figures: missing required key 'best_fit'$"):
        check_config(cfg, SCHEMA, ROOT)


@pytest.mark.workflow
def test_the_own_study_runs_alone_in_its_own_folder(tmp_path):
    """A copy of the project with the example config alone: the dry run plans only the recordings stages (no set of the
    paper, no trial), the run writes under studies/my_recordings/ only, and the default study's results (here a
    file standing for them) and logs are left as they were."""
    work = copy_project(tmp_path / "proj")
    shutil.copytree(ROOT / "tests/data/recordings", work / "tests/data/recordings")
    (work / "config/config.yaml").unlink()  # the default study's config is not needed
    default = work / "results/tables/poststroke_fits.csv"
    default.parent.mkdir(parents=True)
    default.write_text("the default study's table\n")
    before = default.stat().st_mtime_ns
    counts, outputs = dry_run_jobs(work, Path("config/examples/my_recordings.yaml"))
    assert counts == {r: (2 if r in ("recording_ip", "recording_fit") else 1) for r in OWN_RULES}
    assert outputs and all(o.startswith(f"{OWN_DIR}/results/") for o in outputs), outputs
    snakemake(work, "--configfile", "config/examples/my_recordings.yaml", "--cores", "2")
    assert default.read_text() == "the default study's table\n" and default.stat().st_mtime_ns == before
    assert sorted(p.relative_to(work / "results").as_posix() for p in (work / "results").rglob("*") if p.is_file()) == [
        "tables/poststroke_fits.csv"
    ]
    assert not (work / "logs").exists()
    own = work / OWN_DIR
    for f in (
        "tables/recording_ip.csv",
        "tables/poststroke_fits.csv",
        "report/poststroke.md",
        "figures/fig_poststroke.png",
    ):
        assert (own / "results" / f).is_file(), f
    assert (own / "logs/recordings/tables.log").is_file()
    report = (own / "results/report/poststroke.md").read_text()
    assert report.startswith("# Balance from force-plate recordings\n")
    assert "the groups stroke, control" in report and "post-stroke" not in report.lower()
    # the heights-only group's mass: 22 kg/m^2 x (1.6 m)^2 = 56.32 kg, said in the report
    assert "index of 22 kg/m²" in report and "control (56.3 kg)" in report
    ip = pd.read_csv(own / "results/tables/recording_ip.csv")
    curve = pd.read_csv(own / "results/tables/recording_curve.csv")
    for (g, fk), d in ip.groupby(["group", "f_hz"]):
        got = curve[(curve["group"] == g) & (curve["f_hz"] == fk)].iloc[0]
        for col, suffix in (("ip_ratio", ""), ("ip_m", "_m")):
            mean, sd, n = _three_sd_curve(list(d[col]))
            assert got["n"] == n and got[f"mean{suffix}"] == pytest.approx(mean, rel=1e-12)
            assert got[f"sd{suffix}"] == pytest.approx(sd, rel=1e-12)
    # the IP height: the ratio times the CoM height, recordings.estimator.com_height_factor x the person's height
    heights = {"Stroke 3": 1.525, "Control 4": 1.6}
    com = 0.56 * ip["subject"].map(heights)
    np.testing.assert_allclose(ip["ip_m"], ip["ip_ratio"] * com, rtol=1e-12)


def _three_sd_curve(values):
    """Independently of the library: per frequency, leave out once the values outside mean +/- 3 SD (ddof 1),
    then the mean, SD (ddof 1) and count of the rest."""
    m, s = statistics.mean(values), statistics.stdev(values)
    kept = [v for v in values if m - 3 * s <= v <= m + 3 * s]
    return statistics.mean(kept), statistics.stdev(kept), len(kept)


def test_the_group_curve_table_is_the_mean_and_sd_after_the_3_sd_rule():
    """20 leg-records near 1 and one at 40 per band, their IP heights at a CoM height of 0.9 m: the curve
    (ratio and metres) is that of the 20, as an independent computation of the rule says."""
    rng = np.random.default_rng(29)
    f = [1.0, 2.0, 3.0]
    ratio = np.vstack([rng.normal(1.0, 0.1, (20, 3)), [40.0, 40.0, 40.0]])
    excluded = group_curve(ratio).excluded  # as rule recording_ip marks them
    rows = [
        dict(group="g", record=f"r{i}", leg="l", f_hz=fk, ip_ratio=ratio[i, k], ip_m=0.9 * ratio[i, k])
        | dict(excluded=bool(excluded[i, k]), masked=False)
        for i in range(ratio.shape[0])
        for k, fk in enumerate(f)
    ]
    curve = group_mean_sd(pd.DataFrame(rows))
    for k, fk in enumerate(f):
        mean, sd, n = _three_sd_curve(list(ratio[:, k]))
        assert n == 20
        got = curve[curve["f_hz"] == fk].iloc[0]
        # a mean and SD of 20 values near 1: a few ulps of rounding apart
        assert (
            got["n"] == n
            and got["mean"] == pytest.approx(mean, rel=1e-12)
            and got["sd"] == pytest.approx(sd, rel=1e-12)
        )
        m_mean, m_sd, _ = _three_sd_curve(list(0.9 * ratio[:, k]))
        assert got["mean_m"] == pytest.approx(m_mean, rel=1e-12) and got["sd_m"] == pytest.approx(m_sd, rel=1e-12)


def test_a_heights_only_group_gets_the_mass_of_the_stated_index():
    cfg = _load(EXAMPLE)
    cfg["recordings"]["mass_bmi"] = 25.0
    study = check_config(cfg, SCHEMA, ROOT)
    body = study.config["recordings"]["groups"]["control"]["body"]
    assert body == {"height_m": 1.6, "mass_kg": pytest.approx(25.0 * 1.6**2, rel=1e-15)}
    assert study.masses_from_height == {"control": body["mass_kg"]}
    assert study.config["recordings"]["groups"]["stroke"]["body"] == {"mass_kg": 80.0, "height_m": 1.525}


def test_a_heights_only_mass_is_checked_like_a_given_one():
    cfg = _load(EXAMPLE)
    cfg["recordings"]["mass_bmi"] = 200.0  # 512 kg at 1.6 m
    with pytest.raises(ConfigError, match=r"^config key recordings\.groups\.control\.body\.mass_kg: value 512"):
        check_config(cfg, SCHEMA, ROOT)


def _fit_tables():
    fits = pd.DataFrame(
        [
            dict(group=g, n_subjects=1, n_records=2, estimator="bpf_geom", rmse=0.1, at_bound="")
            | {f"{p}{s}": 0.5 for p in ("beta", "sigma_r", "omega") for s in ("", "_lo", "_hi")}
            | {f"{p}{s}": "" for p in ("beta", "sigma_r", "omega") for s in ("_bound", "_lo_bound", "_hi_bound")}
            for g in ("mine", "theirs")
        ]
    )
    bounds = {f"{p}_bound": "" for p in ("beta", "sigma_r", "omega")}
    subjects = pd.DataFrame(
        [dict(group=g, subject="s", beta=0.5, sigma_r=0.5, omega=0.0, at_bound="") | bounds for g in ("mine", "theirs")]
    )
    return fits, subjects


def test_the_sections_wording_names_the_users_groups_and_keeps_the_post_stroke_one_for_its_groups():
    fits, subjects = _fit_tables()
    sources = {"mine": "my lab", "theirs": "their lab"}
    own = poststroke_markdown(fits, subjects, pd.DataFrame(), sources, 0.95, None, {"poststroke": False})
    assert own.startswith("# Balance from force-plate recordings\n")
    assert "the groups mine, theirs" in own and "- mine: my lab" in own and "post-stroke" not in own.lower()
    assert "body-mass index" not in own  # no mass was taken from a height
    assert section_from_markdown("poststroke", own).title == "Balance from force-plate recordings"
    paper = poststroke_markdown(fits, subjects, pd.DataFrame(), sources, 0.95, None, {"poststroke": True})
    assert paper.startswith("# Post-stroke balance from force-plate recordings\n")
    assert "the post-stroke study of Shiozawa" in paper
    assert paper == poststroke_markdown(fits, subjects, pd.DataFrame(), sources, 0.95)
