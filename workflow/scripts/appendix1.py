"""Rule appendix1: single inverted pendulum IP for several controllers (Appendix 1)."""

from dipbalance_workflow.script import job_log

from dipbalance.core.single import SingleProtocol
from dipbalance.pipeline.appendix1 import appendix1_table

p = snakemake.params
with job_log(snakemake):
    protocol = SingleProtocol.from_config(p.simulation, p.appendix1)
    appendix1_table(p.body, p.appendix1, protocol, p.analysis, p.closed_form["f_grid"], snakemake.output[0])
