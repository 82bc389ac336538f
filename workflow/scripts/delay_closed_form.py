"""Rule delay_closed_form: closed form, stability, delay margin and refit of every delay-study cell."""

from dipbalance.io import rule_log
from dipbalance.pipeline.delay import run_delay_closed_form

p, o = snakemake.params, snakemake.output
with rule_log(snakemake.log[0]):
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
