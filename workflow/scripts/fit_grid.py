"""Rule fit_grid: band-weighted closed-form fit of (beta, sigma_r) to the human curve for one body model."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.fit import run_fit_grid

p = snakemake.params
with job_log(snakemake):
    run_fit_grid(
        p.body_spec,
        snakemake.wildcards.body,
        p.fit,
        p.analysis,
        p.comparison,
        p.simulation["fs"],
        snakemake.input.human,
        snakemake.output.grid,
        snakemake.output.optimum,
        Q=p.controller["Q"],
        paper_best_fit=p.figures["best_fit"],
    )
