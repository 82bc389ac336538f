"""docs/examples.md, run as written on the tiny study."""

from __future__ import annotations

import re
import shutil
import subprocess

import pandas as pd
import pytest
from workflow_helpers import ROOT, env

pytestmark = pytest.mark.workflow  # runs Snakemake (make test-fast deselects these)

DOC = (ROOT / "docs/examples.md").read_text()


def _blocks(section: str) -> list[str]:
    part = DOC.split(f"## {section}", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```sh\n(.*?)```", part, flags=re.S)


def _run(wd, script):
    r = subprocess.run(["bash", "-e", "-c", script], cwd=wd, env=env(wd), capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"{script}\n--- stdout\n{r.stdout[-3000:]}\n--- stderr\n{r.stderr[-3000:]}"
    return r.stdout


@pytest.fixture(scope="module")
def project(tiny_study, tmp_path_factory):
    """A copy of the session's tiny study whose default config is the tiny one (as after `make reproduce`);
    the tiny config names its human curves as groups, the form of config/config.yaml that the examples edit."""
    src, _, cfgfile = tiny_study
    wd = tmp_path_factory.mktemp("examples") / "wf"
    shutil.copytree(src, wd, symlinks=True)
    shutil.copy(cfgfile, wd / "config/config.yaml")
    _run(wd, "snakemake --cores 2 -q")  # nothing to do: the copy is complete
    return wd


def test_example_1_change_one_parameter(project):
    (block,) = _blocks("1. Change one parameter")
    out = _run(project, block)
    plan = (project / "plan.txt").read_text()
    n_trials = 3
    n_alpha = 2  # the tiny study's table1_beta sweep has alpha 1e-4 and 1e6
    assert re.search(rf"^simulate\s+{n_alpha * n_trials}$", plan, flags=re.M), plan
    assert re.search(rf"^gains\s+{n_alpha}$", plan, flags=re.M)
    sims = re.findall(r"output: (results/sim/\S+)", plan)
    assert sims and all("beta=0.25" in s for s in sims)
    assert "rows: 38" in out
    assert "table1/alpha=1e+06_beta=0.25_sigma_r=0.9" in out
    # the outputs the text shows: inspect's first four lines, and the cut output's header
    part = DOC.split("## 1. Change one parameter", 1)[1].split("\n## ", 1)[0]
    inspect_shown, cut_shown = re.findall(r"```\n(file: .*?|pset,.*?)```", part, flags=re.S)
    shown = out[out.index("file: ") :]  # after the plan's job stats
    assert shown.startswith(inspect_shown), (inspect_shown, shown)
    lines = shown.splitlines()
    header = cut_shown.splitlines()[0]
    assert lines[4] == header and len(lines) == 5 + n_alpha
    assert all(ln.startswith("table1/alpha=") and "beta=0.25" in ln for ln in lines[5:])


def test_example_2_own_human_data(project):
    (block,) = _blocks("2. Bring your own human data")
    sims = project / "results/sim"
    before = {p: p.stat().st_mtime_ns for p in sims.rglob("trial_*.parquet")}
    out = _run(project, block)
    # no configured set is simulated again; the fitted sets are, since their fits rerun (docs/examples.md)
    fitted = sims / "fitted"
    assert any(p.is_relative_to(fitted) for p in before)
    for p, m in before.items():
        assert p.is_relative_to(fitted) or p.stat().st_mtime_ns == m, f"{p} was simulated again"
    mine = pd.read_csv(project / "my_human.csv", comment="#")
    sel = (mine["f_center_hz"] > 3) & (mine["f_center_hz"] < 8)
    human_row = pd.read_csv(project / "results/tables/human_comparison.csv").iloc[0]
    assert human_row["pset"] == "human"
    assert human_row["asymptote_mean"] == pytest.approx(mine.loc[sel, "ip_ratio"].mean(), rel=1e-12)
    assert "best fit (RMSE):" in out


def test_example_3_open_artifacts(project):
    (block,) = _blocks("3. Open any intermediate artifact")
    out = _run(project, block)
    assert "rows: 10000" in out  # tiny study: 10 s at 1 kHz
    assert "written: trial_00.png" in out
    assert (project / "trial_00.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _shown(section: str) -> list[str]:
    """The outputs a section shows: its fenced blocks without a language."""
    part = DOC.split(f"## {section}", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"^```(\w*)\n(.*?)^```$", part, flags=re.S | re.M)
    return [text for lang, text in blocks if not lang]


def test_example_4_own_recordings_three_ways_same_numbers(project):
    """The command, the API and the workflow on the shipped raw text fixture: each block runs as written and
    shows what the text shows, and the three give the same IP ratios and goodness of fit."""
    folder = project / "my_recordings"
    folder.mkdir(exist_ok=True)
    shutil.copy(ROOT / "tests/data/recordings/Stroke 3.txt", folder)
    (folder / "heights.txt").write_text("Stroke 3\t1.525\n")  # config/recordings/poststroke/heights.txt
    command, api, workflow = _blocks("4. Analyse your own force-plate recordings")
    records_shown, api_shown, workflow_shown = _shown("4. Analyse your own force-plate recordings")
    out = _run(project, command)
    assert out.splitlines()[-3:] == records_shown.splitlines()
    assert _run(project, api) == api_shown
    assert _run(project, workflow).splitlines()[-3:] == workflow_shown.splitlines()
    cli = pd.read_csv(project / "my_ip/records.csv")
    wf = pd.read_parquet(project / "results/recordings/mine/ip_trials.parquet")
    both = cli.merge(wf, on=["leg", "f_hz"], suffixes=("_cli", "_wf"))
    assert len(both) == len(cli) == len(wf) == 2 * 11
    for k in ("ip_ratio", "gof"):  # CSV keeps 17 significant digits: the float64 read back exactly
        assert (both[f"{k}_cli"] == both[f"{k}_wf"]).all(), k
    assert (both["excluded_cli"] == both["excluded_wf"]).all()
    curve = pd.read_csv(project / "my_ip/curve.csv")
    printed = [ln.split() for ln in api_shown.splitlines()[1:]]
    for row, (f, n, ratio, sd, ip_m) in zip(curve.itertuples(), printed):
        assert (row.f_hz, row.n) == (float(f), int(n))
        # to_string prints 6 decimals: within half a unit of the last
        for got, shown in ((row.ip_ratio, ratio), (row.sd, sd), (row.ip_m, ip_m)):
            assert abs(got - float(shown)) <= 5e-7, (got, shown)
