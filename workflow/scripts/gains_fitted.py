"""Rule gains_fitted: the LQR gain of a fitted set, whose parameters are its fit's optimum."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.gains import fitted_gains

p = snakemake.params
with job_log(snakemake):
    fitted = {**p.fitted, "source": snakemake.input.source}
    fitted_gains(
        snakemake.wildcards.pset, fitted, p.body, p.controller["Q"], snakemake.output.gains, fs=p.simulation["fs"]
    )
