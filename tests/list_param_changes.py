"""``snakemake --list-changes params`` with Snakemake 9.27.1's listing fixed (used by tests/rerun_helpers.py).

In 9.27.1, ``persistence.params_changed(job)`` returns a ``ParamsChange`` that names every output file
it compared, also when no param differs (``NO_PARAMS_CHANGE | ParamsChange(..., files={f})`` is the
right-hand side, changed or not), and ``--list-changes params`` iterates it: every output of the
study is listed. Its truth value is right, and here iterating names the files only when it is true.
The jobs Snakemake itself reruns are unaffected (they test the truth value).
"""

import dataclasses
import sys

from snakemake.cli import main
from snakemake.persistence import ParamsChange

if {f.name for f in dataclasses.fields(ParamsChange)} != {"only_old", "only_new", "files"}:
    raise SystemExit("tests/list_param_changes.py: snakemake.persistence.ParamsChange has changed; revisit it")
ParamsChange.__iter__ = lambda self: iter(self.files if self else ())

if __name__ == "__main__":
    sys.argv = ["snakemake", *sys.argv[1:]]
    main()
