"""Rule appendix1: single inverted pendulum IP for several controllers (Appendix 1)."""
import sys

sys.stderr = open(snakemake.log[0], "w")  # noqa: SIM115 - the rule's log
from dipbalance.stages import appendix1_table

sim = snakemake.params.sim
appendix1_table(snakemake.params.body, snakemake.params.body_name, snakemake.params.alphas,
                snakemake.params.trials, sim["fs"], sim["duration"], snakemake.params.sigma, sim["base_seed"],
                sim["angle_bound"], snakemake.params.analysis, snakemake.params.f_grid, snakemake.output[0])
