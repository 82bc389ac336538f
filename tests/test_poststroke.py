"""Tests of the post-stroke study's config section and aggregate stages (dipbalance.pipeline.config
check_recordings, dipbalance.fit.poststroke, RecordingGroup/FitSettings/GroupBody.from_config): the schema
defaults are the source's settings, every bad input is one error naming the key and file, a glob of the
shipped raw text files gives the IP of the Parquet copies, the comparisons and the group curve against
direct computations; and (marker workflow) the tiny study's artifacts."""

from __future__ import annotations

import contextlib
import copy

import numpy as np
import pandas as pd
import pytest
import yaml
from workflow_helpers import ROOT

from dipbalance.core.anthropometry import body_from_anthropometry
from dipbalance.core.errors import ConfigError
from dipbalance.core.model import body_from_config
from dipbalance.core.recordings import RecordingSettings, group_curve
from dipbalance.fit.poststroke import comparisons, group_mean_sd
from dipbalance.fit.recordings import (
    PARAMS,
    SOURCE_ALPHA,
    SOURCE_GRID,
    FitSettings,
    GroupBody,
    effect_vs_reference,
    paired_comparison,
    recording_model,
)
from dipbalance.io import read_table
from dipbalance.pipeline import recordings as stage
from dipbalance.pipeline.config import check_config
from dipbalance.pipeline.job import Job
from dipbalance.recordings_io import RecordingGroup
from dipbalance.report.poststroke import poststroke_markdown

SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
TINY = yaml.safe_load((ROOT / "config/test/tiny.yaml").read_text())


def _check(cfg):
    return check_config(cfg, SCHEMA, ROOT).config


def _with(edit) -> dict:
    cfg = copy.deepcopy(TINY)
    edit(cfg["recordings"])
    return cfg


# ============================================================================ defaults = the source
def test_schema_defaults_are_the_source_settings():
    """An omitted estimator and fit section give RecordingSettings() (the post-stroke analysis) and the
    24,192-cell grid of fit.recordings.SOURCE_GRID (both typed in from the source independently)."""
    cfg = _with(lambda r: (r.pop("estimator"), r.pop("fit"), r.pop("comparison")))
    rec = _check(cfg)["recordings"]
    assert RecordingSettings.from_config(rec["estimator"]) == RecordingSettings()
    fs = FitSettings.from_config(rec["fit"])
    assert fs.grid == SOURCE_GRID and np.prod(fs.grid.shape) == 24192 and fs.alpha == SOURCE_ALPHA
    assert (fs.n_boot, fs.seed) == (200, 22)
    assert rec["comparison"]["paired"] == ["paretic", "nonparetic"] and rec["comparison"]["reference"] == "controls"
    default = _check(yaml.safe_load((ROOT / "config/config.yaml").read_text()))["recordings"]
    assert default["estimator"] == rec["estimator"] and default["fit"] == rec["fit"]
    assert list(default["groups"]) == ["paretic", "nonparetic", "controls"]


def test_fit_settings_body_from_mass_and_height_or_a_body_model():
    rec = _check(TINY)["recordings"]
    factor = rec["estimator"]["com_height_factor"]
    assert factor == 0.56
    a = GroupBody.from_config({"mass_kg": 86.0, "height_m": 1.69}, None, factor)
    body, com = a.body, a.com_height
    assert body == body_from_anthropometry(86.0, 1.69) and com == pytest.approx(0.56 * 1.69, rel=1e-15)
    spec = TINY["body_models"]["table1"]
    b = GroupBody.from_config("table1", spec, factor)
    body, com = b.body, b.com_height
    assert body == body_from_config("table1", spec) and com == body.com_height_upright


# ============================================================================ bad input: one error, key and file
def _missing_manifest(r):
    r["groups"]["paretic"]["files"]["manifest"] = "config/test/no_such.csv"


def _misnamed_column(r):
    r["groups"]["paretic"]["columns"]["paretic"]["cop"] = "paretic COP (m)"


def _unknown_reference(r):
    r["comparison"]["reference"] = "control"


def _descending_grid(r):
    r["fit"]["omega"] = [0.5, 0.0]


def _unknown_body(r):
    r["groups"]["controls"]["body"] = "tabel1"


def _band_too_wide(r):
    r["estimator"]["bands"]["bandwidth"] = 2.5


def _manifest_and_glob(r):
    r["groups"]["paretic"]["files"]["glob"] = "x/*.txt"


