"""The rules' contract: every rule a ``script:`` rule that names its stage function and passes its code digest; the
config keys each rule names
(dipbalance_workflow.keys), the code digests from imports (.digest), and what an edit reruns, read from the
workflow (.reruns) and checked against real Snakemake runs of the tiny study."""

from __future__ import annotations

import importlib
import inspect
import json
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml
from dipbalance_workflow import digest
from dipbalance_workflow.digest import SRC, module_closure, script_code, script_imports, script_modules, source_file
from dipbalance_workflow.keys import ConfigKeys, keys, restrict
from dipbalance_workflow.reruns import Study, key_holds, leaf_paths, parse_jobs, parse_rulegraph
from rerun_helpers import CannotEditAlone, config_param_changes, dry_run, edited, module_param_changes, planned
from workflow_helpers import LIB, ROOT, env, rule_texts, snakemake, stage_functions

from dipbalance.pipeline.config import check_config

SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"
SCRIPTS = ROOT / "workflow/scripts"
STAGE_SCRIPT = SCRIPTS / "stage.py"  # the script of every rule


def _validated(path) -> dict:
    return check_config(yaml.safe_load(Path(path).read_text()), SCHEMA, ROOT).config


# ============================================================================ the rules
def _stage_modules() -> list[str]:
    """Every module of dipbalance.pipeline that holds a rule's stage function."""
    return sorted({"dipbalance.pipeline." + f.rsplit(".", 1)[0] for f in stage_functions().values()})


def _unnamed(block: str) -> list[str]:
    """The entries of a rule's ``input:`` or ``output:`` block (its text) that have no name."""
    lines = [ln for ln in block.splitlines() if ln.strip()]
    indent = min(len(ln) - len(ln.lstrip()) for ln in lines)
    top = [ln.strip() for ln in lines if len(ln) - len(ln.lstrip()) == indent]
    return [s for s in top if not re.match(r"^(\w+=|\*\*)", s) and not s.startswith((")", "}", "]", "#"))]


def test_every_rule_runs_its_stage_function_through_the_one_script():
    """A rule is `script:` (no run: block, no shell) with the script of every rule, workflow/scripts/stage.py,
    and names its stage function in ``stage=stage("<module>.<function>")``: a function of dipbalance.pipeline
    that takes one job. Its inputs and outputs are all named (the stage reads them by name). The stage script is
    the only script."""
    rules = {n: b for n, b in rule_texts().items() if n != "all"}
    stages = stage_functions()
    assert len(rules) > 30
    for name, body in rules.items():
        assert "    run:" not in body and "    shell:" not in body, f"rule {name} is not a script: rule"
        assert re.search(r'script:\n\s+"\.\./scripts/stage\.py"', body), f'rule {name}: script: "../scripts/stage.py"'
        assert name in stages, f'rule {name}: params stage=stage("<module>.<function>")'
        module, function = stages[name].rsplit(".", 1)
        fn = getattr(importlib.import_module(f"dipbalance.pipeline.{module}"), function)
        assert list(inspect.signature(fn).parameters) == ["job"], f"rule {name}: {stages[name]} takes one job"
        for kind in ("input", "output"):
            block = re.search(rf"^( +){kind}:\n((?:\1[ \t]+.*\n|\n)*)", body, flags=re.M)
            assert block is None or not _unnamed(block.group(2)), f"rule {name}: an {kind} without a name"
    assert [p.name for p in SCRIPTS.glob("*.py")] == ["stage.py"]


def test_unnamed_files_are_found():
    """The check above finds an unnamed input among named ones (and not a named one spread over lines)."""
    assert _unnamed('            a="x",\n            "y",\n') == ['"y",']
    assert _unnamed('            a=report(\n                "x", caption="c"\n            ),\n') == []


def test_the_stage_script_is_one_call_of_the_stage_runner():
    """The script of every rule imports nothing of the library but the stage runner, and calls it once."""
    text = STAGE_SCRIPT.read_text()
    assert script_imports(STAGE_SCRIPT) == set()  # dipbalance_workflow.script only: not a library module
    assert [ln for ln in text.splitlines() if ln and not ln.startswith(("from", '"""', "(", " "))] == [
        "run_stage(snakemake)"
    ]


