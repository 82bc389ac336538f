"""Markdown building blocks of every report: sections and their composition, table lines.

A report is a title, an introduction and a sequence of :class:`Section` objects, composed by
:func:`compose`; a stage that writes a section on its own (``results/report/groups.md``) writes
:meth:`Section.markdown` (:mod:`dipbalance.report.sections` takes it back).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

__all__ = ["Section", "compose", "cell", "table_line"]


@dataclass(frozen=True)
class Section:
    """A titled part of a report.

    Attributes
    ----------
    title : str
        The heading's text.
    body : str
        The Markdown under the heading.
    level : int
        The heading level of the section written on its own (:meth:`markdown`); inside the reproduction
        report every section is at level 2.
    """

    title: str
    body: str
    level: int = 2

    def heading(self, level: int | None = None) -> str:
        return f"{'#' * (self.level if level is None else level)} {self.title}"

    def markdown(self) -> str:
        """The section as a document of its own: its heading at :attr:`level`, a blank line, the body."""
        return f"{self.heading()}\n\n{self.body}"


def compose(title: str, intro: str, sections: Iterable[Section]) -> str:
    """A report: ``# title``, the introduction, then every section under a level-2 heading, a blank line
    between any two, and a final newline."""
    parts = [f"# {title}", intro, *(f"{s.heading(2)}\n\n{s.body}" for s in sections)]
    return "\n\n".join(parts) + "\n"


def cell(x: str) -> str:
    """A table cell's text: ``|`` escaped, newlines as spaces."""
    return x.replace("|", "\\|").replace("\n", " ")


def table_line(cells: Sequence[str]) -> str:
    """``| a | b |`` of the escaped cells."""
    return "| " + " | ".join(cell(c) for c in cells) + " |"
