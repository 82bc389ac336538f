"""The package's structure: the layer contract, function size, and no repeated blocks across modules."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "dipbalance"
PY_FILES = sorted(p for p in SRC.rglob("*.py"))


def test_layer_contract():
    """core -> fit | claims | plots -> io -> pipeline -> cli, and nothing of Snakemake nor of the workflow's
    machinery (workflow/engine), checked by import-linter (pyproject.toml)."""
    r = subprocess.run(
        [str(Path(sys.executable).parent / "lint-imports"), "--no-cache"], cwd=ROOT, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "2 kept, 0 broken" in r.stdout


def test_contract_catches_an_upward_import(tmp_path):
    """The contract is live: a core module importing the pipeline breaks it."""
    pkg = tmp_path / "dipbalance"
    import shutil

    shutil.copytree(SRC, pkg, ignore=shutil.ignore_patterns("*.so", "__pycache__"))
    (pkg / "core" / "bands.py").write_text(
        (pkg / "core" / "bands.py").read_text() + "\nfrom ..pipeline import config  # noqa\n"
    )
    cfg = (ROOT / "pyproject.toml").read_text()
    (tmp_path / "pyproject.toml").write_text(cfg)
    r = subprocess.run(
        [str(Path(sys.executable).parent / "lint-imports"), "--no-cache"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"},
    )
    assert r.returncode != 0
    assert "dipbalance.core.bands -> dipbalance.pipeline.config" in r.stdout


def _functions(tree):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


@pytest.mark.parametrize("path", PY_FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_functions_are_short(path):
    """No function body over 60 lines (docstring excluded)."""
    tree = ast.parse(path.read_text())
    long = []
    for fn in _functions(tree):
        body = fn.body[1:] if ast.get_docstring(fn) else fn.body
        if not body:
            continue
        n = body[-1].end_lineno - body[0].lineno + 1
        if n > 60:
            long.append(f"{fn.name}: {n} lines")
    assert not long, long


@pytest.mark.parametrize("path", PY_FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_no_function_level_imports(path):
    """Imports sit at module top; a function-level import must say why (a comment on its line)."""
    lines = path.read_text().splitlines()
    bad = []
    for fn in _functions(ast.parse(path.read_text())):
        for node in ast.walk(fn):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and "#" not in lines[node.lineno - 1]:
                bad.append(f"{fn.name}: line {node.lineno}")
    assert not bad, bad


def _windows(path, size=6):
    lines = [ln.strip() for ln in path.read_text().splitlines()]
    # comments, imports and docstring quotes are not code that two modules could share
    lines = [ln for ln in lines if ln and not ln.startswith(("#", "import ", "from ", '"""'))]
    for i in range(len(lines) - size + 1):
        block = tuple(lines[i : i + size])
        # blocks of closing brackets, decorators or docstring boilerplate are not code worth sharing
        if sum(len(ln) > 12 for ln in block) >= 4:
            yield block


def test_no_block_repeated_across_modules():
    """No six consecutive (non-blank, non-comment) lines appear in two modules of src/."""
    where = defaultdict(set)
    for p in PY_FILES:
        for block in _windows(p):
            where[block].add(str(p.relative_to(SRC)))
    shared = {b: f for b, f in where.items() if len(f) > 1}
    assert not shared, [(sorted(f), b[0]) for b, f in list(shared.items())[:5]]


PACKAGES = sorted(p.parent for p in SRC.rglob("__init__.py") if "__pycache__" not in p.parts)


@pytest.mark.parametrize("pkg", PACKAGES, ids=lambda p: ".".join(p.relative_to(SRC.parent).parts))
def test_each_package_lists_exactly_its_modules(pkg):
    """A package's docstring (its catalogue) names every module and subpackage it holds, and none it does not:
    ``dipbalance.core.ip`` for core/ip.py (private modules such as core/_kernel.c aside)."""
    name = ".".join(pkg.relative_to(SRC.parent).parts)
    doc = ast.get_docstring(ast.parse((pkg / "__init__.py").read_text())) or ""
    children = {p.stem for p in pkg.glob("*.py") if not p.stem.startswith("_")}
    children |= {p.parent.name for p in pkg.glob("*/__init__.py")}
    named = set(re.findall(rf"{re.escape(name)}\.(\w+)", doc))
    assert not children - named, f"{name}: {sorted(children - named)} missing from its docstring"
    extra = {n for n in named if not n.startswith("_")} - children
    assert not extra, f"{name}: its docstring names {sorted(extra)}, which it does not hold"


@pytest.mark.parametrize("path", PY_FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_functions_take_at_most_eight_parameters(path):
    """No function of the library takes more than 8 parameters (``self``/``cls`` aside): a longer list is a
    settings object or a problem object waiting to be named."""
    tree = ast.parse(path.read_text())
    many = []
    for fn in _functions(tree):
        a = fn.args
        names = [x.arg for x in (*a.posonlyargs, *a.args, *a.kwonlyargs)]
        n = len(names) + (a.vararg is not None) + (a.kwarg is not None) - (names[:1] in (["self"], ["cls"]))
        if n > 8:
            many.append(f"{fn.name} ({n})")
    assert not many, f"{path.relative_to(SRC)}: {', '.join(many)}"


def test_the_stage_adapters_stay_thin():
    """The stage adapters (``pipeline/`` without its config validation, ``pipeline/config.py``) hold at most 2,000
    lines: a stage reads its artifacts, makes one library call and writes; tables, statistics and records built
    from results belong to the layer that computes them."""
    files = [p for p in (SRC / "pipeline").glob("*.py") if p.name != "config.py"]
    n = sum(len(p.read_text().splitlines()) for p in files)
    assert n <= 2000, f"pipeline/ without config.py: {n} lines"
