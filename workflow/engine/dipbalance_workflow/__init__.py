"""The rules' helpers of the dipbalance workflow (the library, ``dipbalance``, knows nothing of them).

- :mod:`dipbalance_workflow.keys` -- the config keys a rule names in its params (``keys(...)`` of ``common.smk``)
- :mod:`dipbalance_workflow.digest` -- the code digest of a rule's ``stage`` param: of the stage script and the
  library its stage can import
- :mod:`dipbalance_workflow.script` -- what the script of every rule runs: the rule's stage function on the job
  (``run_stage``) under its log and its errors (``job_log``), and a failed job's one line read back from its log
  (``logged_error``)
- :mod:`dipbalance_workflow.workarounds` -- the switchable workarounds of Snakemake, tied to its release
- :mod:`dipbalance_workflow.reruns` -- what an edit of a key or module reruns, read from the workflow
  (``python -m dipbalance_workflow reruns``)
- :mod:`dipbalance_workflow.outputs` -- what the study makes, read from its rules: the closing summary of
  ``make reproduce`` (``python -m dipbalance_workflow outputs``)
"""