# ============================================================================ keys
def test_restrict_keeps_exactly_the_named_keys():
    cfg = {"a": {"x": 1, "y": [2, 3], "z": {"p": 4, "q": 5}}, "b": 6}
    out = restrict(cfg, ["a.y", "a.z.q", "b"])
    assert out == {"a": {"y": [2, 3], "z": {"q": 5}}, "b": 6}
    out["a"]["y"].append(9)
    assert cfg["a"]["y"] == [2, 3]  # a copy
    assert restrict(cfg, ["a.w", "c.d"]) == {}  # absent optional keys are left out
    assert restrict(cfg, ["a"]) == {"a": cfg["a"]}


def test_keys_select_a_section_and_know_their_paths():
    cfg = _validated(ROOT / "config/config.yaml")
    ip = keys(cfg, "analysis", "f_min window spectral.fs")
    assert isinstance(ip, ConfigKeys) and ip == {
        "f_min": cfg["analysis"]["f_min"],
        "window": cfg["analysis"]["window"],
        "spectral": {"fs": cfg["analysis"]["spectral"]["fs"]},
    }
    assert ip.paths == ("analysis.f_min", "analysis.window", "analysis.spectral.fs")
    with pytest.raises(KeyError):  # a stage cannot read a key its rule did not name
        ip["bandwidth"]
    whole = keys(cfg, "body_models.table1")
    assert whole == cfg["body_models"]["table1"] and whole.paths == ("body_models.table1",)
    import pickle

    back = pickle.loads(pickle.dumps(ip))  # as a script gets it
    assert back == ip and back.paths == ip.paths


def test_grids_default_to_the_fit_grids_in_the_validated_config():
    raw = yaml.safe_load((ROOT / "config/test/tiny.yaml").read_text())
    del raw["fit"]["groups"], raw["delay_study"]["refit"]
    cfg = check_config(raw, SCHEMA, ROOT).config
    for sect in (cfg["fit"]["groups"], cfg["delay_study"]["refit"]):
        assert sect == {"beta": cfg["fit"]["beta"], "sigma_r": cfg["fit"]["sigma_r"]}


def test_leaf_paths_and_key_holds():
    assert leaf_paths({"a": {"b": 1, "c": {"d": [1]}}, "e": {}}) == ["a.b", "a.c.d", "e"]
    assert key_holds("analysis.spectral", "analysis.spectral.fs") and key_holds("a.b", "a.b")
    assert not key_holds("analysis.f", "analysis.f_min")


def test_dry_run_listing_and_rule_graph_are_parsed():
    text = (
        "rule gains:\n    output: x\n    wildcards: pset=table1/alpha=1e+06_beta=0.3_sigma_r=0.9\n"
        "localrule all:\n    input: x\n"
        "rule simulate:\n    wildcards: pset=a/alpha=1, trial=02\n"
    )
    assert parse_jobs(text) == [
        ("gains", {"pset": "table1/alpha=1e+06_beta=0.3_sigma_r=0.9"}),
        ("simulate", {"pset": "a/alpha=1", "trial": "02"}),
    ]
    dot = 'digraph {\n\t0[label = "all", color = "0"];\n\t1[label = "ip", color = "1"];\n'
    dot += '\t2[label = "tables", color = "2"];\n\t1 -> 2\n\t2 -> 0\n}'
    assert parse_rulegraph(dot) == {"all": set(), "ip": {"tables"}, "tables": {"all"}}


# ============================================================================ code digests
def test_closure_follows_imports_transitively():
    mods = module_closure(["dipbalance.pipeline.analysis"])
    # core/ip.py imports core/bands.py and the compiled kernel (whose C source stands for it)
    assert {"dipbalance.core.ip", "dipbalance.core.bands", "dipbalance.core._kernel", "dipbalance"} <= mods
    assert source_file("dipbalance.core._kernel") == SRC / "core/_kernel.c"
    # the filter estimator's stage does not import the co-spectral one
    assert "dipbalance.core.spectral" not in mods
    assert "dipbalance.core.spectral" in module_closure(["dipbalance.pipeline.spectral"])


