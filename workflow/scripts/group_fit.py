"""Rule group_fit: closed-form fit of (beta, sigma_r) to one human group's curve."""

from dipbalance_workflow.script import job_log

from dipbalance.fit.groups import GroupFitSettings, HumanGroup
from dipbalance.fit.model import ModelSettings
from dipbalance.pipeline.groups import run_group_fit

p = snakemake.params
with job_log(snakemake):
    run_group_fit(
        HumanGroup.from_config(snakemake.wildcards.group, p.group, p.body_spec),
        ModelSettings.from_config(p.simulation, p.analysis, p.controller),
        GroupFitSettings.from_config(p.fit),
        snakemake.input.human,
        snakemake.output.grid,
        snakemake.output.optimum,
    )
