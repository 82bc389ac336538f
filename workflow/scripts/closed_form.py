"""Rule closed_form: Appendix 4 curves of every set and the sigma_r = 0 / inf bounds."""
import sys

sys.stderr = open(snakemake.log[0], "w")  # noqa: SIM115 - the rule's log
from dipbalance.stages import closed_form_curves

closed_form_curves(snakemake.input.gains, snakemake.params.fs, snakemake.params.analysis,
                   snakemake.params.f_grid, snakemake.output[0])