# A fresh interpreter imports the heavy third-party libraries once, then forks one child per script that
# imports the script's library modules and reports the package modules it then holds.
_LOADER = """
import importlib, json, os, sys
import numpy, scipy.signal, scipy.linalg, scipy.stats, pandas, pyarrow.parquet, matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot
out = {}
for mods in json.loads(sys.argv[1]):
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        for m in mods:
            importlib.import_module(m)
        loaded = sorted(m for m in sys.modules if m.split(".")[0] == "dipbalance")
        os.write(w, json.dumps(loaded).encode())
        os._exit(0)
    os.close(w)
    with os.fdopen(r) as f:
        out[" ".join(mods)] = json.loads(f.read())
    os.waitpid(pid, 0)
print(json.dumps(out))
"""


def test_every_module_a_stage_loads_is_in_its_digest():
    """Independent of the AST walk: each stage module, with the stage script's runner, is imported in a fresh
    process; every package module it then holds must be in the rule's code digest."""
    scripts = {m: [m] for m in _stage_modules()}
    arg = json.dumps(sorted({" ".join(m) for m in scripts.values()}))
    r = subprocess.run(
        [sys.executable, "-c", _LOADER, json.dumps([k.split() for k in json.loads(arg)])],
        capture_output=True,
        text=True,
        check=True,
        env=env(),
    )
    loaded = json.loads(r.stdout)
    for name, mods in scripts.items():
        got = loaded[" ".join(mods)]
        assert "dipbalance.pipeline" in got
        missing = set(got) - script_modules(STAGE_SCRIPT, [name])
        assert not missing, f"{name}: {sorted(missing)} loaded but not in its code digest"


def test_import_cache_gives_the_closures_of_a_full_parse(tmp_path, monkeypatch):
    """The import cache (what a Snakemake start reads instead of parsing every file): a cached start gives
    every stage the closure and digest a parse of every file gives; it parses nothing it has seen
    (ast.parse made to fail), parses a changed text again, and a damaged cache file is ignored."""
    cache = tmp_path / ".snakemake/dipbalance/imports.json"
    scripts, stages = [STAGE_SCRIPT], _stage_modules()

    def closures():
        return {m: (script_modules(STAGE_SCRIPT, [m]), script_code(STAGE_SCRIPT, [m])) for m in stages}

    try:
        digest.use_import_cache(None)
        parsed = closures()
        digest.use_import_cache(cache)
        assert closures() == parsed
        digest.save_import_cache()
        written = json.loads(cache.read_text())
        modules = {m for p in parsed for m in parsed[p][0] if source_file(m).suffix == ".py"}
        texts = {source_file(m).read_text() for m in modules} | {p.read_text() for p in scripts}
        imports = [k for k, v in written.items() if isinstance(v, list)]
        assert len(imports) == len(modules) + len({p.read_text() for p in scripts})  # one per file parsed
        assert len(written) - len(imports) == len(texts)  # and one code digest per text

        digest.use_import_cache(cache)  # a new start
        with monkeypatch.context() as m:
            m.setattr(digest.ast, "parse", lambda *a, **k: pytest.fail("parsed a file the cache holds"))
            assert closures() == parsed
            with pytest.raises(pytest.fail.Exception):  # a changed text is parsed again
                digest._imported("import dipbalance.core.ip\n", "edited.py", None)
        assert digest._imported("import dipbalance.core.ip\n", "edited.py", None) == {"dipbalance.core.ip"}
        digest.save_import_cache()
        assert set(json.loads(cache.read_text())) > set(written)

        cache.write_text("{not json")
        digest.use_import_cache(cache)
        assert closures() == parsed
    finally:
        digest.use_import_cache(None)


