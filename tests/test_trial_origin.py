"""A trial file is analysed only as the trial it records: every stage that reads a set's trials refuses a file
of another set, another trial or another base seed (``dipbalance.io.read_trial_metadata``), in one line that
names the file, what it records and what the job expected there.

The files are real trials (``pipeline.trials.simulate_to_file``), each of which records its set, trial and seed;
the replaced file is complete Parquet, so only its metadata can tell."""

from __future__ import annotations

import shutil

import pandas as pd
import pytest
from conftest import TABLE1
from workflow_helpers import load_tiny

from dipbalance.core.errors import ArtifactError
from dipbalance.core.recordings import RecordingSettings
from dipbalance.core.study import PSet
from dipbalance.fit.recordings import GroupBody
from dipbalance.io import read_metadata, read_trial_metadata, write_table
from dipbalance.pipeline.analysis import analyse_set
from dipbalance.pipeline.gains import gains_for_set
from dipbalance.pipeline.groups import run_estimator_bias
from dipbalance.pipeline.job import Job
from dipbalance.pipeline.recordings import simulated_recording_ip
from dipbalance.pipeline.spectral import analyse_set_spectral
from dipbalance.pipeline.trials import simulate_to_file

SEED, N = 7, 3
# the tiny study's protocol: long enough for the co-spectral window (5.12 s) and the recordings' lowest band
SIM = {"fs": 1000.0, "duration": 10.0, "sigma2": 10.0, "base_seed": SEED, "angle_bound": 1.0, "on_failure": "record"}
SETS = {"A": PSet("table1", 1e6, 0.3, 0.9), "B": PSet("table1", 1e6, 1.0, 0.9)}
ANALYSIS = load_tiny()["analysis"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """Sets A and B with N trials each under SEED, and trial 1 of A under SEED + 1: {name: (gains, [trials])}."""
    root = tmp_path_factory.mktemp("origin")
    out = {}
    for name, ps in SETS.items():
        gains = root / f"gains_{name}.json"
        gains_for_set(ps.as_dict(), dict(TABLE1), [1.0] * 4, gains, fs=SIM["fs"])
        trials = [root / name / f"trial_{k:02d}.parquet" for k in range(N)]
        for k, p in enumerate(trials):
            simulate_to_file(gains, k, SIM, p)
        out[name] = (gains, trials)
    simulate_to_file(out["A"][0], 1, {**SIM, "base_seed": SEED + 1}, root / "other_seed.parquet")
    return root, out


def _job(trials, gains, output, **params) -> Job:
    """The job of a stage that reads ``trials`` (simulated under ``SEED``) and ``gains``."""
    params = {"analysis": ANALYSIS, "simulation": {"base_seed": SEED}, **params}
    return Job(input={"trials": trials, "gains": gains}, output=output, params=params)


def _stage(stage: str, gains, trials, tmp) -> list:
    """Run one stage that reads the trials of set A; its outputs."""
    if stage == "ip":
        out = [tmp / "bands.parquet", tmp / "summary.parquet"]
        analyse_set(_job(trials, gains, {"bands": out[0], "summary": out[1]}))
    elif stage == "spectral":
        out = [tmp / "trials.parquet", tmp / "spectral.parquet"]
        analyse_set_spectral(_job(trials, gains, {"trials": out[0], "summary": out[1]}))
    elif stage == "estimator_bias":
        out = [tmp / "bias.csv", tmp / "bias.png"]
        run_estimator_bias(_job(trials, [gains], {"table": out[0], "figures": out[1:]}, figures={}))
    else:  # recording_sim
        out = [tmp / "sim.parquet"]
        body = GroupBody.from_config("table1", dict(TABLE1), RecordingSettings().com_height_factor)
        simulated_recording_ip("g", trials, SETS["A"].id, SEED, RecordingSettings(), body, out[0])
    return out


def _replace(study, tmp_path, how: str):
    """Set A's trials with trial_01.parquet replaced as ``how`` says; (gains, trials, what the file records)."""
    root, sets = study
    gains, trials = sets["A"]
    local = [tmp_path / p.name for p in trials]
    for src, dst in zip(trials, local):
        shutil.copy(src, dst)
    a, b = SETS["A"].id, SETS["B"].id
    if how == "another set":
        shutil.copy(sets["B"][1][1], local[1])
        records = f"trial 1 of set {b} (base seed {SEED})"
    elif how == "another seed":
        shutil.copy(root / "other_seed.parquet", local[1])
        records = f"trial 1 of set {a} (base seed {SEED + 1})"
    elif how == "another trial":  # the set's own trial 2, moved to the name of trial 1
        shutil.copy(trials[2], local[1])
        records = f"trial 2 of set {a} (base seed {SEED})"
    else:  # a Parquet file that is no trial
        write_table(pd.DataFrame({"x": [1.0]}), local[1])
        records = "no set, trial or seed"
    return gains, local, records


STAGES = ["ip", "spectral", "estimator_bias", "recording_sim"]
HOW = ["another set", "another seed", "another trial", "no metadata"]


@pytest.mark.parametrize("how", HOW)
@pytest.mark.parametrize("stage", STAGES)
def test_every_stage_that_reads_trials_refuses_a_replaced_file_naming_both(study, tmp_path, stage, how):
    gains, trials, records = _replace(study, tmp_path, how)
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(ArtifactError) as e:
        _stage(stage, gains, trials, out)
    a = SETS["A"].id
    assert str(e.value) == (
        f"trial file {trials[1]} records {records}, but this job reads trial 1 of set {a} (base seed {SEED}) "
        f"there: it was copied or moved from elsewhere. Delete it and rerun this job, which simulates it again."
    )
    assert not list(out.iterdir())  # nothing written


@pytest.mark.parametrize("stage", STAGES)
def test_every_stage_reads_its_own_trials(study, tmp_path, stage):
    """The control: the same stages on the set's own files run and write their outputs."""
    _, sets = study
    gains, trials = sets["A"]
    assert all(p.is_file() for p in _stage(stage, gains, trials, tmp_path))


def test_read_trial_metadata_returns_each_files_metadata_in_order(study):
    _, sets = study
    _, trials = sets["B"]
    metas = read_trial_metadata(trials, SETS["B"].id, SEED)
    assert [(m["pset"], m["trial"], m["base_seed"]) for m in metas] == [(SETS["B"].id, k, SEED) for k in range(N)]
    assert metas == [read_metadata(p) for p in trials]
