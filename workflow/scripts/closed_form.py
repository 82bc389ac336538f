"""Rule closed_form: Appendix 4 curves of every set and the sigma_r = 0 / inf bounds."""

from dipbalance.io import rule_log
from dipbalance.pipeline.closed_form import closed_form_curves

with rule_log(snakemake.log[0]):
    closed_form_curves(
        snakemake.input.gains,
        snakemake.params.fs,
        snakemake.params.analysis,
        snakemake.params.f_grid,
        snakemake.output[0],
        sigma2=snakemake.params.sigma2,
    )
