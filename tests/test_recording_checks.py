"""Bad recordings, found before any job: the config check (pipeline.config.check_recordings) on a group of three
text records in a temporary directory, one of them bad in one of twelve ways, gives one line naming the file, the
line as an editor numbers it (the header is line 1), the time, the value and what is allowed; the job (rule
recording_ip's stage, run without the check) gives the same line; with ``on_bad_record: skip`` the bad record is
left out, listed with its reason and counted, and the other records' results are those of the group without it.
Also: a glob that also matches the heights file or a file the pattern does not match, heights and masses in the
wrong unit, the cache of the checks, the length check against the estimator's own filter, the report's list of
skipped records, and (marker workflow) the same through real Snakemake runs."""

from __future__ import annotations

import contextlib
import copy
import os
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from workflow_helpers import ROOT, copy_project, snakemake, write_config

from dipbalance.core.bands import SOURCE_BANDS, RecordingSettings
from dipbalance.core.errors import ConfigError, RecordingError
from dipbalance.core.recordings import bandpass_ba, matlab_padlen
from dipbalance.io import read_table
from dipbalance.pipeline import recordings as stage
from dipbalance.pipeline.config import check_config
from dipbalance.pipeline.job import Job
from dipbalance.pipeline.poststroke import poststroke_tables
from dipbalance.recordings_io import (
    RecordCheckCache,
    RecordingGroup,
    check_record,
    implausible,
    read_columns,
    read_manifest,
)
from dipbalance.report.poststroke import poststroke_markdown

SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
TINY = yaml.safe_load((ROOT / "config/test/tiny.yaml").read_text())
#: three shipped post-stroke records (100 Hz, 15 s: 1502, 1501, 1501 samples), written as text like the raw files
SOURCES = [ROOT / f"config/recordings/poststroke/poststroke/stroke_{i}.parquet" for i in range(3)]
HEIGHTS = ["1.660000", "1.780000", "1.650000"]
LEG = {"paretic": {"fap": "paretic Fap (N)", "fvert": "paretic Fvert (N)", "cop": "paretic CPap (m)"}}
COLUMNS = ["time (s)", "paretic Fap (N)", "paretic Fvert (N)", "paretic CPap (m)"]


def _text_lines(path: Path) -> list[str]:
    """A record's lines as in the raw files: a tab-separated header, then six decimals per cell."""
    cols = read_columns(path, "parquet", COLUMNS)
    rows = np.column_stack([cols[c] for c in COLUMNS])
    return ["\t".join(COLUMNS), *("\t".join(f"{v:.6f}" for v in r) for r in rows)]


def _set(lines: list[str], line: int, column: str, text: str) -> list[str]:
    """``lines`` with the cell of ``column`` on editor line ``line`` replaced by ``text``."""
    out = list(lines)
    cells = out[line - 1].split("\t")
    cells[COLUMNS.index(column)] = text
    out[line - 1] = "\t".join(cells)
    return out


def _shift_time(lines: list[str], first: int, by: float) -> list[str]:
    out = list(lines)
    for k in range(first - 1, len(out)):
        cells = out[k].split("\t")
        cells[0] = f"{float(cells[0]) + by:.6f}"
        out[k] = "\t".join(cells)
    return out


def _drop_column(lines: list[str], column: str) -> list[str]:
    k = COLUMNS.index(column)
    return ["\t".join(c for j, c in enumerate(line.split("\t")) if j != k) for line in lines]