@pytest.mark.parametrize(
    "edit, pattern",
    [
        (_missing_manifest, r"^manifest .*no_such\.csv: cannot be read"),
        (
            _misnamed_column,
            r"^recording .*stroke_0\.parquet: no column \['paretic COP \(m\)'\]"
            r"; columns found: \['time \(s\)'",
        ),
        (_unknown_reference, r"recordings\.comparison\.reference: value \"control\" is not a recordings group"),
        (_descending_grid, r"recordings\.fit\.omega: value \[0\.5, 0\.0\] is not strictly increasing"),
        (_unknown_body, r"recordings\.groups\.controls\.body: value \"tabel1\" .* did you mean 'table1'"),
        (_band_too_wide, r"recordings\.estimator\.bands\.bandwidth: 2\.5"),
        (_manifest_and_glob, r"recordings\.groups\.paretic\.files"),
    ],
)
def test_bad_recordings_config_is_one_error_naming_key_and_file(edit, pattern):
    with pytest.raises(ConfigError, match=pattern):
        _check(_with(edit))


def _manifest_copy(tmp_path, rows: str):
    p = tmp_path / "m.csv"
    p.write_text("subject,trial,path,height_m\n" + rows)
    return p


def test_missing_record_and_missing_height_are_named(tmp_path):
    rec = ROOT / "config/recordings/poststroke/poststroke/stroke_0.parquet"
    for rows, pattern in (
        (f"S,0,{tmp_path}/gone.parquet,1.7\n", r"^recording .*gone\.parquet: does not exist \(subject 'S'\)"),
        (f"S,0,{rec},\n", r"^manifest .*m\.csv: line 2 \(subject 'S'\) has height_m ''"),
    ):
        m = _manifest_copy(tmp_path, rows)
        cfg = _with(lambda r, m=m: r["groups"]["paretic"]["files"].update(manifest=str(m)))
        with pytest.raises(ConfigError, match=pattern):
            _check(cfg)


# ============================================================================ glob + pattern + heights, text
def test_a_glob_of_the_raw_text_files_gives_the_ip_of_the_parquet_copies(tmp_path):
    """tests/data/recordings/Stroke 3.txt through a glob, a file-name pattern and heights.txt (format text)
    against the shipped stroke_3.parquet through the manifest: the same subject, height and IP, bit for bit."""

    def to_glob(r):
        g = r["groups"]["paretic"]
        g["files"] = {
            "glob": "tests/data/recordings/Stroke*.txt",
            "pattern": r"(?P<subject>Stroke \d+)\.txt",
            "heights": "config/recordings/poststroke/heights.txt",
            "subject_label": "{subject}",
        }
        g["format"] = "text"

    spec = _check(_with(to_glob))["recordings"]
    settings = RecordingSettings.from_config(spec["estimator"])
    params = {"group": spec["groups"]["paretic"], "recordings": spec}
    job = Job(output={"ip": tmp_path / "a.parquet"}, params=params, wildcards={"group": "paretic"})
    with contextlib.chdir(ROOT):  # the stage reads the group's files relative to the working directory
        text = stage.run_recording_ip(job)
    assert set(text["subject"]) == {"Stroke 3"}
    full = RecordingGroup(
        "paretic",
        str(ROOT / "config/recordings/poststroke/poststroke.csv"),
        RecordingGroup.from_config("p", _check(TINY)["recordings"]["groups"]["paretic"], spec).source,
        ("paretic",),
        "error",
    )
    ref = stage.group_ip_trials(full, settings, tmp_path / "c.parquet")
    np.testing.assert_array_equal(text["ip_ratio"], ref[ref["subject"] == "Stroke 3"]["ip_ratio"])


# ============================================================================ aggregates
def test_group_mean_sd_is_the_group_curve():
    rng = np.random.default_rng(3)
    recs = rng.normal(1.0, 0.1, (15, 4))
    recs[2, 1] = 9.0  # excluded by the 3-SD rule
    gc = group_curve(recs)
    rows = [
        dict(group="g", f_hz=f, ip_ratio=recs[i, k], excluded=gc.excluded[i, k])
        for i in range(15)
        for k, f in enumerate([1.0, 1.5, 2.0, 2.5])
    ]
    out = group_mean_sd(pd.DataFrame(rows))
    np.testing.assert_allclose(out["mean"], gc.mean, rtol=1e-14)
    np.testing.assert_allclose(out["sd"], gc.sd, rtol=1e-12)
    assert out["n"].tolist() == [15, 14, 15, 15]


