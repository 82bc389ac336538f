"""The workflow as Snakemake ships: every workaround off and Snakemake's own local executor (a new interpreter per
job, no warm workers) run the tiny study to the same data as the default profile's run."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from workflow_helpers import copy_project, snakemake

pytestmark = [pytest.mark.workflow, pytest.mark.shipped]

_spec = importlib.util.spec_from_file_location("slurm_compare", Path(__file__).parent / "slurm" / "compare.py")
compare = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compare)


def test_every_workaround_off_and_snakemakes_own_executor_give_the_same_results(tiny_study, tmp_path):
    """The same tables, data and report (recorded timings aside): one machine, one environment (README)."""
    ref, _, cfgfile = tiny_study
    wd = copy_project(tmp_path / "shipped")
    args = ("--configfile", str(cfgfile), "--cores", "2", "--executor", "local")
    r = snakemake(wd, *args, env_extra={"DIPBALANCE_WITHOUT": "gc,sigterm,reevaluation"})
    assert "were written for Snakemake" not in r.stderr  # no patch installed, so no warning either
    problems, counts = compare.tree_differences(ref / "results", wd / "results", ("the warm run", "the shipped run"))
    assert counts[".parquet"] > 50 and not problems, problems