def _write_group(folder: Path, edit=None, heights=None, records=(0, 1, 2)) -> Path:
    """``rec_<i>.txt`` (subject ``S<i>``) for ``records`` and ``heights.txt``; ``edit`` applied to rec_1's lines,
    ``heights`` replacing the heights' lines."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in records:
        lines = _text_lines(SOURCES[i])
        if i == 1 and edit is not None:
            lines = edit(lines)
        (folder / f"rec_{i}.txt").write_text("".join(f"{line}\n" for line in lines))
    (folder / "heights.txt").write_text("".join(f"S{i}\t{h}\n" for i, h in enumerate(heights or HEIGHTS)))
    return folder


def _config(folder: Path, glob: str = "rec_*.txt", **group) -> dict:
    """The tiny study with one recordings group ``g`` of the text records in ``folder``."""
    cfg = copy.deepcopy(TINY)
    rec = cfg["recordings"]
    rec["comparison"].update(paired=None, reference=None)
    rec["reliability"] = {"enabled": False}  # its group, controls, is not among these groups
    files = {"glob": f"{folder}/{glob}", "pattern": r"rec_(?P<subject>\d+)\.txt", "heights": f"{folder}/heights.txt"}
    spec = {"files": {**files, "subject_label": "S{subject}"}, "format": "text", "time": "time (s)", "columns": LEG}
    rec["groups"] = {"g": {**spec, "body": {"mass_kg": 86.0, "height_m": 1.69}, "source": "test", **group}}
    return cfg


def _check(cfg: dict):
    return check_config(cfg, SCHEMA, ROOT)


def _skipping(cfg: dict) -> dict:
    cfg["recordings"]["on_bad_record"] = "skip"
    return cfg


def _run(cfg: dict, tmp: Path, name: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Rule recording_ip's stage on group ``g`` of a checked config: ``(ip_trials, skipped)``."""
    rec = _check(cfg).config["recordings"]
    out, skipped = tmp / f"{name}_ip.parquet", tmp / f"{name}_skipped.csv"
    ip = _recording_ip(rec["groups"]["g"], rec, out, skipped)
    return ip, pd.read_csv(skipped)


def _recording_ip(spec: dict, recordings: dict, out, skipped):
    """Rule recording_ip's stage (its job) on the group ``g`` of spec ``spec``, run in the project's root."""
    job = Job(
        output={"ip": out, "skipped": skipped},
        params={"group": spec, "recordings": recordings},
        wildcards={"group": "g"},
    )
    with contextlib.chdir(ROOT):
        return stage.run_recording_ip(job)


# ============================================================================ the twelve kinds
R1 = r"recording \S*/bad/rec_1\.txt"
#: (kind, edit of rec_1's lines, the config key below the group, the record's one line)
KINDS = [
    (
        "missing column",
        lambda ls: _drop_column(ls, "paretic CPap (m)"),
        "columns",
        rf"{R1}: no column \['paretic CPap \(m\)'\] in its header \(line 1\); columns found: \['time \(s\)', "
        r"'paretic Fap \(N\)', 'paretic Fvert \(N\)'\]",
    ),
    (
        "NaN",
        lambda ls: _set(ls, 1000, "paretic Fap (N)", "NaN"),
        "files",
        rf"{R1}: line 1000 \(t = 9\.98 s\): paretic Fap \(N\) is 'NaN'; finite numbers required",
    ),
    (
        "infinite value",
        lambda ls: _set(ls, 700, "paretic CPap (m)", "inf"),
        "files",
        rf"{R1}: line 700 \(t = 6\.98 s\): paretic CPap \(m\) is 'inf'; finite numbers required",
    ),
    (
        "non-increasing time",
        lambda ls: _set(ls, 500, "time (s)", "4.970000"),
        "files",
        rf"{R1}: line 500: time does not increase \(4\.97 s then 4\.97 s\); times must increase strictly",
    ),
    (
        "time gap",
        lambda ls: _shift_time(ls, 1002, 0.5),
        "files",
        rf"{R1}: line 1002 \(t = 10\.5 s\): time step 0\.51 s \(from 9\.99 s\), the record's median step 0\.01 s: "
        r"non-uniform time; resample it first",
    ),
    (
        "foot off its plate",
        lambda ls: _set(ls, 1200, "paretic Fvert (N)", "0.000000"),
        "files",
        rf"{R1}: line 1200 \(t = 11\.98 s\): leg 'paretic' vertical force 0 N <= 0: the foot is off its plate; "
        r"a leg's Fvert must stay > 0",
    ),
    (
        "too short",
        lambda ls: ls[:501],
        "files",
        rf"{R1}: 500 samples \(5 s at 100 Hz\) keep 441 after trimming; the lowest band \(0\.75 Hz\) needs at least "
        r"667 \(5 cycles\) and the filter more than 12",
    ),
    (
        "empty file",
        lambda ls: [],
        "files",
        rf"{R1}: the file is empty; a record needs a header line and one line per sample",
    ),
    (
        "header only",
        lambda ls: ls[:1],
        "files",
        rf"{R1}: line 1 is its header and no data line follows; a record needs one line per sample",
    ),
    (
        "text in a number column",
        lambda ls: _set(ls, 1300, "paretic Fvert (N)", "abc"),
        "files",
        rf"{R1}: line 1300 \(t = 12\.98 s\): paretic Fvert \(N\) is 'abc', not a number; numbers required",
    ),
]
#: the eleventh kind, a height in cm: the heights file's line 2 is S1's
CM_HEIGHT = (
    rf"{R1}: subject 'S1' has height 162 \(heights \S*/bad/heights\.txt, line 2\), which is not a height in "
    r"metres \(0\.5-2\.5 m\): a height in cm\?"
)
CM_HEIGHTS = [HEIGHTS[0], "162", HEIGHTS[2]]
IDS = [k[0] for k in KINDS] + ["height in cm"]
CASES = [(edit, sub, line) for _, edit, sub, line in KINDS] + [(None, "files", CM_HEIGHT)]


