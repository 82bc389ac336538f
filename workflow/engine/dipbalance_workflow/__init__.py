"""The rules' helpers of the dipbalance workflow (the library, ``dipbalance``, knows nothing of them).

- :mod:`dipbalance_workflow.keys` -- the config keys a rule names in its params (``keys(...)`` of ``common.smk``)
- :mod:`dipbalance_workflow.digest` -- a rule's ``code`` param: the digest of its script and the library it imports
- :mod:`dipbalance_workflow.script` -- what every rule script runs under: its log and its errors (``job_log``),
  and a failed job's one line read back from its log (``logged_error``)
- :mod:`dipbalance_workflow.workarounds` -- the switchable workarounds of Snakemake, tied to its release
- :mod:`dipbalance_workflow.reruns` -- what an edit of a key or module reruns, read from the workflow
  (``python -m dipbalance_workflow reruns``)
- :mod:`dipbalance_workflow.outputs` -- what the study makes, read from its rules: the closing summary of
  ``make reproduce`` (``python -m dipbalance_workflow outputs``)
"""
