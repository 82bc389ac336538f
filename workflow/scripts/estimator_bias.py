"""Rule estimator_bias: filter (Hamming, Hann) and co-spectral IP of the best-fit sets against their closed forms."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.groups import run_estimator_bias

o = snakemake.output
with job_log(snakemake):
    run_estimator_bias(
        list(snakemake.input.trials),
        list(snakemake.input.gains),
        snakemake.params.simulation["base_seed"],
        snakemake.params.analysis,
        snakemake.params.figures,
        o.table,
        list(o.figures),
        workers=snakemake.threads,
    )
