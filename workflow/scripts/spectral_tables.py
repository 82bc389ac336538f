"""Rule spectral_tables: the co-spectral summaries of every set in one table."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.spectral import build_spectral_table

with job_log(snakemake):
    build_spectral_table(snakemake.input.summaries, snakemake.output.csv, snakemake.output.parquet)
