"""Rule gains: LQR design of one parameter set (eqs. 4-7)."""
from dipbalance.stages import gains_for_set

gains_for_set(snakemake.params.pset, snakemake.params.body, snakemake.params.Q, snakemake.output[0])