def _bad_group(tmp_path, edit) -> Path:
    return _write_group(tmp_path / "bad", edit, CM_HEIGHTS if edit is None else None)


@pytest.mark.parametrize("edit, sub, line", CASES, ids=IDS)
def test_each_kind_is_one_line_before_any_job(tmp_path, edit, sub, line):
    cfg = _config(_bad_group(tmp_path, edit))
    with pytest.raises(ConfigError) as e:
        _check(cfg)
    msg = str(e.value)
    assert "\n" not in msg and msg.endswith(" (on_bad_record: skip leaves such a record out)")
    assert not msg.startswith("config key"), msg  # a bad file is named as a file, not as a config key
    core = msg.removesuffix(" (on_bad_record: skip leaves such a record out)")
    assert re.fullmatch(line, core), (line, core)


@pytest.mark.parametrize("edit, sub, line", CASES, ids=IDS)
def test_the_job_gives_the_same_line(tmp_path, edit, sub, line):
    """Rule recording_ip's stage, run on the group without the config check: the same record line (the job's
    estimator names the leg of a record too short)."""
    cfg = _config(_bad_group(tmp_path, edit))
    spec = cfg["recordings"]["groups"]["g"]
    with pytest.raises(RecordingError) as e:
        _recording_ip(spec, cfg["recordings"], tmp_path / "ip.parquet", tmp_path / "s.csv")
    msg = str(e.value).replace(", leg 'paretic': ", ": ")
    assert re.fullmatch(line, msg), (line, msg)


@pytest.mark.parametrize("edit, sub, line", CASES, ids=IDS)
def test_skip_leaves_the_record_out_lists_it_and_the_rest_is_unchanged(tmp_path, edit, sub, line):
    bad = _config(_bad_group(tmp_path, edit))
    study = _check(_skipping(copy.deepcopy(bad)))
    (note,) = study.notices
    head = "recordings group 'g': left out (on_bad_record: skip): "
    assert note.startswith(head) and re.fullmatch(line, note.removeprefix(head)), note
    ip, skipped = _run(_skipping(bad), tmp_path, "bad")
    assert skipped.to_dict("records")[0] | {"reason": ""} == {
        "group": "g",
        "record": "rec_1",
        "subject": "S1",
        "trial": 0,
        "path": str(tmp_path / "bad/rec_1.txt"),
        "reason": "",
    }
    # the job names the leg of a record too short for the estimator
    assert len(skipped) == 1 and skipped["reason"][0].replace(", leg 'paretic': ", ": ") == note.removeprefix(head)
    # the group without the bad file: the same table, bit for bit (the 3-SD flags are over the other records)
    clean = _config(_write_group(tmp_path / "clean", records=(0, 2)))
    ref, none = _run(clean, tmp_path, "clean")
    assert none.empty and list(none.columns) == stage.SKIPPED_COLUMNS
    assert set(ip["record"]) == {"rec_0", "rec_2"}
    pd.testing.assert_frame_equal(ip, ref)


def test_the_group_setting_overrides_the_section(tmp_path):
    folder = _bad_group(tmp_path, KINDS[1][1])
    assert len(_check(_config(folder, on_bad_record="skip")).notices) == 1  # section: error
    skip = r"\(on_bad_record: skip leaves such a record out\)$"
    with pytest.raises(ConfigError, match=r"^recording \S*/bad/rec_1\.txt: line 1000 .*" + skip):
        _check(_skipping(_config(folder, on_bad_record="error")))


