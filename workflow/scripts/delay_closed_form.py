"""Rule delay_closed_form: closed form, stability, delay margin and refit of every delay-study cell."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.delay import run_delay_closed_form

p, o = snakemake.params, snakemake.output
with job_log(snakemake):
    run_delay_closed_form(
        p.delay_study,
        p.bodies,
        p.simulation,
        p.analysis,
        p.comparison,
        p.fit,
        p.controller["Q"],
        p.closed_form["f_grid"],
        snakemake.input.human,
        o.cells,
        o.curves,
        o.margins,
    )
