"""Rule reliability_records: the reliability group's records cut to each trial length, each leg-record's IP ratio
per band by each definition studied, and the mean CoP velocity of each leg."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.reliability import run_reliability_records

p, o = snakemake.params, snakemake.output
with job_log(snakemake):
    run_reliability_records(p.recordings["reliability"]["group"], p.group, p.recordings, o.curves, o.sway)
