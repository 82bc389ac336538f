"""What a study makes, read from its rules: the closing summary of ``make reproduce``
(``python -m dipbalance_workflow outputs``).

Nothing is listed by hand. The final products are the outputs of the rules without wildcards (``rule all``'s
inputs and what they are made from): those flagged ``report()`` by their report category (what the HTML report
shows), the other Markdown files under ``results/report/`` (the sections of the reproduction report), the other
tables, and the other data; the rules with wildcards (per set, fit, group or seed) by the directories they write.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Callable, Iterable
from pathlib import PurePosixPath

from snakemake.io import is_flagged

__all__ = ["study_outputs", "summary"]

SECTIONS = "Report sections"
TABLES = "Other tables"
DATA = "Other data"
PER_JOB = "Per set, fit and group"


def _group(f) -> str:
    if is_flagged(f, "report"):
        return f.flags["report"].category or "Report"
    p = PurePosixPath(str(f))
    if p.parent.name == "report" and p.suffix == ".md":
        return SECTIONS
    return TABLES if p.parent.name == "tables" else DATA


def study_outputs(rules: Iterable) -> dict[str, list[str]]:
    """Group -> the output paths of the rules ``rules`` (Snakemake's), in the rules' order: the report categories
    first, then :data:`SECTIONS`, :data:`TABLES`, :data:`DATA` and :data:`PER_JOB` (the first two levels of the
    paths of the rules with wildcards, such as ``results/sim/``)."""
    out: dict[str, list[str]] = {}
    later: dict[str, list[str]] = {SECTIONS: [], TABLES: [], DATA: [], PER_JOB: []}
    for rule in rules:
        for f in rule.output:
            if rule.wildcard_names:
                top = "/".join(PurePosixPath(str(f)).parts[:2]) + "/"
                later[PER_JOB] += [top] if "{" not in top and top not in later[PER_JOB] else []
                continue
            group = _group(f)
            (later[group] if group in later else out.setdefault(group, [])).append(str(f))
    return {**out, **{g: paths for g, paths in later.items() if paths}}


def _by_directory(paths: list[str]) -> list[str]:
    """``results/figures/: fig4 fig5 (.png .pdf)``: paths (and directories, ending in ``/``) by directory, the
    extensions that every file there has named once."""
    dirs: dict[str, dict[str, list[str]]] = {}
    for p in paths:
        path = PurePosixPath(p)
        name, suffix = (path.name + "/", "") if p.endswith("/") else (path.stem, path.suffix)
        dirs.setdefault(f"{path.parent}/", {}).setdefault(name, []).append(suffix)
    out = []
    for d, names in dirs.items():
        kinds = {tuple(s) for s in names.values()}
        if len(names) == 1 and len(next(iter(kinds))) == 1:
            ((name, (suffix,)),) = names.items()
            out.append(d + name + suffix)
        elif len(kinds) == 1 and len(next(iter(kinds))) > 1:
            out.append(f"{d}: {' '.join(names)} ({' '.join(next(iter(kinds)))})")
        else:
            out.append(f"{d}: {' '.join(n + x for n, xs in names.items() for x in xs)}")
    return out


def summary(groups: dict[str, list[str]], exists: Callable[[str], bool] = os.path.exists, width: int = 110) -> str:
    """The summary's text: a line per group and directory, and how many of the files do not exist (yet)."""
    label_w = max(len(g) for g in groups) + 2
    lines = ["Outputs of the study:"]
    for group, paths in groups.items():
        for i, text in enumerate(_by_directory(paths)):
            head = f"  {group if i == 0 else '':<{label_w}}"
            lines += textwrap.wrap(text, width, initial_indent=head, subsequent_indent=" " * (len(head) + 2))
    files = [p for paths in groups.values() for p in paths if not p.endswith("/")]
    missing = [p for p in files if not exists(p)]
    if missing:
        lines.append(f"Not made yet: {len(missing)} of these {len(files)} files, such as {missing[0]}.")
    return "\n".join(lines)
