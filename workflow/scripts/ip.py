"""Rule ip: band-wise intersection point of every trial of one set (eqs. 9-10)."""
from dipbalance.io import rule_log
from dipbalance.stages import analyse_set

with rule_log(snakemake.log[0]):
    analyse_set(snakemake.input.trials, snakemake.input.gains, snakemake.params.analysis,
                snakemake.output.bands, snakemake.output.summary, workers=snakemake.threads)
