"""Rule gains: LQR design of one parameter set (eqs. 4-7)."""
from dipbalance.io import rule_log
from dipbalance.stages import gains_for_set

with rule_log(snakemake.log[0]):
    gains_for_set(snakemake.params.pset, snakemake.params.body, snakemake.params.Q, snakemake.output[0])
