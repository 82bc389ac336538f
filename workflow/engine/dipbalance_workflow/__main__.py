"""``python -m dipbalance_workflow reruns [--configfile F] [KEY ...]``: what an edit reruns (:mod:`.reruns`).

With keys, one line each in words: the rules whose jobs' params hold the key, with their job counts, then
what depends on them; for a key that decides which jobs exist (a sweep, ``simulation.trials``), what a dry run of
the study with the key edited plans, by rule. Without keys, every config leaf (``leaf: rules``) and every library
module (``module: rules whose code digest holds it``).
"""

from __future__ import annotations

import argparse
import sys

from .digest import SRC, module_of
from .reruns import describe, leaf_paths, load_study


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m dipbalance_workflow", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reruns", help="what an edit of a config key (or of each key and module) reruns")
    r.add_argument("keys", nargs="*", help="dotted config keys, e.g. analysis.window (none: every key and module)")
    r.add_argument("--configfile", default="config/config.yaml", help="the study (default: config/config.yaml)")
    r.add_argument("--workflow", default=".", help="the workflow's directory, with its Snakefile (default: here)")
    r.add_argument("--json", action="store_true", help="print the study's rules, jobs and modules as JSON")
    a = p.parse_args(argv)
    try:
        study = load_study(a.workflow, a.configfile)
    except (OSError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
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


if __name__ == "__main__":
    sys.exit(main())
