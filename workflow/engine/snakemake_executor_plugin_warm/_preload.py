"""What the forkserver of the warm workers imports before it forks the first one (:mod:`._pool`).

First the environment of every job: one BLAS/OpenMP thread, set before numpy loads its BLAS (Snakemake gives a
``script:`` job as many as its ``threads``; with one for every job the numbers do not depend on ``--cores``, and a
job with more threads spends them on processes of its own). Then every module named in
``SNAKEMAKE_WARM_PRELOAD`` (comma-separated), each on its own: the standard library's forkserver dies on any error
of its preload but an ``ImportError``, which would fail every job with an unrelated error. A module that cannot be
imported is named once on stderr and left out; a script that imports it then fails in its own job.
"""

import importlib
import os
import sys

from ._env import ENV

os.environ.update(ENV)

for _name in filter(None, os.environ.get("SNAKEMAKE_WARM_PRELOAD", "").split(",")):
    try:
        importlib.import_module(_name)
    # SystemExit too (a module that exits at import): uncaught, it would end the forkserver and so fail every job
    except (Exception, SystemExit) as _e:  # noqa: BLE001 - reported, and raised again by the job that needs it
        print(
            f"warm executor: could not preload {_name} ({type(_e).__name__}: {_e}); a job that imports it fails"
            " with the full error",
            file=sys.stderr,
        )
