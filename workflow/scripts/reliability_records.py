"""Rule reliability_records: the reliability group's records cut to each trial length, each leg-record's IP ratio
per band with each estimator studied, and the mean CoP velocity of each leg."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.reliability import run_reliability_records

p, o = snakemake.params, snakemake.output
with job_log(snakemake):
    rec = p.recordings
    estimators = {rec["estimator"]["estimator"]: rec["estimator"]}  # {name: settings} of each estimator studied
    group = rec["reliability"]["group"]
    run_reliability_records(group, p.group, estimators, rec, o.curves, o.sway)
