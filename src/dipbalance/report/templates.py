"""The report's prose: text templates, package data ``report/templates/<name>.md``, read once at import.

A template file holds blocks, each opened by a marker line ``<!-- block -->`` and running to the next
marker; a block is Markdown with ``str.format`` placeholders (``{level}``), filled by the module that
renders it. Lines before the first marker (a comment saying what the file is) are not a block.
Because the files are read when this module is imported, the functions that fill them touch no file.
"""

from __future__ import annotations

import re
from importlib import resources

__all__ = ["TEMPLATES", "fill", "parse_blocks"]

_MARKER = re.compile(r"^<!-- (\w+) -->$", re.MULTILINE)


def parse_blocks(text: str) -> dict[str, str]:
    """``{block: text}`` of a template file, each block without the newlines around it."""
    parts = _MARKER.split(text)
    return {name: body.strip("\n") for name, body in zip(parts[1::2], parts[2::2], strict=True)}


def _load() -> dict[str, dict[str, str]]:
    folder = resources.files(__package__).joinpath("templates")
    return {
        f.name.removesuffix(".md"): parse_blocks(f.read_text(encoding="utf-8"))
        for f in folder.iterdir()
        if f.name.endswith(".md")
    }


#: ``{file name without .md: {block: text}}`` of every template file.
TEMPLATES: dict[str, dict[str, str]] = _load()


def fill(name: str, block: str, **values) -> str:
    """Block ``block`` of template file ``name`` with its placeholders filled from ``values``."""
    return TEMPLATES[name][block].format(**values)
