"""Rule reliability_tables: ICC(A,1) and ICC(C,1) per band and of the whole curve per estimator, leg and trial
length, SEM, MDC95 and trials needed; the same for the mean CoP velocity and the fitted parameters."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.reliability import run_reliability_tables

i, o = snakemake.input, snakemake.output
with job_log(snakemake):
    out = {"bands": o.bands, "curve": o.curve, "measures": o.measures}
    run_reliability_tables(i.curves, i.sway, list(i.fits), snakemake.params.recordings["reliability"], out)
