"""Rule delay_closed_form: closed form, stability, delay margin and refit of every delay-study cell."""

from dipbalance_workflow.script import job_log

from dipbalance.fit.delay import DelaySettings
from dipbalance.fit.model import ModelSettings
from dipbalance.pipeline.delay import run_delay_closed_form

p, o = snakemake.params, snakemake.output
with job_log(snakemake):
    run_delay_closed_form(
        DelaySettings.from_config(p.delay_study, p.bodies, p.fit, p.simulation, p.closed_form),
        ModelSettings.from_config(p.simulation, p.analysis, p.controller),
        p.comparison,
        snakemake.input.human,
        {"cells": o.cells, "curves": o.curves, "margins": o.margins},
    )
