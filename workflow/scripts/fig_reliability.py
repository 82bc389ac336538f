"""Rule fig_reliability: ICC(A,1) per band for each trial length and leg, and the whole-curve ICC(A,1) against the
trial length beside that of the mean CoP velocity."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.reliability import reliability_figure

i, p = snakemake.input, snakemake.params
with job_log(snakemake):
    targets = p.recordings["reliability"]["targets"]
    reliability_figure(i.bands, i.curve, i.measures, p.figures, targets, list(snakemake.output))
