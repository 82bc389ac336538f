"""The method map cannot go stale: every function, file and rule docs/method.md names exists."""

from __future__ import annotations

import importlib
import re

from workflow_helpers import ROOT

TEXT = (ROOT / "docs/method.md").read_text()
ROWS = [ln for ln in TEXT.splitlines() if ln.startswith("| ") and not ln.startswith("| paper") and "---" not in ln]
SRC = ROOT / "src/dipbalance"
# `core/model.py:forward_dynamics`: a function (or class) of a module under src/dipbalance/
NAMED = re.compile(r"`((?:\w+/)*\w+)\.py:(\w+)`")


def _rules() -> set[str]:
    names = set()
    for f in (ROOT / "workflow/rules").glob("*.smk"):
        names |= set(re.findall(r"^ *(?:rule|checkpoint) (\w+):", f.read_text(), flags=re.M))  # also in an if block
        names |= set(re.findall(r"^use rule \w+ as (\w+)", f.read_text(), flags=re.M))
    return names


def test_table_has_a_row_for_every_equation_figure_and_appendix():
    items = [r.split("|")[1].strip() for r in ROWS]
    for k in range(1, 13):
        assert f"Eq. ({k})" in items
    for name in (
        "Table 1",
        "Table 2",
        "Fig. 4",
        "Fig. 5a",
        "Fig. 5b",
        "Fig. 5c",
        "Fig. 5d",
        "Fig. 5e",
        "Fig. 6",
        "App. 1",
        "App. 2",
        "App. 3",
        "App. 4",
    ):
        assert name in items, name


def test_every_named_function_exists():
    cells = [r.split("|")[3] for r in ROWS]
    named = NAMED.findall("\n".join(cells))
    assert len(named) > 30
    for path, fn in named:
        m = importlib.import_module("dipbalance." + path.replace("/", "."))
        assert hasattr(m, fn), f"dipbalance/{path}.py:{fn} named in docs/method.md does not exist"
    # every code name in the function column is of that form, or a file of the package
    for cell in cells:
        for name in re.findall(r"`([^`]+)`", cell):
            if not NAMED.fullmatch(f"`{name}`"):
                assert (SRC / name).is_file(), f"{name} named in docs/method.md is not a file under src/dipbalance"


def test_every_named_rule_exists():
    rules = _rules()
    for row in ROWS:
        cell = row.split("|")[4]
        for name in re.findall(r"`(\w+)`", cell):
            assert name in rules, f"rule {name} named in docs/method.md does not exist"
    assert {"gains", "simulate", "ip", "tables", "closed_form", "fig4", "fig5", "fig6", "figA1"} <= rules
