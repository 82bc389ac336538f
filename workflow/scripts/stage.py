"""The script of every rule: the stage function its ``stage`` param names, run on the job
(:func:`dipbalance_workflow.script.run_stage`)."""

from dipbalance_workflow.script import run_stage

run_stage(snakemake)
