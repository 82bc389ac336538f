"""Rule tables: study-wide band statistics and the comparison with the human curve."""
import sys

sys.stderr = open(snakemake.log[0], "w")  # noqa: SIM115 - the rule's log
from dipbalance.stages import build_tables

build_tables(snakemake.input.summaries, snakemake.input.human, snakemake.params.analysis,
             snakemake.params.comparison, snakemake.output.summary_csv, snakemake.output.summary_parquet,
             snakemake.output.comparison)