def test_editing_a_module_changes_the_digest_of_the_stages_that_import_it(tmp_path):
    """Through the real files: a copy of the package with core/bands.py edited."""
    lib = tmp_path / "dipbalance"
    shutil.copytree(SRC, lib, ignore=shutil.ignore_patterns("__pycache__"))
    (lib / "core/bands.py").write_text((lib / "core/bands.py").read_text() + "\n_AN_EDIT = 1\n")
    code = (
        "import sys; from dipbalance_workflow.digest import script_code\n"
        "print(*(script_code(sys.argv[1], [f'dipbalance.pipeline.{m}']) for m in ('analysis', 'gains')))"
    )
    e = env()
    e["PYTHONPATH"] = str(tmp_path)
    cmd = [sys.executable, "-c", code, str(STAGE_SCRIPT)]
    r = subprocess.run(cmd, capture_output=True, text=True, check=True, env=e)
    ip, gains = r.stdout.split()
    # rule ip's stage (pipeline.analysis) imports core/bands.py (through core/ip.py); rule gains's does not
    assert ip != script_code(STAGE_SCRIPT, ["dipbalance.pipeline.analysis"])
    assert gains == script_code(STAGE_SCRIPT, ["dipbalance.pipeline.gains"])


def test_comments_docstrings_and_layout_change_no_digest_but_code_and_data_do(tmp_path):
    """The digest is of what the code does: a comment, a docstring or a reflowed line changes nothing; a
    statement, or a data file of a package (a report template), changes it."""
    lib = tmp_path / "dipbalance"
    shutil.copytree(SRC, lib, ignore=shutil.ignore_patterns("__pycache__"))
    code = (
        "import sys; from dipbalance_workflow.digest import script_code\n"
        "print(*(script_code(sys.argv[1], [f'dipbalance.pipeline.{m}']) for m in ('analysis', 'report')))"
    )
    e = {**env(), "PYTHONPATH": str(tmp_path)}

    def digests():
        r = subprocess.run(
            [sys.executable, "-c", code, str(STAGE_SCRIPT)], capture_output=True, text=True, check=True, env=e
        )
        return tuple(r.stdout.split())

    base = digests()
    ip = lib / "core/ip.py"  # in the closure of rule ip's stage, not of rule reproduction's
    text = ip.read_text()
    ip.write_text(text.replace('"""', '"""An edited docstring. ', 1).replace("\n\n\n", "\n\n\n# a comment\n", 1))
    assert digests() == base
    ip.write_text(text + "\n_AN_EDIT = 1\n")
    assert digests()[0] != base[0] and digests()[1] == base[1]
    ip.write_text(text)
    template = next((lib / "report/templates").glob("*.md"))
    template.write_text(template.read_text() + "\nedited\n")
    assert digests()[0] == base[0] and digests()[1] != base[1]


# ============================================================================ what an edit reruns
@pytest.fixture(scope="module")
def tiny_reruns(tiny_study) -> Study:
    """What the tiny study's rules and jobs read (``python -m dipbalance_workflow reruns --json`` in the copy)."""
    wd, _, cfgfile = tiny_study
    cmd = [sys.executable, "-m", "dipbalance_workflow", "reruns", "--json", "--configfile", str(cfgfile)]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env(wd), cwd=wd, check=True)
    return Study.from_json(r.stdout)


#: config leaves that no rule reads and that add or remove no job: a group's citation (read by no stage)
IDLE = re.compile(r"human_data\.\w+\.source$")


@pytest.mark.workflow
def test_the_rules_read_the_keys_their_stages_need(tiny_reruns):
    m = tiny_reruns
    assert {"ip", "closed_form"} <= set(m.reruns("analysis.window")) and "spectral" not in m.reruns("analysis.window")
    assert "ip" not in m.reruns("analysis.spectral.overlap") and "spectral" in m.reruns("analysis.spectral.overlap")
    assert "delay_closed_form" not in m.reruns("fit.beta.n")
    assert m.reruns("body_models.authors_code.m1") == {"gains": 1}  # the one set of that body
    # a fit key reruns the fit, whose optimum the fitted sets' gains jobs read, and so their trials
    assert {"fit_grid", "group_fit", "recording_fit"} <= _fits(m)
    assert {"gains_fitted", "simulate", "ip"} <= set(m.downstream(m.reruns("fit.beta.n")))


