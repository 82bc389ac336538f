"""Rule spectral: the co-spectral IP of every trial of a set, and of its trial-averaged cross-spectra."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.spectral import analyse_set_spectral

o = snakemake.output
with job_log(snakemake):
    analyse_set_spectral(snakemake.input.trials, snakemake.input.gains, snakemake.params.analysis, o.trials, o.summary)
