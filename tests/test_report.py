"""The report package (dipbalance.report): composition, templates, the paper's numbers from paper.json, the
delay and fit sections on synthetic tables with a known answer, and that its text functions touch no file.

The sections' other tests sit with their stages (test_claims.py: the reproduction report; test_groups.py,
test_poststroke.py: their sections; the workflow tests: the written files)."""

from __future__ import annotations

import ast
import copy
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from report_helpers import file_access

from dipbalance.claims import Context, load_paper
from dipbalance.fit.recordings import PARAMS
from dipbalance.report import reproduction as R
from dipbalance.report.delay import delay_report
from dipbalance.report.fit import fit_section, sensitivity_section
from dipbalance.report.groups import groups_markdown
from dipbalance.report.markdown import Section, compose, table_line
from dipbalance.report.poststroke import poststroke_markdown
from dipbalance.report.sections import STAGE_SECTIONS, section_from_markdown
from dipbalance.report.templates import TEMPLATES, fill, parse_blocks

REPORT = Path(R.__file__).parent
COMPARISON = {"low_window": [1.2, 2.6], "high_window": [3.0, 8.0], "sign": "sim_minus_human", "ci_method": "t"}
COMPARISON["confidence"] = 0.95


# --------------------------------------------------------------------------- composition and templates
def test_compose_puts_each_section_under_a_level_two_heading():
    text = compose("T", "intro", [Section("A", "a"), Section("B", "b\n\nc", level=1)])
    assert text == "# T\n\nintro\n\n## A\n\na\n\n## B\n\nb\n\nc\n"
    assert Section("B", "b\n", level=1).markdown() == "# B\n\nb\n"
    assert table_line(["a|b", "c\nd"]) == "| a\\|b | c d |"


@pytest.mark.parametrize("name", sorted(STAGE_SECTIONS))
def test_a_stage_section_is_taken_back_by_its_name(name):
    title, level = STAGE_SECTIONS[name]
    written = Section(title, "body line\n\n- item\n", level).markdown()
    back = section_from_markdown(name, written)
    assert (back.title, back.body, back.level) == (title, "body line\n\n- item", level)
    with pytest.raises(ValueError, match="does not start with"):
        section_from_markdown(name, "# Some other title\n\nbody")
    with pytest.raises(ValueError, match="not one of"):
        section_from_markdown(name + "_x", written)


def test_template_blocks():
    text = "<!-- what this file is,\nover two lines -->\n\n<!-- a -->\nline {x}\n\n<!-- b -->\none\n\ntwo\n"
    assert parse_blocks(text) == {"a": "line {x}", "b": "one\n\ntwo"}
    assert set(TEMPLATES) == {"reproduction", "groups", "delay", "poststroke", "reliability"}
    assert all(b.strip() for blocks in TEMPLATES.values() for b in blocks.values())
    with pytest.raises(KeyError):
        fill("delay", "intro", alpha="1")  # beta and sigma_r are missing


# --------------------------------------------------------------------------- the paper's numbers
def _changed_paper() -> dict:
    """paper.json with every number the prose quotes moved to a value that appears nowhere in the text."""
    p = copy.deepcopy(load_paper())
    d, c = p["design"], p["claims"]
    d["trials_per_set"]["value"] = 47
    d["band_width_hz"]["value"] = 0.25
    d["confidence"]["value"] = 0.91
    d["low_window_hz"]["value"] = [1.15, 2.65]
    d["high_window_hz"]["value"] = [3.05, 7.95]
    d["best_fit"]["alpha"] = 1e7
    c["1"]["com_height_m"]["value"] = 0.983
    c["2"]["human_asymptote"].update(value=0.517, decimals=4)
    c["3"]["sim_asymptote"]["value"] = 0.463
    c["4"]["diff_high"]["printed"] = 0.054
    c["6"]["crossing_hz"]["points"] = [{"alpha": 1e4, "value": 4.3}, {"alpha": 1e7, "value": 1.7}]
    c["9"]["asymptote_change"]["points"] = [{"sigma_r": 2.5, "value": 0.61}, {"sigma_r": 0.5, "value": -0.3}]
    c["10"]["diff_high"]["points"] = [
        {"sigma_r": 2.5, "value": 0.263},
        {"sigma_r": 0.45, "value": -0.171},
        {"sigma_r": 0.9, "value": -0.019},
    ]
    for k in ("worsen_high", "worsen_low"):
        c["8"][k]["reference_beta"] = 0.35
    return p