@pytest.mark.reruns
@pytest.mark.workflow
def test_every_leaf_reruns_a_rule_or_changes_the_jobs(tiny_study, tiny_reruns):
    """A leaf that no job's params hold must change which jobs exist (a dry run of the edited study plans
    other outputs), or be one of the few that change nothing (IDLE)."""
    wd, cfg, _ = tiny_study
    m = tiny_reruns
    unread = [leaf for leaf in leaf_paths(m.config) if not m.reruns(leaf) and not IDLE.search(leaf)]
    assert "simulation.trials" in unread and "figures.formats" in unread
    base = _every_output(wd, check_config(cfg, SCHEMA, wd).config, "base.yaml")
    for i, leaf in enumerate(unread):
        try:
            new = edited(m.config, leaf, wd, bodies=list(m.config["body_models"]))
        except CannotEditAlone:
            continue
        assert _every_output(wd, new, f"unread{i}.yaml") != base, f"{leaf}: no rule reads it"


def _every_output(wd: Path, cfg: dict, name: str) -> set[str]:
    """The outputs of every job of the study ``cfg`` (a dry run of all of it: jobs an edit removes count too)."""
    path = wd / name
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    r = snakemake(wd, "--configfile", str(path), "-n", "-F", "--nolock", "--cores", "1")
    return set(re.findall(r"^\s+output: (.+)$", r.stdout + r.stderr, flags=re.M))


def _fits(m) -> set[str]:
    """The rules whose outputs the fitted sets' gains jobs read, directly or through other rules."""
    return {r for r in m.paths if "gains_fitted" in m.downstream([r])}


def _check_leaf(study, m, leaf: str, name: str) -> tuple[str | None, str | None]:
    """(why the key cannot change alone, or a mismatch between Snakemake and the workflow's reading), both None
    if fine. The edit is made to the validated config (defaults filled in: every leaf is there)."""
    wd = study[0]
    try:
        new = edited(m.config, leaf, wd, bodies=list(m.config["body_models"]))
    except CannotEditAlone as why:
        return f"{leaf}: {why}", None
    want = set(m.reruns(leaf))
    got = config_param_changes(wd, new, name)  # exactly the rules whose recorded params differ
    if got != want:
        return None, f"{leaf}: reruns {sorted(got)}, read from the rules {sorted(want)}"
    if not want & _fits(m):
        return None, None
    # through a fit, the fitted sets' gains and trials (their inputs updated)
    missing = {"gains_fitted", "simulate"} - set(planned(dry_run(wd, new, name)))
    return None, (f"{leaf}: does not rerun the fitted sets' {sorted(missing)}" if missing else None)


def _sample_leaves(m) -> list[str]:
    """One edited key per rule (the first leaf that a rule not yet covered holds), and the structure keys."""
    out, covered = [], set()
    for leaf in leaf_paths(m.config):
        new = set(m.reruns(leaf)) - covered
        if new and not leaf.startswith(("analysis.f_", "analysis.spectral.")):
            out.append(leaf)
            covered |= set(m.reruns(leaf))
    return [*out, "analysis.spectral.overlap", "simulation.trials"]


def _run_leaves(study, m, leaves) -> list[str]:
    """The keys that cannot change alone (with why); asserts that every other key reruns as read."""
    with ThreadPoolExecutor(2) as pool:
        notes = list(pool.map(lambda ik: _check_leaf(study, m, ik[1], f"edit{ik[0]}.yaml"), enumerate(leaves)))
    wrong = [w for _, w in notes if w]
    assert not wrong, "\n".join(wrong)
    return [s for s, _ in notes if s]


@pytest.mark.workflow
def test_one_key_per_rule_reruns_what_the_rules_say(tiny_study, tiny_reruns):
    m = tiny_reruns
    leaves = _sample_leaves(m)
    covered = {r for leaf in leaves for r in m.reruns(leaf)}
    assert covered == {r for leaf in leaf_paths(m.config) for r in m.reruns(leaf)}
    skipped = _run_leaves(tiny_study, m, leaves)
    assert not skipped, skipped


def _module_files(wd: Path, modules) -> dict[str, Path]:
    return {m: wd / LIB / source_file(m).relative_to(SRC.parent) for m in modules}


def _module_mismatch(study, m, module: str) -> str | None:
    wd, _, cfgfile = study
    f = _module_files(wd, [module])[module]
    got, want = module_param_changes(wd, f, cfgfile), set(m.module_reruns(module))
    return None if got == want else f"{module}: reruns {sorted(got)}, read from the stages {sorted(want)}"


