"""A study of one's own recordings alone (config/examples/my_recordings.yaml): the config needs no section of the
paper's study, plans only the recordings stages, and writes under its own folder (config pathvars)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from workflow_helpers import ROOT, copy_project, dry_run_jobs, snakemake

from dipbalance.core.errors import ConfigError
from dipbalance.pipeline.config import check_config

SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
EXAMPLE = ROOT / "config/examples/my_recordings.yaml"
OWN_DIR = "studies/my_recordings"
#: the rules of a recordings study without config simulation (workflow/rules/recordings.smk)
OWN_RULES = {"recording_ip", "recording_fit", "poststroke_tables", "fig_poststroke", "poststroke_report", "all"}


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
    """A copy of the project with the example config: the dry run plans only the recordings stages (no set of the
    paper, no trial), the run writes under studies/my_recordings/ only, and the default study's results (here a
    file standing for them) and logs are left as they were."""
    work = copy_project(tmp_path / "proj")
    shutil.copytree(ROOT / "tests/data/recordings", work / "tests/data/recordings")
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
