"""Rule figA1: single inverted pendulum IP/CoM (Appendix 1)."""
from dipbalance.figures import render_figA1

render_figA1(snakemake.input.table, snakemake.params.figures, list(snakemake.output))
