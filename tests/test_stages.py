"""The rerun contract (dipbalance.pipeline.stages and .digest): settings restricted to what a stage reads,
code digests from imports, and the derived rerun matrix checked against real Snakemake dry runs."""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml
from rerun_helpers import (
    CannotEditAlone,
    config_param_changes,
    direct_rules,
    dry_run,
    edited,
    module_param_changes,
    planned,
)
from workflow_helpers import LIB, ROOT, env, snakemake

from dipbalance.core.errors import ConfigError
from dipbalance.pipeline import digest
from dipbalance.pipeline.config import check_config
from dipbalance.pipeline.digest import SRC, module_closure, script_imports, source_file
from dipbalance.pipeline.runner import PRELOAD
from dipbalance.pipeline.stages import (
    STAGES,
    check_rules,
    leaf_paths,
    module_matrix,
    rerun_matrix,
    restrict,
    stage_call,
    stage_code,
    stage_modules,
    stage_params,
)

SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"


def _validated(path) -> dict:
    return check_config(yaml.safe_load(Path(path).read_text()), SCHEMA, ROOT).config


# ============================================================================ settings
def test_restrict_keeps_exactly_the_named_keys():
    cfg = {"a": {"x": 1, "y": [2, 3], "z": {"p": 4, "q": 5}}, "b": 6}
    out = restrict(cfg, ["a.y", "a.z.q", "b"])
    assert out == {"a": {"y": [2, 3], "z": {"q": 5}}, "b": 6}
    out["a"]["y"].append(9)
    assert cfg["a"]["y"] == [2, 3]  # a copy
    # an absent optional key is left out, its section is there
    assert restrict(cfg, ["a.w", "c.d"]) == {"a": {}, "c": {}}
    assert restrict(cfg, ["a"]) == {"a": cfg["a"]}


def test_a_stage_cannot_read_an_undeclared_key():
    cfg = _validated(ROOT / "config/config.yaml")
    ip = stage_params(cfg, "ip")
    assert set(ip) == {"analysis"} and "spectral" not in ip["analysis"]
    sp = stage_params(cfg, "spectral")["analysis"]
    assert set(sp) == {"spectral", "com_height", "confidence"} and "enabled" not in sp["spectral"]
    with pytest.raises(KeyError):
        ip["analysis"]["spectral"]


def test_grids_default_to_the_fit_grids_in_the_validated_config():
    raw = yaml.safe_load((ROOT / "config/test/tiny.yaml").read_text())
    del raw["fit"]["groups"], raw["delay_study"]["refit"]
    cfg = check_config(raw, SCHEMA, ROOT).config
    for sect in (cfg["fit"]["groups"], cfg["delay_study"]["refit"]):
        assert sect == {"beta": cfg["fit"]["beta"], "sigma_r": cfg["fit"]["sigma_r"]}


def _rule(name, **params):
    return SimpleNamespace(name=name, params=SimpleNamespace(items=lambda: params.items()))


def test_check_rules_rejects_a_rule_without_its_stage_settings():
    cfg = _validated(ROOT / "config/test/tiny.yaml")
    good = {**stage_params(cfg, "ip"), "code": stage_code("ip", ROOT)}
    check_rules([_rule("ip", **good)], cfg, ROOT)
    with pytest.raises(ConfigError, match="rule ip: params analysis"):
        check_rules([_rule("ip", **{**good, "analysis": cfg["analysis"]})], cfg, ROOT)  # a whole section
    with pytest.raises(ConfigError, match="rule ip: params code"):
        check_rules([_rule("ip", **{**good, "code": stage_code("spectral", ROOT)})], cfg, ROOT)
    with pytest.raises(ConfigError, match="no entry"):
        check_rules([_rule("new_rule")], cfg, ROOT)


# ============================================================================ code digests
def test_closure_follows_imports_transitively():
    mods = module_closure(["dipbalance.pipeline.analysis"])
    # core/ip.py imports core/bands.py and the compiled kernel (whose C source stands for it)
    assert {"dipbalance.core.ip", "dipbalance.core.bands", "dipbalance.core._kernel", "dipbalance"} <= mods
    assert source_file("dipbalance.core._kernel") == SRC / "core/_kernel.c"
    # the filter estimator's stage does not import the co-spectral one
    assert "dipbalance.core.spectral" not in mods
    assert "dipbalance.core.spectral" in stage_modules("spectral", ROOT)


# A fresh interpreter imports the heavy third-party libraries once, then forks one child per entry that
# imports the entry and reports the package modules it then holds (the package itself is imported only
# in the children, so each child's list is that entry's own).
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


