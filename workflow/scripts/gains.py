"""Rule gains: LQR design of one parameter set (eqs. 4-7)."""
import sys

sys.stderr = open(snakemake.log[0], "w")  # noqa: SIM115 - the rule's log
from dipbalance.stages import gains_for_set

gains_for_set(snakemake.params.pset, snakemake.params.body, snakemake.params.Q, snakemake.output[0])