def test_every_record_bad_is_the_groups_error_also_when_skipping(tmp_path):
    folder = _write_group(tmp_path / "bad", records=(1,), edit=KINDS[1][1])
    with pytest.raises(ConfigError, match=r"groups\.g\.files: every record of the group is bad \(1\); the first: "):
        _check(_skipping(_config(folder)))


# ============================================================================ masses and heights in other units
@pytest.mark.parametrize(
    "mass, hint",
    [
        (68700.0, r"value 68700\.0 is not a mass in kg \(10-250 kg\): a mass in g\?"),
        (300, r"value 300 is not a mass in kg \(10-250 kg\): a mass in lb\?"),
    ],
)
def test_a_group_mass_in_g_or_lb_is_one_line(tmp_path, mass, hint):
    """A group's body mass: the whole group's (not a record's), so an error also with on_bad_record: skip."""
    cfg = _skipping(_config(_write_group(tmp_path / "ok")))
    cfg["recordings"]["groups"]["g"]["body"]["mass_kg"] = mass
    with pytest.raises(ConfigError, match=r"^config key recordings\.groups\.g\.body\.mass_kg: " + hint):
        _check(cfg)


def test_a_group_height_in_cm_is_one_line(tmp_path):
    cfg = _config(_write_group(tmp_path / "ok"))
    cfg["recordings"]["groups"]["g"]["body"]["height_m"] = 169
    with pytest.raises(ConfigError, match=r"body\.height_m: value 169 is not a height in metres .*: a height in cm\?$"):
        _check(cfg)


def test_implausible_names_the_likely_unit():
    assert implausible("height", 1.62) is None and implausible("mass", 68.7) is None
    assert implausible("height", 162) == "is not a height in metres (0.5-2.5 m): a height in cm?"
    assert implausible("height", 1620).endswith("a height in mm?")
    assert implausible("height", 5.5).endswith("a height in feet?")  # 1.68 m
    assert implausible("height", 0.0) == "is not a height in metres (0.5-2.5 m)"
    assert implausible("height", float("nan")) == "is not a height in metres (0.5-2.5 m)"
    assert implausible("mass", 68700).endswith("a mass in g?")
    assert implausible("mass", 300).endswith("a mass in lb?")  # 136 kg
    assert implausible("mass", 5.0) == "is not a mass in kg (10-250 kg)"


def test_a_manifest_height_in_cm_names_the_manifest_line(tmp_path):
    folder = _write_group(tmp_path / "m")
    rows = "".join(f"S{i},0,rec_{i}.txt,{h}\n" for i, h in enumerate(["1.66", "178", "1.65"]))
    (folder / "m.csv").write_text("# a comment line\nsubject,trial,path,height_m\n" + rows)
    assert [e.height_from for e in read_manifest(folder / "m.csv")][1] == f"manifest {folder / 'm.csv'}, line 4"
    cfg = _config(folder)
    cfg["recordings"]["groups"]["g"]["files"] = {"manifest": str(folder / "m.csv")}
    with pytest.raises(ConfigError) as e:
        _check(cfg)
    assert str(e.value) == (
        f"recording {folder / 'rec_1.txt'}: subject 'S1' has height 178 "
        f"(manifest {folder / 'm.csv'}, line 4), which is not a height in metres (0.5-2.5 m): a height in cm? "
        "(on_bad_record: skip leaves such a record out)"
    )


# ============================================================================ a glob's files that are not records
def test_a_glob_that_matches_the_heights_file_skips_it_with_one_notice(tmp_path):
    folder = _write_group(tmp_path / "g")
    (folder / "notes.txt").write_text("recorded on a Tuesday\n")
    study = _check(_config(folder, glob="*.txt"))
    assert study.notices == (
        f"recordings group 'g': not records, left out: {folder / 'heights.txt'} (the heights file); "
        f"{folder / 'notes.txt'} (name does not match the pattern 'rec_(?P<subject>\\d+)\\.txt')",
    )
    ip, skipped = _run(_config(folder, glob="*.txt"), tmp_path, "all")
    ref, _ = _run(_config(folder), tmp_path, "records")
    assert skipped.empty
    pd.testing.assert_frame_equal(ip, ref)