def test_every_module_an_entry_loads_is_in_its_digest():
    """Independent of the AST walk: each stage's entry modules are imported in a fresh process; every
    package module it then holds must be in the rule's code digest."""
    entries = {}
    for rule, st in STAGES.items():
        mods = sorted(script_imports(ROOT / st.entry)) if st.script else [st.entry]
        entries.setdefault(" ".join(mods), []).append(rule)
    arg = json.dumps([k.split() for k in entries])
    r = subprocess.run([sys.executable, "-c", _LOADER, arg], capture_output=True, text=True, check=True, env=env())
    loaded = json.loads(r.stdout)
    for key, rules in entries.items():
        assert "dipbalance.pipeline" in loaded[key]
        for rule in rules:
            missing = set(loaded[key]) - stage_modules(rule, ROOT)
            assert not missing, f"rule {rule}: {sorted(missing)} loaded but not in its code digest"


def test_import_cache_gives_the_closures_of_a_full_parse(tmp_path, monkeypatch):
    """The import cache (what a Snakemake start reads instead of parsing every file): a cached start
    gives every stage the closure and digest a parse of every file gives; it parses nothing it has
    seen (ast.parse made to fail), parses a changed text again, and a damaged cache file is ignored."""
    cache = tmp_path / ".snakemake/dipbalance/imports.json"

    def closures():
        return {r: (stage_modules(r, ROOT), stage_code(r, ROOT)) for r in STAGES}

    try:
        digest.use_import_cache(None)
        parsed = closures()
        digest.use_import_cache(cache)
        assert closures() == parsed
        digest.save_import_cache()
        written = json.loads(cache.read_text())
        modules = {m for r in parsed for m in parsed[r][0] if source_file(m).suffix == ".py"}
        scripts = {(ROOT / st.entry).read_text() for st in STAGES.values() if st.script}
        assert len(written) == len(modules) + len(scripts)  # one entry per file parsed, nothing else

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


def test_editing_a_module_changes_the_digest_of_the_rules_that_import_it(tmp_path):
    """Through the real files: a copy of the package with core/bands.py edited."""
    lib = tmp_path / "dipbalance"
    import shutil

    shutil.copytree(SRC, lib, ignore=shutil.ignore_patterns("__pycache__"))
    (lib / "core/bands.py").write_text((lib / "core/bands.py").read_text() + "\n# an edit\n")
    code = (
        "from dipbalance.pipeline.stages import stage_code\n"
        f"print(stage_code('ip', {str(ROOT)!r}), stage_code('gains', {str(ROOT)!r}))"
    )
    e = env()
    e["PYTHONPATH"] = str(tmp_path)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=e)
    ip, gains = r.stdout.split()
    assert ip != stage_code("ip", ROOT)  # ip imports core/bands.py (through core/ip.py)
    assert gains == stage_code("gains", ROOT)  # gains does not


# ============================================================================ the matrix, derived
def test_every_leaf_of_the_default_config_is_accounted_for():
    """Each leaf reruns some rule (params or structure), or is one of the few that reruns nothing."""
    cfg = _validated(ROOT / "config/config.yaml")
    m = rerun_matrix(cfg)
    idle = sorted(k for k, v in m.items() if not v["params"] and not v["structure"])
    assert all(k.startswith("human_data.") and k.endswith(".source") for k in idle), idle
    assert m["analysis.window"]["params"] and "spectral" not in m["analysis.window"]["params"]
    assert "ip" not in m["analysis.spectral.overlap"]["params"]
    assert "delay_closed_form" not in m["fit.beta.n"]["params"]
    # a fit key reruns the fit, which rewrites its optimum, so the fitted sets' trials rerun too
    assert m["fit.beta.n"]["fitted"] == ["gains_fitted", "simulate", "ip"]
    assert m["recordings.fit.n_boot"]["fitted"] and not m["simulation.sigma2"]["fitted"]


def test_reruns_command_prints_the_matrix():
    r = subprocess.run(
        [sys.executable, "-m", "dipbalance", "reruns", "--configfile", str(ROOT / "config/test/tiny.yaml")],
        capture_output=True,
        text=True,
        env=env(),
        cwd=ROOT,
        check=True,
    )
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("analysis.window "))
    direct, _, fitted = line.partition(" + fitted sets: ")
    assert "ip" in direct.split() and "spectral" not in direct.split()
    assert {"gains_fitted", "simulate", "ip", "spectral"} <= set(fitted.split())  # through the group fits
    assert any(ln.startswith("dipbalance.core.bands ") and " ip" in ln for ln in r.stdout.splitlines())


# ============================================================================ the matrix, against Snakemake
def _expected(matrix: dict, leaf: str) -> set[str]:
    return set(matrix[leaf]["params"])


