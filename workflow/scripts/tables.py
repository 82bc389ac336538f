"""Rule tables: study-wide band statistics and the comparison with the human curve."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.analysis import build_tables

with job_log(snakemake):
    build_tables(
        snakemake.input.summaries,
        snakemake.input.human,
        snakemake.params.analysis,
        snakemake.params.comparison,
        snakemake.output.summary_csv,
        snakemake.output.summary_parquet,
        snakemake.output.comparison,
    )