def test_the_proses_paper_numbers_come_from_paper_json():
    v = R.paper_values(_changed_paper())
    contradictions = fill("reproduction", "contradictions", **v)
    for s in (
        "its 3.05–7.95 Hz 0.054 is the Fig. 4 caption's 0.517 − 0.463",
        "0.263 for σr 2.5 (an asymptote 61 % *above*",
        "−0.171 for σr 0.45 and −0.019 for the best fit",
        "**α = 1e4 and 4.3 Hz (likely misprint).**",
        "α from 1e4 to 1e7 moves the crossing from 4.3 to 1.7 Hz",
        "a misprint for 1e-4",
    ):
        assert s in contradictions, s
    rules = fill("reproduction", "rules", level="0.05", bootstrap="10", bootstrap_seed=1, margin_ip_ratio="0.02",
                 margin_crossing_hz="0.2", stability="90", **v)  # fmt: skip
    for s in (
        "at its 47 trials per set",
        "(±0.00005)",
        "of a 47-trial study",
        "first 0.25-Hz band",
        "(1.7 → 1.575 Hz)",
    ):
        assert s in rules, s
    human = fill("reproduction", "human_spread", **v)
    assert "at 1.15–2.65 Hz the human IP" in human and "at 91 % confidence" in human
    assert v["com_height"] == "0.983" and v["reference_beta_high"] == v["reference_beta_low"] == "0.35"
    # none of the published numbers is left in these blocks
    for text in (contradictions, rules, human):
        for old in (
            "0.479",
            "0.468",
            "0.011",
            "0.245",
            "0.154",
            "3.9",
            "1.5 ",
            "1e6",
            " 40",
            "0.2-Hz",
            "95 %",
            "1.2–2.6",
        ):
            assert old not in text, old


def test_the_proses_paper_numbers_are_the_published_ones():
    v = R.paper_values(load_paper())
    assert (v["human_asymptote"], v["sim_asymptote"], v["diff_high_printed"]) == ("0.479", "0.468", "0.011")
    assert (v["diff_more_ankle"], v["diff_more_hip"], v["diff_best_fit"]) == ("0.245", "−0.154", "−0.011")
    assert (v["alpha_printed"], v["alpha_read"], v["alpha_best_fit"]) == ("1e4", "1e-4", "1e6")
    assert (v["crossing_printed"], v["crossing_best_fit"], v["crossing_read"]) == ("3.9", "1.5", "1.4")
    assert (v["paper_trials"], v["half_unit"], v["band_width"], v["change_more_ankle"]) == ("40", "0.0005", "0.2", "55")


# --------------------------------------------------------------------------- sections on synthetic tables
def _delay_tables() -> tuple[pd.DataFrame, pd.DataFrame]:
    nan = math.nan
    # delay, level, kind, sd, stable, crossing, asymptote, diff_low, beta_fit, sigma_r_fit, status, z, z_discrete
    rows = [
        (0.0, 0, "none", "0,0,0,0", True, 1.3, 0.41, -0.16, 0.2, 0.9, "ok", 1.5, 1.0),
        (0.0, 1, "white", "0.01,0.01,0.02,0.02", True, 1.4, 0.45, -0.12, 0.25, 0.7, "ok", 2.5, nan),
        (0.05, 0, "none", "0,0,0,0", True, 1.2, 0.38, -0.22, 0.2, 0.8, "not simulated", nan, nan),
        (0.1, 0, "none", "0,0,0,0", False, nan, nan, nan, nan, nan, "not simulated", nan, nan),
    ]
    cols = ["delay_s", "sensory_level", "sensory_kind", "sensory_sd", "stable", "crossing_interp_hz", "asymptote"]
    cols += ["diff_low", "beta_fit", "sigma_r_fit", "sim_status", "sim_max_abs_z", "sim_max_abs_z_discrete"]
    t = pd.DataFrame(rows, columns=cols).assign(
        body_model="b", alpha=1e6, beta=0.3, sigma_r=0.9, diff_high=-0.07, sim_n_trials=40, delay_margin_s=0.0747
    )
    t = t.assign(sim_crossing_interp_hz=t["crossing_interp_hz"], sim_asymptote=t["asymptote"])
    margins = pd.DataFrame(
        {
            "body_model": "b",
            "beta": [0.2, 0.3, 1.0],
            "study_set": [False, True, False],
            "delay_margin_s": [0.07, 0.0747, 0.08],
            "margin_hz": 2.23,
            "discrete_margin_samples": [nan, 74.17, nan],
            "discrete_stable_samples": [-1, 74, -1],
            "discrete_dt_s": 0.001,
        }
    )
    return t, margins