def _check_leaf(study, matrix, leaf: str, name: str) -> tuple[str | None, str | None]:
    """(why the key cannot change alone, or a mismatch between Snakemake and the matrix), both None if fine.
    The edit is made to the validated config (defaults filled in: every leaf of the matrix is there)."""
    wd, cfg, _ = study
    cfg = check_config(cfg, wd / "workflow/schemas/config.schema.yaml", wd).config
    try:
        new = edited(cfg, leaf, bodies=list(cfg["body_models"]))
    except CannotEditAlone as why:
        return f"{leaf}: {why}", None
    want, structural = _expected(matrix, leaf), set(matrix[leaf]["structure"])
    if structural:  # jobs added or removed: what the dry run plans itself, within the derived rules
        got = direct_rules(dry_run(wd, new, name))
        bad = got - want - structural
        return None, (f"{leaf}: also reruns {sorted(bad)}" if bad else None)
    got = config_param_changes(wd, new, name)  # exactly the rules whose params hold the key
    if got != want:
        return None, f"{leaf}: reruns {sorted(got)}, derived {sorted(want)}"
    fitted = set(matrix[leaf]["fitted"])  # and through a fit, the fitted sets' jobs (their inputs updated)
    missing = fitted - set(planned(dry_run(wd, new, name))) if fitted else set()
    return None, (f"{leaf}: does not rerun the fitted sets' {sorted(missing)}" if missing else None)


def _tiny_matrix(study) -> dict:
    wd, cfg, _ = study
    return rerun_matrix(check_config(cfg, wd / "workflow/schemas/config.schema.yaml", wd).config)


def _sample_leaves(matrix: dict) -> list[str]:
    """One edited key per stage (the first leaf that only that key's stages hold), plus structure keys."""
    out, covered = [], set()
    for leaf, v in matrix.items():
        new = set(v["params"]) - covered
        if new and not v["structure"] and not leaf.startswith(("analysis.f_", "analysis.spectral.")):
            out.append(leaf)
            covered |= set(v["params"])
    return [*out, "analysis.spectral.overlap", "simulation.trials"]


def _run_leaves(study, leaves) -> list[str]:
    """The keys that cannot change alone (with why); asserts that every other key reruns as derived."""
    matrix = _tiny_matrix(study)
    with ThreadPoolExecutor(2) as pool:
        notes = list(pool.map(lambda ik: _check_leaf(study, matrix, ik[1], f"edit{ik[0]}.yaml"), enumerate(leaves)))
    wrong = [w for _, w in notes if w]
    assert not wrong, "\n".join(wrong)
    return [s for s, _ in notes if s]


@pytest.mark.workflow
def test_one_key_per_stage_reruns_what_the_matrix_says(tiny_study):
    matrix = _tiny_matrix(tiny_study)
    leaves = _sample_leaves(matrix)
    covered = {r for leaf in leaves for r in matrix[leaf]["params"]}
    # every rule that holds a key of the tiny config (figA1 and fig_delay read only figures.style, absent there)
    assert covered == {r for v in matrix.values() for r in v["params"]}
    skipped = _run_leaves(tiny_study, leaves)
    assert not skipped, skipped


def _module_files(wd: Path, modules) -> dict[str, Path]:
    return {m: wd / LIB / source_file(m).relative_to(SRC.parent) for m in modules}


def _module_mismatch(study, mmatrix: dict, module: str) -> str | None:
    wd, _, cfgfile = study
    f = _module_files(wd, [module])[module]
    got = module_param_changes(wd, f, cfgfile)
    return None if got == set(mmatrix[module]) else f"{module}: reruns {sorted(got)}, derived {sorted(mmatrix[module])}"


# one module per layer, and the two the issue named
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
def test_one_module_per_layer_reruns_the_rules_that_import_it(tiny_study):
    wd = tiny_study[0]
    mmatrix = module_matrix(wd)
    assert {"ip", "spectral", "tables"} <= set(mmatrix["dipbalance.core.bands"])
    assert "spectral" in mmatrix["dipbalance.pipeline.analysis"]  # a stage module importing another
    wrong = [w for w in (_module_mismatch(tiny_study, mmatrix, m) for m in LAYER_SAMPLE) if w]
    assert not wrong, "\n".join(wrong)


@pytest.mark.reruns
@pytest.mark.workflow
def test_every_key_reruns_what_the_matrix_says(tiny_study):
    skipped = _run_leaves(tiny_study, list(_tiny_matrix(tiny_study)))
    print("\nkeys that cannot change alone:\n" + "\n".join(skipped))