def _subjects() -> pd.DataFrame:
    rng = np.random.default_rng(5)
    rows = []
    for g, n, shift in (("paretic", 8, 0.5), ("nonparetic", 8, 0.0), ("controls", 10, 0.0)):
        for i in range(n):
            s = f"S{i}" if g != "controls" else f"C{i}"
            rows.append({"group": g, "subject": s, **{p: 1.0 + shift + rng.normal(0, 0.3) for p in PARAMS}})
    return pd.DataFrame(rows)


def test_comparisons_are_the_paired_and_reference_functions_on_matched_subjects():
    subj = _subjects().sample(frac=1.0, random_state=1)  # order must not matter: pairs matched by subject
    cmp = {"paired": ["paretic", "nonparetic"], "reference": "controls", "n_boot": 300, "seed": 4, "confidence": 0.9}
    out = comparisons(subj, cmp)
    assert len(out) == 3 * 3 and set(out["comparison"]) == {"paired", "vs_reference"}
    a = subj[subj.group == "paretic"].set_index("subject").sort_index()
    b = subj[subj.group == "nonparetic"].set_index("subject").sort_index()
    want = paired_comparison(a["beta"].to_numpy(), b["beta"].to_numpy(), np.random.default_rng(4), 300, 0.9)
    got = out[(out.comparison == "paired") & (out.parameter == "beta")].iloc[0]
    for k, v in want.items():
        assert got[k] == pytest.approx(v, rel=1e-12), k
    ref = effect_vs_reference(b["omega"].to_numpy(), subj[subj.group == "controls"]["omega"].to_numpy(), alpha=0.1)
    got = out[(out.group == "nonparetic") & (out.parameter == "omega")].iloc[0]
    assert got["hedges_g"] == pytest.approx(ref["hedges_g"], rel=1e-12)
    none = comparisons(subj, {**cmp, "paired": None, "reference": None})
    assert none.empty


def test_comparisons_are_holm_adjusted_over_every_row():
    """A hand-worked case with exact p values: six subjects per group, the paretic leg above the non-paretic in
    every subject and parameter (exact Wilcoxon p = 2 / 2^6 = 0.03125), the paretic group above and the
    non-paretic below every control (exact U test p = 2 / C(12, 6) = 2 / 924). Holm over the 9 rows: the six
    smallest p times 9 (the running maximum keeps the first product) = 18 / 924; the three paired ones times
    3, 2, 1, the running maximum 3 x 0.03125 = 0.09375. The report's wording follows the adjusted p."""
    i = np.arange(6)
    rows = [{"group": "controls", "subject": f"C{k}", **{p: 10 + 0.1 * k for p in PARAMS}} for k in i]
    rows += [{"group": "paretic", "subject": f"S{k}", **{p: 20 + 0.1 * k for p in PARAMS}} for k in i]
    rows += [{"group": "nonparetic", "subject": f"S{k}", **{p: 5 + 0.13 * k for p in PARAMS}} for k in i]
    cmp = {"paired": ["paretic", "nonparetic"], "reference": "controls", "n_boot": 100, "seed": 1, "confidence": 0.95}
    out = comparisons(pd.DataFrame(rows), cmp)
    paired = out["comparison"] == "paired"
    np.testing.assert_allclose(out.loc[paired, "wilcoxon_p"], 2 / 2**6, rtol=1e-12)
    np.testing.assert_allclose(out.loc[~paired, "mwu_p"], 2 / 924, rtol=1e-12)
    np.testing.assert_allclose(out.loc[paired, "holm_p"], 3 * 2 / 2**6, rtol=1e-12)
    np.testing.assert_allclose(out.loc[~paired, "holm_p"], 9 * 2 / 924, rtol=1e-12)
    subj = pd.DataFrame(rows).assign(at_bound="", **{f"{p}_bound": "" for p in PARAMS})
    text = poststroke_markdown(_fits(), subj, out, {"paretic": "a", "nonparetic": "a", "controls": "b"}, 0.95)
    assert text.count("Wilcoxon p = 0.031, Holm-adjusted p = 0.094: not significant after Holm's correction") == 3
    assert text.count("Holm-adjusted p = 0.019: differs after Holm's correction (adjusted p < 0.05)") == 6


