"""Rules ip and ip_replicate: the band-wise IP of every trial of a set and the set's band statistics (eqs. 9-10)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.analysis import analyse_set

i, p, o = snakemake.input, snakemake.params, snakemake.output
with job_log(snakemake):
    analyse_set(i.trials, i.gains, p.simulation["base_seed"], p.analysis, o.bands, o.summary, snakemake.threads)
