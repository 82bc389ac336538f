"""Rule gains: the LQR gain of one parameter set (eqs. 5-7)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.gains import gains_for_set

p = snakemake.params
with job_log(snakemake):
    gains_for_set(p.pset, p.body, p.controller["Q"], snakemake.output.gains, fs=p.simulation["fs"])
