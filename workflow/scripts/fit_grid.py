"""Rule fit_grid: band-weighted closed-form fit of (beta, sigma_r) to the human curve for one body model."""

from dipbalance_workflow.script import job_log

from dipbalance.core.model import body_from_config
from dipbalance.fit.grid import GridFitSettings
from dipbalance.fit.model import ModelSettings
from dipbalance.pipeline.fit import run_fit_grid

p = snakemake.params
with job_log(snakemake):
    run_fit_grid(
        body_from_config(snakemake.wildcards.body, p.body_spec),
        ModelSettings.from_config(p.simulation, p.analysis, p.controller),
        GridFitSettings.from_config(p.fit),
        p.comparison,
        p.figures["best_fit"],
        snakemake.input.human,
        snakemake.output.grid,
        snakemake.output.optimum,
    )
