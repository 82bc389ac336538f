"""Rule figA1: single inverted pendulum IP/CoM (Appendix 1)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.figures import render_figA1

with job_log(snakemake):
    render_figA1(snakemake.input.table, snakemake.params.figures, list(snakemake.output))
