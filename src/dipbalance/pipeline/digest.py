"""Code digests from imports: what a rule's ``code`` param hashes.

Snakemake tracks a rule's own code and script, not the modules they import. A rule therefore
declares a ``code`` param whose value changes whenever a module of this package that its stage
imports changes. The modules are found, not listed: :func:`module_closure` walks the
``import`` statements (``ast``) of the stage's entry point and of every ``dipbalance`` module
it reaches, transitively, with the packages' ``__init__.py`` (executed on import). A compiled
module has no Python source; its C source of the same name (``core/_kernel.c``) stands for it.

The walk is conservative: an import inside a function counts as much as one at the top, so the
closure holds every module the stage can load (``tests/test_stages.py`` checks that it holds
every module an import of the entry point actually loads). Sources are read once per process
(a Snakemake run parses the workflow once).
"""

from __future__ import annotations

import ast
import hashlib
from collections.abc import Iterable
from functools import cache
from pathlib import Path

import dipbalance

__all__ = ["PACKAGE", "SRC", "module_closure", "script_imports", "source_file", "code_digest", "module_of"]

PACKAGE = "dipbalance"
SRC = Path(dipbalance.__file__).parent  # the installed (or editable) package's sources


def source_file(module: str) -> Path | None:
    """The file a ``dipbalance`` module is built from: ``x.py``, ``x/__init__.py``, or for a compiled
    module the C source ``x.c``; None for a name that is not a module of the package (a class or
    function imported with ``from .m import name``)."""
    parts = module.split(".")
    if parts[0] != PACKAGE:
        return None
    base = SRC.joinpath(*parts[1:])
    for cand in (base.with_suffix(".py"), base / "__init__.py", base.with_suffix(".c")):
        if cand.is_file():
            return cand
    return None


def module_of(path: Path) -> str:
    """The dotted name of a source file of the package (``core/ip.py`` -> ``dipbalance.core.ip``)."""
    rel = Path(path).resolve().relative_to(SRC.resolve()).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join([PACKAGE, *parts])


def _resolve(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _import_nodes(body: list) -> list:
    """The import statements of a statement list, also those nested in functions, classes and blocks
    (statements only: an import is never part of an expression)."""
    out = []
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            out.append(node)
        for attr in ("body", "orelse", "finalbody", "handlers", "cases"):
            sub = getattr(node, attr, None)
            if isinstance(sub, list):
                out += _import_nodes(sub)
    return out


def _imported(tree: ast.Module, module: str | None, is_package: bool = False) -> set[str]:
    """Every ``dipbalance`` module named by an import statement of ``tree`` (also ``from m import x``
    where ``x`` is a submodule)."""
    out: set[str] = set()
    for node in _import_nodes(tree.body):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif node.level and module is None:
            continue  # a relative import outside the package cannot reach it
        else:
            target = _resolve(node, module, is_package) if node.level else (node.module or "")
            out.add(target)
            out |= {f"{target}.{a.name}" for a in node.names}
    return {m for m in out if m.split(".")[0] == PACKAGE and source_file(m) is not None}


def _with_parents(module: str) -> set[str]:
    parts = module.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts) + 1)}


@cache
def _direct(module: str) -> frozenset[str]:
    path = source_file(module)
    if path is None or path.suffix != ".py":
        return frozenset()
    tree = ast.parse(path.read_text(), str(path))
    return frozenset(_imported(tree, module, path.name == "__init__.py"))


def module_closure(entries: Iterable[str]) -> set[str]:
    """Every ``dipbalance`` module that importing ``entries`` (dotted names) can load, themselves,
    their parent packages and compiled modules included."""
    todo = set().union(*(_with_parents(m) for m in entries)) if entries else set()
    seen: set[str] = set()
    while todo:
        m = todo.pop()
        if m in seen or source_file(m) is None:
            continue
        seen.add(m)
        for dep in _direct(m):
            todo |= _with_parents(dep) - seen
    return seen


def script_imports(path) -> set[str]:
    """The ``dipbalance`` modules a rule script (or any Python file outside the package) imports."""
    p = Path(path)
    return _imported(ast.parse(p.read_text(), str(p)), None)


@cache
def _file_digest(module: str) -> bytes:
    path = source_file(module)
    return hashlib.sha256(path.read_bytes() if path else b"").digest()


def code_digest(modules: Iterable[str]) -> str:
    """16 hex digits of the sources of ``modules`` (their names and contents, in name order)."""
    h = hashlib.sha256()
    for m in sorted(set(modules)):
        h.update(m.encode() + b"\0" + _file_digest(m))
    return h.hexdigest()[:16]
