"""Rule fig_delay: IP curves of the delay study (closed form and simulated) and the refit against the delay."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.delay import render_delay_figure

with job_log(snakemake):
    render_delay_figure(snakemake.input.table, snakemake.input.curves, list(snakemake.output), snakemake.params.figures)
