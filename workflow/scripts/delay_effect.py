"""Rule delay_effect: the delay study's closed-form cells with the metrics of the simulated ones."""

from dipbalance.fit.delay import SimulatedCheck
from dipbalance.io import rule_log
from dipbalance.pipeline.delay import run_delay_effect

p, i, o = snakemake.params, snakemake.input, snakemake.output
with rule_log(snakemake.log[0]):
    run_delay_effect(
        {"cells": i.cells, "curves": i.curves, "human": i.human},
        dict(zip(p.ids, list(i.summaries))),
        SimulatedCheck.from_config(p.analysis, p.comparison, p.fit),
        {"csv": o.csv, "parquet": o.parquet, "curves": o.curves},
    )
