"""Rule fig6: closed-form IP bounds sigma_r = 0 and sigma_r = inf (Fig. 6, Appendix 4)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.figures import render_fig6

with job_log(snakemake):
    render_fig6(
        snakemake.input.curves, snakemake.params.figures, list(snakemake.output), summary=snakemake.input.summary
    )
