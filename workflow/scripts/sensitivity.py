"""Rule sensitivity: crossing frequency and asymptote under +/- rel changes of the body parameters."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.fit import run_sensitivity

p = snakemake.params
with job_log(snakemake):
    run_sensitivity(
        p.body_spec,
        snakemake.wildcards.body,
        p.fit,
        p.analysis,
        p.comparison,
        p.simulation["fs"],
        snakemake.input.human,
        snakemake.output[0],
        Q=p.controller["Q"],
        paper_best_fit=p.figures["best_fit"],
    )
