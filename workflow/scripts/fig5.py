"""Rule fig5: parameter sweeps and differences from the human curve (Fig. 5)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.figures import render_fig5

with job_log(snakemake):
    render_fig5(
        snakemake.input.summary,
        snakemake.input.comparison,
        snakemake.input.curves,
        snakemake.params.figures,
        snakemake.params.comparison,
        list(snakemake.output),
    )
