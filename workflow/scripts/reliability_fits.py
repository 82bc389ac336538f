"""Rule reliability_fits: the three-parameter (beta, sigma_r, omega) fit of each leg-record's own curve at the
longest trial length, of one leg."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.reliability import run_reliability_fits

p, rec = snakemake.params, snakemake.params.recordings
with job_log(snakemake):
    factor = rec["estimator"]["com_height_factor"]
    body = (p.body["body"], p.body_spec, factor)
    run_reliability_fits(snakemake.input.curves, snakemake.wildcards.leg, body, rec, snakemake.output[0])