@pytest.mark.reruns
@pytest.mark.workflow
def test_every_module_reruns_the_rules_that_import_it(tiny_study):
    wd = tiny_study[0]
    mmatrix = module_matrix(wd)
    wrong = [w for w in (_module_mismatch(tiny_study, mmatrix, m) for m in mmatrix) if w]
    assert not wrong, "\n".join(wrong)


@pytest.mark.workflow
def test_config_on_the_command_line_edits_the_default_config(tiny_study, tmp_path):
    """`--config k=v` alone applies to config/config.yaml (only --configfile replaces it): here the
    default config is the tiny study's, and raising its trials plans exactly one new trial per set."""
    import shutil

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


def test_slurm_profile_has_resources_for_every_rule():
    prof = yaml.safe_load((ROOT / "profiles/slurm/config.yaml").read_text())
    assert set(prof["set-resources"]) == set(STAGES), sorted(set(STAGES) ^ set(prof["set-resources"]))


def _rule_bodies() -> dict[str, str]:
    """Every rule of workflow/rules with its body."""
    import re

    return {
        name: body
        for smk in (ROOT / "workflow/rules").glob("*.smk")
        for name, body in re.findall(r"^rule (\w+):\n((?:[ \t].*\n|\n)*)", smk.read_text(), flags=re.M)
    }


def _pooled_rules() -> dict[str, str]:
    """The rules whose run: block calls pooled, each with its body (a `use rule a as b` copy with a's)."""
    import re

    bodies = _rule_bodies()
    pooled = {name: body for name, body in bodies.items() if "pooled(" in body}
    for smk in (ROOT / "workflow/rules").glob("*.smk"):
        for a, b in re.findall(r"^use rule (\w+) as (\w+)", smk.read_text(), flags=re.M):
            if a in pooled:
                pooled[b] = bodies[a]
    return pooled


def test_slurm_profile_gives_a_thread_to_every_pooled_rule():
    """The pooled rules take threads: 0 locally (their work queues for the worker pool); in a SLURM job
    step they run in the step's process, so the profile's set-threads must name exactly them."""
    import re

    pooled = _pooled_rules()
    for name, body in pooled.items():
        assert re.search(r"^\s+threads: 0\b", body, flags=re.M), f"rule {name} is pooled without threads: 0"
    prof = yaml.safe_load((ROOT / "profiles/slurm/config.yaml").read_text())
    assert pooled and set(prof["set-threads"]) == set(pooled), sorted(set(pooled) ^ set(prof["set-threads"]))


def test_pooled_rules_call_a_function_of_their_stage_module_and_import_nothing():
    """A pooled run: block names a function of its own stage's module (stage_call), which the code digest
    covers and the forkserver preloads; a fresh interpreter resolves every name to a function defined in
    that module. No run: block imports: Snakemake's process would load scipy and control in its job
    threads."""
    import re

    for name, body in _rule_bodies().items():
        run = body[body.index("    run:") :]
        assert not re.search(r"^\s+(from \S+ )?import ", run, flags=re.M), f"rule {name}'s run: block imports"
    calls = {}
    for name, body in _pooled_rules().items():
        run = body[body.index("    run:") :]
        funcs = re.findall(r'pooled\(\s*rule,\s*log\[0\],\s*"(\w+)"', run)
        assert len(funcs) == run.count("pooled("), f'rule {name}: pooled(rule, log[0], "<function>", ...)'
        assert STAGES[name].entry in PRELOAD, f"rule {name}: {STAGES[name].entry} is not preloaded"
        calls.update({f"{name}:{f}": stage_call(name, f) for f in funcs})
    assert {c.split(":")[0] for c in calls} >= {"simulate", "ip", "gains"}
    code = (
        "import json, pkgutil, sys\n"
        "t = json.loads(sys.argv[1])\n"
        "print(json.dumps({k: [callable(f := pkgutil.resolve_name(v)), f.__module__] for k, v in t.items()}))"
    )
    r = subprocess.run([sys.executable, "-c", code, json.dumps(calls)], capture_output=True, text=True, env=env())
    assert r.returncode == 0, r.stderr
    for key, (is_callable, module) in json.loads(r.stdout).items():
        assert is_callable and module == calls[key].split(":")[0], (key, module)
    with pytest.raises(ConfigError, match="script"):
        stage_call(next(r for r, st in STAGES.items() if st.script), "main")


def test_leaf_paths_of_a_nested_config():
    assert leaf_paths({"a": {"b": 1, "c": {"d": [1]}}, "e": {}}) == ["a.b", "a.c.d", "e"]


def test_the_package_version_has_one_source():
    from importlib.metadata import version

    import dipbalance

    assert version("dipbalance") == dipbalance.__version__
    assert "version = " not in (ROOT / "pyproject.toml").read_text().split("[tool.setuptools.dynamic]")[0]
