"""The paper's claims, checked against the study: data in, results out; no files.

- :mod:`~dipbalance.claims.paper` -- the paper's numbers (``paper.json``, package data)
- :mod:`~dipbalance.claims.evidence` -- per-trial IP/CoM of every set (:class:`Study`) and its
  replicates: bootstrap over trials, closed form (infinite trials), true replicate runs
- :mod:`~dipbalance.claims.claims` -- one function per claim, registered in :data:`CLAIMS`
- :mod:`~dipbalance.claims.outcome` -- the three-outcome rule (equivalence, Holm, categories)
- :mod:`~dipbalance.claims.verdict` -- rows of claims.csv: outcome, previous verdict, agreement, replicate check

Imports only :mod:`dipbalance.core` and third-party libraries. The report's text is
:mod:`dipbalance.report.reproduction`.
"""

from .claims import CLAIMS, Claim, Context, Measure
from .evidence import Bounds, SinglePendulum, Study, TrialSet
from .paper import load_paper
from .verdict import (
    CSV_COLUMNS,
    REPLICATE_COLUMNS,
    ReplicateRow,
    Row,
    Settings,
    compare_replicates,
    evaluate,
    judge,
    with_seed_agreement,
)

__all__ = [
    "CLAIMS",
    "Claim",
    "Context",
    "Measure",
    "Bounds",
    "SinglePendulum",
    "Study",
    "TrialSet",
    "load_paper",
    "CSV_COLUMNS",
    "REPLICATE_COLUMNS",
    "ReplicateRow",
    "Row",
    "Settings",
    "compare_replicates",
    "evaluate",
    "judge",
    "with_seed_agreement",
]
