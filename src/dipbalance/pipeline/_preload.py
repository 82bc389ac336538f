"""What the rule-script forkserver imports before it forks any job (:mod:`.runner`).

First the environment of every rule script, before numpy loads its BLAS: one BLAS/OpenMP thread
(:data:`.runner.SCRIPT_ENV`). Two sensitivity jobs on two cores with a BLAS pool of two threads
each took 11-12 s instead of 6-8 s, and the closed form's last digits depended on the pool's size.

Then every module of :data:`.runner.PRELOAD`, each on its own: the standard library's forkserver
dies on any error of its preload but an ``ImportError``, which would fail every rule script with an
unrelated error. Here a module that cannot be imported is named once on stderr and left out; a
script that imports it then fails in its own job, with the full traceback in its log.
"""

import importlib
import os
import sys

from .runner import PRELOAD, SCRIPT_ENV

os.environ.update(SCRIPT_ENV)

for _name in PRELOAD:
    try:
        importlib.import_module(_name)
    except Exception as _e:  # noqa: BLE001 - reported, and raised again by the script that needs it
        print(
            f"dipbalance: the rule-script server could not preload {_name} ({type(_e).__name__}: {_e});"
            " a rule script that imports it fails with the full error",
            file=sys.stderr,
        )
