"""Rule delay_effect: the delay study's closed-form cells with the metrics of the simulated ones."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.delay import run_delay_effect

p, i, o = snakemake.params, snakemake.input, snakemake.output
with job_log(snakemake):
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
