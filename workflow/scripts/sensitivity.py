"""Rule sensitivity: crossing frequency and asymptote under +/- rel changes of the Table 1 parameters."""
import sys

sys.stderr = open(snakemake.log[0], "w")  # noqa: SIM115 - the rule's log
from dipbalance.fit import run_sensitivity

p = snakemake.params
run_sensitivity(p.body_spec, p.body_name, p.fit, p.analysis, p.comparison, p.fs, snakemake.input.human,
                snakemake.output[0], Q=getattr(p, "Q", None))
