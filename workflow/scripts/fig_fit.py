"""Rule fig_fit: RMSE heat map over (beta, sigma_r) with the fitted optima, one column per body model."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.figures import render_heat_map

with job_log(snakemake):
    render_heat_map(
        list(snakemake.input.grid),
        list(snakemake.input.optimum),
        list(snakemake.output),
        comparison=snakemake.params.comparison,
    )
