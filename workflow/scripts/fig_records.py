"""Rule fig_records: each recording group's leg-records and its mean +/- SD curve, a panel per group."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.poststroke import records_figure

i = snakemake.input
with job_log(snakemake):
    records_figure(i.ip, i.curve, snakemake.params.figures, list(snakemake.output))