def test_delay_section_reads_the_table():
    text = delay_report(*_delay_tables())
    assert text.startswith("## Beyond the paper: neural transmission delay and sensory noise\n\n")
    assert "at α = 1e+06, β = 0.3, σr = 0.9 (the paper's best fit)" in text
    for line in (
        "- **b**: 74.7 ms at β = 0.3 (the first characteristic root reaches the imaginary axis at 2.23 Hz; the "
        "simulated loop (semi-implicit Euler at 1-ms steps, whole-sample delay) reaches the unit circle at 74.17 "
        "samples: 74 samples stable, 75 not); over the refit grid β = 0.2 … 1 it ranges from 70.0 to 80.0 ms "
        "(largest at β = 1).",
        "- **b** (at 0, 50 ms; 100 ms destabilise it: failed, not simulated): crossing frequency 1.30, 1.20 Hz "
        "(-0.10 Hz from 0 to 50 ms); 3–8 Hz asymptote 0.410, 0.380; 1.2–2.6 Hz difference -0.160, -0.220; refit β "
        "0.2, 0.2 and σr 0.9, 0.8.",
        "- **b**, white sensory noise [0.01,0.01,0.02,0.02] at 0 ms: crossing +0.10 Hz, asymptote +0.040 (to "
        "0.450), refit β 0.25 and σr 0.7 (without it 0.2 and 0.9).",
        "| b | 100 | none | **no** | n/a | n/a | n/a | -0.070 | n/a | n/a | n/a | n/a | n/a |",
    ):
        assert "\n" + line + "\n" in text, line
    mc = text.split("**Monte Carlo check**: ", 1)[1].split("\n", 1)[0]
    assert mc.startswith("2 simulated cells (40 trials each,")
    assert "from 1.1 Hz: 2.5 SE (b, 0 ms, 74.7 ms below its delay margin); median over cells 2.0 SE." in mc
    assert "largest 1.0 SE (b, 0 ms; the continuous closed form: 1.5 SE there), median 1.0 SE." in mc
    assert text.endswith("figure: `results/figures/delay_effect.*`.\n")


def _fit(beta_ref: float = 1.0) -> dict:
    o = {"beta": 0.211, "sigma_r": 0.9, "diff_low_mean": -0.0334, "diff_high_mean": 0.026, "rmse": 0.0614}
    return {"alpha": 1e6, "beta_ref": beta_ref, "rmse_f_min": 1.1, "rmse": o, "paper_procedure": {**o, "sigma_r": 1.27}}


def test_fit_section_follows_the_fits_own_settings():
    ctx = Context.from_config(COMPARISON)
    confirm = {"table1": {"rmse": {"diff_low_mean": 0.002, "diff_low_ci95": 0.077, "diff_high_mean": -0.5,
                                   "diff_high_ci95": 0.1, "crossing_hz": 1.66}}}  # fmt: skip
    s = fit_section({"table1": _fit()}, confirm, ctx)
    assert s.title == "Beyond the paper: a systematic fit" and "at α = 1e6 with" in s.body
    assert "| diff 1.2–2.6 (closed form) | diff 3–8 (closed form) | RMSE ≥ 1.1 Hz |" in s.body
    assert (
        "| table1 | overall RMSE | 0.211 | 0.9 | −0.033 | 0.026 | 0.061 | 0.002 ± 0.077 | −0.500 ± 0.100 | 1.7 |"
        in (s.body)
    )
    assert "| table1 | paper's procedure (σr on 3–8 Hz at β = 1, then β on 1.2–2.6 Hz) | 0.211 | 1.27 |" in s.body
    assert "(not the paper's β 0.3, σr 0.9)" in s.body
    other = Context.from_config({**COMPARISON, "low_window": [1.0, 2.5]})
    s2 = fit_section({"table1": {**_fit(2.0), "alpha": 1e4, "rmse_f_min": 0.9}}, {}, other)
    assert "(σr on 3–8 Hz at β = 2, then β on 1–2.5 Hz)" in s2.body and "at α = 1e4 with" in s2.body
    assert "RMSE ≥ 0.9 Hz" in s2.body and "| diff 1–2.5 (closed form) |" in s2.body