def test_a_glob_that_matches_only_the_heights_file_is_an_error(tmp_path):
    folder = _write_group(tmp_path / "g", records=())
    with pytest.raises(
        ConfigError,
        match=r"^config key recordings\.groups\.g\.files\.glob: recordings glob .*: no file matches in .* but the "
        r"heights",
    ):
        _check(_config(folder, glob="*.txt"))


# ============================================================================ the check's cache
def test_the_cache_reads_a_file_again_only_when_its_size_or_time_changes(tmp_path):
    folder = _write_group(tmp_path / "c")
    group = RecordingGroup.from_config("g", _config(folder)["recordings"]["groups"]["g"], {"on_bad_record": "error"})
    entry, source = group.records()[1], group.source
    path = Path(entry.path)
    cache = RecordCheckCache(tmp_path / "cache.json")
    good = check_record(entry, source, cache)
    assert (good.n, good.fs) == (1501, 100.0)
    cache.save()
    # text in line 3's time, the size and the modification time kept: the stored outcome, the file not read
    stat = path.stat()
    lines = _set(path.read_text().splitlines(), 3, "time (s)", "0.01000x")
    path.write_text("".join(f"{line}\n" for line in lines))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert path.stat().st_size == stat.st_size
    again = RecordCheckCache(tmp_path / "cache.json")
    assert check_record(entry, source, again) == good and again.used == again.loaded
    # another modification time: read again, and the problem stored as the check raised it
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    problem = f"recording {path}: line 3: time (s) is '0.01000x', not a number; numbers required"
    third = RecordCheckCache(tmp_path / "cache.json")
    with pytest.raises(RecordingError) as e:
        check_record(entry, source, third)
    assert str(e.value) == problem
    third.save()
    (only,) = RecordCheckCache(tmp_path / "cache.json").loaded.values()  # the entry of the old file is gone
    assert only == {"problem": problem}
    with pytest.raises(RecordingError) as e:
        check_record(entry, source, RecordCheckCache(tmp_path / "cache.json"))
    assert str(e.value) == problem


# ============================================================================ the length check
@pytest.mark.parametrize("padlen", ["matlab", "scipy"])
def test_the_length_check_uses_the_pad_of_the_estimators_filter(padlen):
    """``RecordingSettings.filter_padlen`` (from the filter order) is the pad the estimator computes from its own
    Butterworth coefficients (core.recordings.bandpass_ba), for every order the schema allows."""
    for order in range(1, 9):
        s = replace(RecordingSettings(padlen=padlen), bands=replace(SOURCE_BANDS, filter_order=order))
        b, a = bandpass_ba(1.0, 0.5, order, 100.0)
        assert s.filter_padlen() == (matlab_padlen(b, a) if padlen == "matlab" else 3 * max(len(a), len(b))), order


def test_the_length_check_at_its_boundary():
    """5 cycles of the lowest band edge (1.0 - 0.5/2 = 0.75 Hz) at 100 Hz: ceil(5 x 100 / 0.75) = 667 samples kept;
    MATLAB's trimming keeps N - 2 i0 + 1 with i0 = round(0.06 N): 756 -> i0 = 45, 667 kept; 755 -> 666."""
    s = RecordingSettings()
    s.check_length(756, 100.0)
    with pytest.raises(RecordingError, match=r"^755 samples \(7\.55 s at 100 Hz\) keep 666 after trimming; .* 667 "):
        s.check_length(755, 100.0)


# ============================================================================ tables and report
def test_the_study_table_holds_every_groups_skipped_records(tmp_path):
    """Rule poststroke_tables: the groups' skipped.csv in one results/tables/recording_skipped.csv, its columns also
    when no group skipped any (the default study)."""
    rows = {"g": [["g", "rec_1", "S1", "0", "x/rec_1.txt", "bad a"]], "h": []}
    paths = {}
    for g, rr in rows.items():
        pd.DataFrame({"group": [g]}).to_csv(tmp_path / f"{g}_table.csv", index=False)
        pd.DataFrame(rr, columns=stage.SKIPPED_COLUMNS).to_csv(tmp_path / f"{g}_skipped.csv", index=False)
        paths[g] = [tmp_path / f"{g}_{k}.csv" for k in ("table", "skipped")]
    out = {k: tmp_path / f"out_{k}.csv" for k in ("ip", "fits", "subjects", "comparisons", "skipped")}
    cmp = {"paired": None, "reference": None, "seed": 1, "n_boot": 100, "confidence": 0.95}

    def tables(groups):
        inputs = {k: [paths[g][0] for g in groups] for k in ("ip", "fits", "subjects")}
        inputs["skipped"] = [paths[g][1] for g in groups]
        poststroke_tables(Job(inputs, out, {"names": list(groups), "recordings": {"comparison": cmp}}))

    tables(rows)
    got = pd.read_csv(out["skipped"], dtype=str)
    assert got.values.tolist() == rows["g"] and list(got.columns) == stage.SKIPPED_COLUMNS
    tables(["h"])
    assert (tmp_path / "out_skipped.csv").read_text() == ",".join(stage.SKIPPED_COLUMNS) + "\n"


