"""Rule fig4: human vs. best-fit simulated IP/CoM (Fig. 4)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.figures import render_fig4

with job_log(snakemake):
    render_fig4(
        snakemake.input.summary,
        snakemake.input.comparison,
        snakemake.input.curves,
        snakemake.input.human,
        snakemake.params.figures,
        snakemake.params.comparison,
        list(snakemake.output),
    )
