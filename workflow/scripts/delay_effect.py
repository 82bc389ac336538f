"""Rule delay_effect: the delay study's closed-form cells with the metrics of the simulated ones."""

from dipbalance_workflow.script import job_log

from dipbalance.fit.delay import SimulatedCheck
from dipbalance.pipeline.delay import run_delay_effect

p, i, o = snakemake.params, snakemake.input, snakemake.output
with job_log(snakemake):
    run_delay_effect(
        {"cells": i.cells, "curves": i.curves, "human": i.human},
        list(i.summaries),
        SimulatedCheck.from_config(p.analysis, p.comparison, p.fit),
        {"csv": o.csv, "parquet": o.parquet, "curves": o.curves},
    )
