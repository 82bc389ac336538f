"""``python -m dipbalance_workflow reruns [--configfile F] [KEY ...]``: what an edit reruns (:mod:`.reruns`);
``python -m dipbalance_workflow outputs [--configfile F] [--html PATH]``: what the study makes (:mod:`.outputs`).

reruns: with keys, one line each in words: the rules whose jobs' params hold the key, with their job counts,
then what depends on them; for a key that decides which jobs exist (a sweep, ``simulation.trials``), what a dry
run of the study with the key edited plans, by rule. Without keys, every config leaf (``leaf: rules``) and every
library module (``module: rules whose code digest holds it``).

outputs: every output group of the study (the report's categories, the report's sections, the other tables and
data, the directories of the per-set jobs), by directory, and the HTML report at ``--html`` if given.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .digest import SRC, module_of
from .outputs import study_outputs, summary
from .reruns import describe, leaf_paths, load_rules, load_study


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dipbalance_workflow", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reruns", help="what an edit of a config key (or of each key and module) reruns")
    r.add_argument("keys", nargs="*", help="dotted config keys, e.g. analysis.window (none: every key and module)")
    r.add_argument("--json", action="store_true", help="print the study's rules, jobs and modules as JSON")
    o = sub.add_parser("outputs", help="every output group of the study, by directory")
    o.add_argument("--html", help="the HTML report made by snakemake --report, listed last")
    for s in (r, o):
        s.add_argument("--configfile", default="config/config.yaml", help="the study (default: config/config.yaml)")
        s.add_argument("--workflow", default=".", help="the workflow's directory, with its Snakefile (default: here)")
    return p


def _outputs(a) -> int:
    _, rules = load_rules(Path(a.workflow).resolve(), Path(a.configfile).resolve())
    groups = study_outputs(rules)
    if a.html:
        groups["HTML report"] = [a.html]
    print(summary(groups))
    return 0


def _reruns(a) -> int:
    study = load_study(a.workflow, a.configfile)
    if a.json:
        print(study.to_json())
        return 0
    leaves = leaf_paths(study.config)
    unknown = [k for k in a.keys if not any(lf == k or lf.startswith(k + ".") for lf in leaves)]
    if unknown:
        print(f"error: no config key {', '.join(unknown)} in {a.configfile}", file=sys.stderr)
        return 2
    if a.keys:
        for k in a.keys:
            print(describe(study, k, a.workflow, a.configfile))
        return 0
    for leaf in leaves:
        print(f"{leaf}: {' '.join(study.reruns(leaf)) or '-'}")
    for path in sorted([*SRC.rglob("*.py"), *SRC.rglob("*.c")]):
        if "__pycache__" not in path.parts:
            m = module_of(path)
            print(f"{m}: {' '.join(study.module_reruns(m)) or '-'}")
    return 0


def main(argv=None) -> int:
    a = _parser().parse_args(argv)
    try:
        return _outputs(a) if a.cmd == "outputs" else _reruns(a)
    except (OSError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
