"""Imported first by the rule-script forkserver (:data:`dipbalance.pipeline.runner.PRELOAD`),
before numpy loads its BLAS: one BLAS/OpenMP thread per rule script, as Snakemake gives a
``script:`` job of one thread (``OPENBLAS_NUM_THREADS=1`` and the like). Two jobs on two cores
with a BLAS pool of two threads each took 11-12 s for the sensitivity jobs instead of 6-8 s."""

import os

from .runner import SCRIPT_ENV

os.environ.update(SCRIPT_ENV)
