"""Rule ip: band-wise intersection point of every trial of one set (eqs. 9-10)."""
import sys

sys.stderr = open(snakemake.log[0], "w")  # noqa: SIM115 - the rule's log
from dipbalance.stages import analyse_set

analyse_set(snakemake.input.trials, snakemake.input.gains, snakemake.params.analysis,
            snakemake.output.bands, snakemake.output.summary)
