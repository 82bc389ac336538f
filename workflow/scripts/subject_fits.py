"""Rule subject_fits: the group fit for each subject's mean curve, the two-sample tests and the figure."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.groups import run_subject_fits

p, o = snakemake.params, snakemake.output
with job_log(snakemake):
    run_subject_fits(
        p.names,
        p.groups,
        p.body_specs,
        list(snakemake.input.subjects),
        list(snakemake.input.optimum),
        p.fit,
        p.analysis,
        p.simulation["fs"],
        p.figures,
        o.fits,
        o.tests,
        list(o.figures),
        Q=p.controller["Q"],
    )