def test_sensitivity_section_names_the_largest_shifts():
    df = pd.DataFrame(
        {
            "body_model": "b",
            "rel": 0.02,
            "parameter": ["l1", "l1", "c1", "m2"],
            "sign": [-1, 1, -1, 1],
            "d_crossing": [0.005, -0.004, 0.001, 0.0001],
            "d_asymptote": [0.0, 0.002, -0.003, 0.001],
            "refit_rmse_beta": [0.2, 0.3, 0.2, 0.2],
            "refit_rmse_sigma_r": [0.9, 0.9, 0.8, 0.9],
        }
    )
    s = sensitivity_section({"b": df}, {"alpha": 1e6, "beta": 0.3, "sigma_r": 0.9})
    lines = s.body.splitlines()
    assert lines[0] == (
        "- **b** (α 1e+06, β 0.3, σr 0.9; closed form): largest crossing shifts (Hz, interpolated) l1 −2 %: +0.005, "
        "l1 +2 %: -0.004, c1 −2 %: +0.001; largest asymptote shifts c1 −2 %: -0.003, l1 +2 %: +0.002, m2 +2 %: +0.001."
    )
    assert lines[1] == (
        "  - refitted overall-RMSE optimum under every ±2 % change: β 0.200–0.300, σr 0.800–0.900; the paper's "
        "(β 0.3, σr 0.9) is within reach."
    )
    assert len(lines) == 2  # no paper-procedure refit in the table


# --------------------------------------------------------------------------- the text functions touch no file
def _group_fits() -> pd.DataFrame:
    return pd.DataFrame(
        [
            {"group": g, "estimator": "bpf_pca", "body_model": "table1", "com_height_m": 0.97, "alpha": 1e6}
            | {"scoring": "from_f_min", "beta": b, "sigma_r": 0.6, "rmse": 0.07, "n_bins": 35, "at_bound": ""}
            | {"sim_rmse": 0.08, "sim_n_trials": 40, "sim_status": "ok", "beta_near_min": b, "beta_near_max": b}
            | {"sigma_r_near_min": 0.5, "sigma_r_near_max": 0.7}
            for g, b in (("young", 0.2), ("old", 0.3))
        ]
    )


def _poststroke_tables() -> tuple[pd.DataFrame, pd.DataFrame]:
    fits = pd.DataFrame(
        [
            {"group": g, "n_subjects": 3, "n_records": 6, "rmse": 0.02, "at_bound": ""}
            | {p: 0.5 for p in PARAMS}
            | {f"{p}_{e}": 0.4 for p in PARAMS for e in ("lo", "hi")}
            | {f"{p}_{e}": "" for p in PARAMS for e in ("bound", "lo_bound", "hi_bound")}
            for g in ("a", "b")
        ]
    )
    subjects = pd.DataFrame(
        {"group": ["a"] * 3 + ["b"] * 3, "at_bound": ""}
        | {p: np.arange(6.0) for p in PARAMS}
        | {f"{p}_bound": "" for p in PARAMS}
    )
    return fits, subjects


def test_the_hook_sees_a_file_opened(tmp_path):
    with file_access() as seen:
        (tmp_path / "x.md").write_text("x")
    assert seen and str(tmp_path / "x.md") in map(str, (s[1] for s in seen))


def test_text_functions_open_no_file():
    """Each section's text function on in-memory tables opens, lists or writes no file (the templates were read
    when dipbalance.report.templates was imported)."""
    ctx = Context.from_config(COMPARISON)
    fits, subjects = _poststroke_tables()
    calls = [
        lambda: delay_report(*_delay_tables()),
        lambda: fit_section({"table1": _fit()}, {}, ctx),
        lambda: groups_markdown(_group_fits(), near=0.05, bias_window=(0.45, 1.0)),
        lambda: poststroke_markdown(fits, subjects, pd.DataFrame(), {"a": "src"}, 0.95),
        lambda: R.verdict_rules(R.Settings(200, 1, 0.9, 0.05, (), 0.02, 0.2), ctx.paper),
    ]
    for call in calls:
        expected = call()  # once before, for anything imported on first use
        with file_access() as seen:
            text = call()
        assert not seen, seen
        assert (text.body if isinstance(text, Section) else text) == (
            expected.body if isinstance(expected, Section) else expected
        )


_FILE_CALLS = {"open", "read_text", "write_text", "read_bytes", "write_bytes", "iterdir", "mkdir", "unlink"}
_FILE_CALLS |= {"read_csv", "read_parquet", "to_csv", "to_parquet", "read_table", "write_table", "read_json"}


@pytest.mark.parametrize("path", sorted(REPORT.glob("*.py")), ids=lambda p: p.name)
def test_report_modules_call_no_file_function(path):
    """Statically: no function of report/ reads or writes a file, but templates._load (run at import)."""
    bad = []
    for fn in ast.walk(ast.parse(path.read_text())):
        if isinstance(fn, ast.FunctionDef) and not (path.name == "templates.py" and fn.name == "_load"):
            for node in ast.walk(fn):
                if isinstance(node, ast.Call):
                    name = getattr(node.func, "attr", getattr(node.func, "id", ""))
                    if name in _FILE_CALLS:
                        bad.append(f"{fn.name}: {name}() line {node.lineno}")
    assert not bad, bad
