"""Rule delay_report: the markdown section on feedback delay and sensory noise (results/report/delay.md)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.delay import write_delay_report

with job_log(snakemake):
    write_delay_report(snakemake.input.table, snakemake.input.margins, snakemake.output[0])
