"""Rule sensitivity: crossing frequency and asymptote under +/- rel changes of the body parameters."""

from dipbalance_workflow.script import job_log

from dipbalance.core.model import body_from_config
from dipbalance.fit.model import ModelSettings
from dipbalance.fit.sensitivity import SensitivitySettings
from dipbalance.pipeline.fit import run_sensitivity

p = snakemake.params
with job_log(snakemake):
    run_sensitivity(
        body_from_config(snakemake.wildcards.body, p.body_spec),
        ModelSettings.from_config(p.simulation, p.analysis, p.controller),
        SensitivitySettings.from_config(p.fit, p.figures["best_fit"]),
        p.comparison,
        snakemake.input.human,
        snakemake.output[0],
    )
