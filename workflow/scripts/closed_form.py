"""Rule closed_form: Appendix 4 curves of every set and the sigma_r = 0 / inf bounds."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.closed_form import closed_form_curves

p = snakemake.params
with job_log(snakemake):
    closed_form_curves(
        snakemake.input.gains,
        p.simulation["fs"],
        p.analysis,
        p.closed_form["f_grid"],
        snakemake.output[0],
        sigma2=p.simulation["sigma2"],
    )