# one module per layer
LAYER_SAMPLE = [
    "dipbalance.core.bands",
    "dipbalance.core._kernel",
    "dipbalance.fit.groups",
    "dipbalance.claims.verdict",
    "dipbalance.plots.style",
    "dipbalance.io",
    "dipbalance.pipeline.closed_form",
]


@pytest.mark.workflow
def test_one_module_per_layer_reruns_the_rules_that_import_it(tiny_study, tiny_reruns):
    m = tiny_reruns
    assert {"ip", "spectral", "tables"} <= set(m.module_reruns("dipbalance.core.bands"))
    wrong = [w for w in (_module_mismatch(tiny_study, m, mod) for mod in LAYER_SAMPLE) if w]
    assert not wrong, "\n".join(wrong)


@pytest.mark.reruns
@pytest.mark.workflow
def test_every_key_reruns_what_the_rules_say(tiny_study, tiny_reruns):
    skipped = _run_leaves(tiny_study, tiny_reruns, leaf_paths(tiny_reruns.config))
    print("\nkeys that cannot change alone:\n" + "\n".join(skipped))


@pytest.mark.reruns
@pytest.mark.workflow
def test_every_module_reruns_the_rules_that_import_it(tiny_study, tiny_reruns):
    mods = sorted({mod for r in tiny_reruns.modules.values() for mod in r})
    wrong = [w for w in (_module_mismatch(tiny_study, tiny_reruns, mod) for mod in mods) if w]
    assert not wrong, "\n".join(wrong)


@pytest.mark.workflow
def test_reruns_command_prints_what_an_edit_reruns(tiny_study):
    wd, _, cfgfile = tiny_study
    cmd = [sys.executable, "-m", "dipbalance_workflow", "reruns", "--configfile", str(cfgfile)]
    r = subprocess.run([*cmd, "analysis.window"], capture_output=True, text=True, env=env(wd), cwd=wd, check=True)
    assert r.stdout.startswith("editing analysis.window reruns: ip (") and "spectral (" not in r.stdout
    r = subprocess.run([*cmd, "no.such_key"], capture_output=True, text=True, env=env(wd), cwd=wd)
    assert r.returncode == 2 and "no config key no.such_key" in r.stderr
    # a key that decides which jobs exist: the edited study's dry run, beyond what is pending, in words
    cfg = tiny_study[1]
    sweep = cfg["sweeps"]["table1_beta"]
    new_sets = len(sweep["alpha"]) * len(sweep["sigma_r"])  # beta[0] moved: one new set per alpha x sigma_r
    r = subprocess.run([*cmd, "sweeps.table1_beta.beta"], capture_output=True, text=True, env=env(wd), cwd=wd)
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"gains ({new_sets} new jobs)" in r.stdout, r.stdout
    assert f"simulate ({new_sets * cfg['simulation']['trials']} new jobs)" in r.stdout, r.stdout


@pytest.mark.workflow
def test_config_on_the_command_line_edits_the_default_config(tiny_study, tmp_path):
    """`--config k=v` alone applies to config/config.yaml (only --configfile replaces it): here the
    default config is the tiny study's, and raising its trials plans exactly one new trial per set."""
    src, cfg, cfgfile = tiny_study
    wd = tmp_path / "wf"
    shutil.copytree(src, wd, symlinks=True)
    shutil.copy(cfgfile, wd / "config/config.yaml")
    n = cfg["simulation"]["trials"]
    r = snakemake(wd, "-n", "--cores", "1", "--config", f"simulation={{'trials': {n + 1}}}")
    text = r.stdout + r.stderr
    sims = [ln for ln in text.splitlines() if ln.strip().startswith("output: results/sim/")]
    assert sims and all(ln.endswith(f"trial_{n:02d}.parquet") for ln in sims), sims[:3]
    r = snakemake(wd, "-n", "--cores", "1", "--config", "comparison_note=1", check=False)
    assert r.returncode != 0 and "unknown key 'comparison_note'" in r.stdout + r.stderr


def test_the_package_version_has_one_source():
    from importlib.metadata import version

    import dipbalance

    assert version("dipbalance") == dipbalance.__version__
    assert "version = " not in (ROOT / "pyproject.toml").read_text().split("[tool.setuptools.dynamic]")[0]
