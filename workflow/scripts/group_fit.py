"""Rule group_fit: closed-form fit of (beta, sigma_r) to one human group's curve."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.groups import run_group_fit

p = snakemake.params
with job_log(snakemake):
    run_group_fit(
        snakemake.wildcards.group,
        p.group,
        p.body_spec,
        p.fit,
        p.analysis,
        p.simulation["fs"],
        snakemake.input.human,
        snakemake.output.grid,
        snakemake.output.optimum,
        Q=p.controller["Q"],
    )
