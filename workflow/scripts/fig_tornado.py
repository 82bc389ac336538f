"""Rule fig_tornado: sensitivity of crossing frequency and asymptote to the body parameters."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.figures import render_tornado

with job_log(snakemake):
    render_tornado(list(snakemake.input.sensitivity), list(snakemake.output))
