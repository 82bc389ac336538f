"""Rule delay_effect: the delay study's closed-form cells with the metrics of the simulated ones."""

from dipbalance.io import rule_log
from dipbalance.pipeline.delay import run_delay_effect

p, i, o = snakemake.params, snakemake.input, snakemake.output
with rule_log(snakemake.log[0]):
    run_delay_effect(
        i.cells,
        i.curves,
        p.analysis,
        p.comparison,
        p.fit["rmse_f_min"],
        i.human,
        dict(zip(p.ids, list(i.summaries))),
        o.csv,
        o.parquet,
        o.curves,
    )