def test_tables_and_report_list_and_count_the_skipped_records(tmp_path):
    rows = [
        {"group": "g", "record": "rec_1", "subject": "S1", "trial": "0", "path": "x/rec_1.txt", "reason": "bad a"},
        {"group": "g", "record": "rec_4", "subject": "S4", "trial": "0", "path": "x/rec_4.txt", "reason": "bad b"},
    ]
    pd.DataFrame(rows, columns=stage.SKIPPED_COLUMNS).to_csv(tmp_path / "g.csv", index=False)
    pd.DataFrame(columns=stage.SKIPPED_COLUMNS).to_csv(tmp_path / "h.csv", index=False)
    fits = pd.DataFrame([{"group": "g", "n_subjects": 3, "n_records": 3, "rmse": 0.1, "at_bound": ""}])
    subjects = pd.DataFrame([{"group": "g", "subject": "S0", "at_bound": ""}])
    for p in ("beta", "sigma_r", "omega"):
        fits[[p, f"{p}_lo", f"{p}_hi"]] = 0.5
        fits[[f"{p}_bound", f"{p}_lo_bound", f"{p}_hi_bound"]] = ""
        subjects[p], subjects[f"{p}_bound"] = 0.5, ""
    text = poststroke_markdown(fits, subjects, pd.DataFrame(), {"g": "src"}, 0.95, pd.DataFrame(rows))
    section = text.split("### Records left out\n", 1)[1]
    assert "Records left out as bad (`on_bad_record: skip`): 2," in section
    assert "- g: 2 records left out\n  - x/rec_1.txt: bad a\n  - x/rec_4.txt: bad b\n" in section
    assert "Records left out" not in poststroke_markdown(fits, subjects, pd.DataFrame(), {"g": "src"}, 0.95)
    empty = pd.DataFrame(columns=stage.SKIPPED_COLUMNS)
    assert "Records left out" not in poststroke_markdown(fits, subjects, pd.DataFrame(), {"g": "src"}, 0.95, empty)


# ============================================================================ real Snakemake runs
@pytest.mark.workflow
def test_a_real_run_stops_before_any_job_or_leaves_the_record_out(tmp_path):
    """Snakemake on a project copy: a NaN in one record stops the run before any job with its one line; with
    on_bad_record: skip the group's job runs on the other two records, lists the bad one in skipped.csv, and the
    start says so in one notice."""
    wd = copy_project(tmp_path / "project")
    cfg = _config(_write_group(wd / "bad", KINDS[1][1]))
    target = "results/recordings/g/skipped.csv"
    line = f"recording {wd / 'bad/rec_1.txt'}: line 1000 (t = 9.98 s): paretic Fap (N) is 'NaN'"
    r = snakemake(wd, "--configfile", str(write_config(wd, cfg, "error.yaml")), "--cores", "1", target, check=False)
    assert r.returncode != 0 and line in r.stderr and "config key" not in r.stderr
    assert not (wd / "results").exists() and "Building DAG" not in r.stdout + r.stderr
    r = snakemake(wd, "--configfile", str(write_config(wd, _skipping(cfg), "skip.yaml")), "--cores", "1", target)
    assert f"Note: recordings group 'g': left out (on_bad_record: skip): {line}" in r.stderr
    skipped = read_table(wd / target)
    assert skipped["record"].tolist() == ["rec_1"] and skipped["reason"][0].startswith(line)
    assert set(read_table(wd / "results/recordings/g/ip_trials.parquet")["record"]) == {"rec_0", "rec_2"}