def _fits() -> pd.DataFrame:
    """Group fits as the fit stage writes them: every profile end a threshold crossing but omega's lower one,
    open at the edge of its valid region (the optimum there); sigma_r's upper end set by omega's edge."""
    row = {"n_subjects": 8, "n_records": 8, "rmse": 0.02, "at_bound": "omega"} | {p: 0.5 for p in PARAMS}
    row |= {f"{p}_{e}": 0.4 for p in PARAMS for e in ("lo", "hi", "boot_lo", "boot_hi")}
    row |= {f"{p}_{e}": "" for p in PARAMS for e in ("bound", "lo_bound", "hi_bound")}
    row |= {"omega": -0.9998, "omega_lo": -0.9998, "omega_bound": "valid_min", "omega_lo_bound": "valid_min"}
    row |= {"sigma_r_hi_bound": "omega:valid_min"}
    return pd.DataFrame([{"group": g} | row for g in ("paretic", "nonparetic", "controls")])


def test_report_names_every_group_and_what_is_not_shown():
    subj = _subjects()
    subj["at_bound"] = ""
    for p in PARAMS:
        subj[f"{p}_bound"] = ""
    fits = _fits()
    cmp = comparisons(
        subj,
        {"paired": ["paretic", "nonparetic"], "reference": "controls", "n_boot": 100, "seed": 1, "confidence": 0.95},
    )
    text = poststroke_markdown(fits, subj, cmp, {"paretic": "src A", "nonparetic": "src A", "controls": "src B"}, 0.95)
    assert text.startswith("# Post-stroke balance")
    assert "- controls: src B" in text and "Not shown" in text
    assert text.count("| omega at R edge |\n") == 3 and "within people (n = 8)" in text
    assert text.count("-0.9998 (profile -0.9998 [R edge] to 0.4;") == 3
    assert text.count("(profile 0.4 to 0.4 [omega at R edge];") == 3


# ============================================================================ the tiny study
@pytest.mark.workflow
def test_tiny_study_poststroke_artifacts(tiny_study):
    wd, cfg, _ = tiny_study
    names = list(cfg["recordings"]["groups"])
    ip = read_table(wd / "results/tables/recording_ip.csv")
    assert list(ip.columns) == stage.IP_COLUMNS and list(ip["group"].unique()) == names
    assert ip.groupby("group")["record"].nunique().to_dict() == {"paretic": 3, "nonparetic": 3, "controls": 6}
    assert set(ip.loc[ip.group == "controls", "leg"]) == {"dominant", "non-dominant"}
    for g in names:
        assert (wd / f"results/recordings/{g}/ip_trials.parquet").is_file()
    fits = read_table(wd / "results/tables/poststroke_fits.csv")
    assert fits["group"].tolist() == names
    # the refined fit's RMSE is that of its closed form (curve.parquet, at the bands) against the group curve
    curves = group_mean_sd(ip)
    rec = _check(cfg)["recordings"]
    for row in fits.to_dict("records"):
        g = row["group"]
        model = read_table(wd / f"results/recordings/{g}/curve.parquet")
        at = model[model["at_data"]].sort_values("f_hz")
        data = curves[curves.group == g].sort_values("f_hz")
        np.testing.assert_array_equal(at["f_hz"], data["f_hz"])
        assert np.sqrt(np.mean((at["ip_ratio"].to_numpy() - data["mean"].to_numpy()) ** 2)) == pytest.approx(
            row["rmse"], rel=1e-9
        )
        body = GroupBody.from_config(
            rec["groups"][g]["body"], cfg["body_models"].get(str(rec["groups"][g]["body"])), 0.56
        )
        model = recording_model(body, 1e6, at["f_hz"].to_numpy())
        direct = model.ratio(row["beta"], [row["sigma_r"]], row["omega"])[0]
        np.testing.assert_allclose(at["ip_ratio"], direct, rtol=1e-12)
        for p in PARAMS:
            assert min(rec["fit"][p]) <= row[p] <= max(rec["fit"][p])
    subj = read_table(wd / "results/tables/poststroke_subject_fits.csv")
    assert subj.groupby("group").size().to_dict() == {"paretic": 3, "nonparetic": 3, "controls": 3}
    cmp = read_table(wd / "results/tables/poststroke_comparisons.csv")
    assert (cmp.loc[cmp.comparison == "paired", "n_pairs"] == 3).all() and len(cmp) == 9
    section = (wd / "results/report/poststroke.md").read_text()
    assert section.splitlines()[0] in (wd / "results/report/reproduction.md").read_text()
    # no record is bad: the skipped tables hold their header only, and the report no such subsection
    header = ",".join(stage.SKIPPED_COLUMNS) + "\n"
    assert (wd / "results/tables/recording_skipped.csv").read_text() == header
    assert all((wd / f"results/recordings/{g}/skipped.csv").read_text() == header for g in names)
    assert "Records left out" not in section
    assert (wd / "results/figures/fig_poststroke.png").stat().st_size > 10_000
