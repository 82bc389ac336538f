"""Rule spectral: the co-spectral IP of every trial of a set, and of its trial-averaged cross-spectra."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.spectral import analyse_set_spectral

i, p, o = snakemake.input, snakemake.params, snakemake.output
with job_log(snakemake):
    analyse_set_spectral(i.trials, i.gains, p.simulation["base_seed"], p.analysis, o.trials, o.summary)
