"""Code digests from imports: what the ``code`` of a rule's ``stage`` param hashes.

Snakemake reruns a ``script:`` rule when its script changes, not when a module the script imports
changes. A rule therefore passes ``stage=stage("<module>.<function>")`` (``workflow/rules/common.smk``), whose
``code`` is :func:`script_code` of the stage script with the stage's module: it changes whenever the code of the
script, of the stage module or of a module of the ``dipbalance`` library they can load changes,
or a data file of such a package (its text templates, the paper's numbers); an edit of a comment, a
docstring or the layout changes nothing (the digest is of the syntax tree). The modules are found, not
listed: :func:`module_closure` walks the ``import`` statements (``ast``) of the script and of every
``dipbalance`` module it reaches, transitively, with the packages' ``__init__.py`` (executed on
import). A compiled module has no Python source; its C source of the same name (``core/_kernel.c``)
stands for it.

The walk is conservative: an import inside a function counts as much as one at the top, so the
closure holds every module the script can load (``tests/test_contract.py`` checks that it
holds every module an import of the script's modules actually loads). Sources are read once per process
(a Snakemake run parses the workflow once).

:func:`use_import_cache` keeps what each file's import statements name, and the digest of its syntax tree, in
a JSON file (the workflow's: ``.snakemake/dipbalance/imports.json``), keyed by the SHA-256 of the file's text
(and the module's name), so a start parses only the files that changed; which of the named modules exist is
looked up again at each start.
"""

from __future__ import annotations

import ast
import atexit
import hashlib
import json
import os
from collections.abc import Iterable
from functools import cache
from pathlib import Path

import dipbalance

__all__ = [
    "PACKAGE",
    "SRC",
    "module_closure",
    "script_imports",
    "source_file",
    "code_digest",
    "module_of",
    "use_import_cache",
    "save_import_cache",
    "script_modules",
    "script_code",
]

PACKAGE = "dipbalance"
SRC = Path(dipbalance.__file__).parent  # the installed (or editable) package's sources


@cache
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


def _named(tree: ast.Module, module: str | None, is_package: bool = False) -> set[str]:
    """Every dotted name an import statement of ``tree`` names as a module or may name as one (also
    ``m.x`` for ``from m import x``, where ``x`` may be a submodule), inside the package or not."""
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
    return out


class _ImportCache:
    """What :func:`_named` gave for a file's text and module name, and :func:`_code_of` for a text: loaded
    from ``path``, and the entries used since, which :meth:`save` writes back (so the file never holds a
    stale entry)."""

    def __init__(self, path: Path | None):
        self.path, self.used, self.loaded = path, {}, {}
        if path is not None:
            try:
                loaded = json.loads(path.read_text())
                self.loaded = loaded if isinstance(loaded, dict) else {}
            except (OSError, ValueError):
                pass  # none yet, or unreadable: every file is parsed

    def named(self, text: str, filename: str, module: str | None, is_package: bool) -> set[str]:
        key = hashlib.sha256(f"{module}\0{is_package}\0{text}".encode()).hexdigest()
        if key not in self.used:
            hit = self.loaded.get(key)
            if not isinstance(hit, list):
                hit = sorted(_named(ast.parse(text, filename), module, is_package))
            self.used[key] = hit
        return set(self.used[key])

    def code(self, text: str, filename: str) -> bytes:
        key = "code:" + hashlib.sha256(text.encode()).hexdigest()
        if key not in self.used:
            hit = self.loaded.get(key)
            if not isinstance(hit, str):
                hit = hashlib.sha256(_code_of(text, filename)).hexdigest()
            self.used[key] = hit
        return bytes.fromhex(self.used[key])

    def save(self) -> None:
        if self.path is None or self.used == self.loaded:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_name(f"{self.path.name}.{os.getpid()}.tmp")
            tmp.write_text(json.dumps(self.used, sort_keys=True))
            os.replace(tmp, self.path)  # whole or not at all, also with two Snakemake starts at once
        except OSError:
            pass  # a read-only working directory: the next start parses again


