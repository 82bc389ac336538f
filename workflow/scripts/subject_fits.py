"""Rule subject_fits: the group fit for each subject's mean curve, the two-sample tests and the figure."""

from dipbalance_workflow.script import job_log

from dipbalance.fit.groups import GroupFitSettings, HumanGroup
from dipbalance.fit.model import ModelSettings
from dipbalance.pipeline.groups import run_subject_fits

p, o = snakemake.params, snakemake.output
with job_log(snakemake):
    run_subject_fits(
        [HumanGroup.from_config(n, p.groups[n], p.body_specs[p.groups[n]["body_model"]]) for n in p.names],
        ModelSettings.from_config(p.simulation, p.analysis, p.controller),
        GroupFitSettings.from_config(p.fit),
        list(snakemake.input.subjects),
        list(snakemake.input.optimum),
        p.figures,
        {"fits": o.fits, "tests": o.tests, "figures": list(o.figures)},
    )