_CACHE = _ImportCache(None)


def use_import_cache(path) -> None:
    """Look up and keep the files' import statements in the JSON file ``path`` from now on (written back by
    :func:`save_import_cache`, which runs when the process exits); ``None``: parse every file, keep nothing."""
    global _CACHE
    _CACHE = _ImportCache(None if path is None else Path(path))
    _direct.cache_clear()
    _file_digest.cache_clear()
    atexit.register(save_import_cache)


def save_import_cache() -> None:
    """Write the entries used since :func:`use_import_cache`, if they differ from the file's."""
    _CACHE.save()


def _imported(text: str, filename: str, module: str | None, is_package: bool = False) -> set[str]:
    """Every ``dipbalance`` module named by an import statement of the source ``text``."""
    named = _CACHE.named(text, filename, module, is_package)
    return {m for m in named if m.split(".")[0] == PACKAGE and source_file(m) is not None}


def _with_parents(module: str) -> set[str]:
    parts = module.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts) + 1)}


@cache
def _direct(module: str) -> frozenset[str]:
    path = source_file(module)
    if path is None or path.suffix != ".py":
        return frozenset()
    return frozenset(_imported(path.read_text(), str(path), module, path.name == "__init__.py"))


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
    return _imported(p.read_text(), str(p), None)


def _code_of(text: str, filename: str) -> bytes:
    """What a Python source does: its syntax tree without comments, docstrings and layout (an edit of those
    reruns nothing)."""
    tree = ast.parse(text, filename)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body:
            first = body[0]
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
                node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, include_attributes=False).encode()


def _data_files(package_dir: Path) -> list[Path]:
    """The data files a package reads (``templates/*.md``, ``paper.json``): every file below its directory that
    is not Python, compiled or C source, nor in a subpackage (a module of its own)."""
    out = []
    for p in sorted(package_dir.rglob("*")):
        rel = p.relative_to(package_dir)
        if not p.is_file() or p.suffix in (".py", ".pyc", ".so", ".c") or "__pycache__" in rel.parts:
            continue
        if any((package_dir / Path(*rel.parts[: i + 1]) / "__init__.py").exists() for i in range(len(rel.parts) - 1)):
            continue
        out.append(p)
    return out


@cache
def _file_digest(module: str) -> bytes:
    """A module's digest: its code (:func:`_code_of`; a C source as it is) and, for a package, its data files."""
    path = source_file(module)
    if path is None:
        return hashlib.sha256(b"").digest()
    h = hashlib.sha256(_CACHE.code(path.read_text(), str(path)) if path.suffix == ".py" else path.read_bytes())
    if path.name == "__init__.py":
        for f in _data_files(path.parent):
            h.update(b"\0" + str(f.relative_to(path.parent)).encode() + b"\0" + f.read_bytes())
    return h.digest()


def code_digest(modules: Iterable[str]) -> str:
    """16 hex digits of the code of ``modules`` (their names and :func:`_file_digest`, in name order)."""
    h = hashlib.sha256()
    for m in sorted(set(modules)):
        h.update(m.encode() + b"\0" + _file_digest(m))
    return h.hexdigest()[:16]


def script_modules(path, modules: Iterable[str] = ()) -> set[str]:
    """Every library module the script ``path`` can load when it runs with the library modules ``modules`` (a
    rule's stage module, which the script imports by name): :func:`module_closure` of both."""
    return module_closure(script_imports(path) | set(modules))


def script_code(path, modules: Iterable[str] = ()) -> str:
    """The code digest of the script ``path`` run with the library modules ``modules``: 16 hex digits of the
    digest of :func:`script_modules` and of the script's own code."""
    p = Path(path)
    digest = code_digest(script_modules(p, modules))
    return hashlib.sha256(digest.encode() + b"\0" + _CACHE.code(p.read_text(), str(p))).hexdigest()[:16]
