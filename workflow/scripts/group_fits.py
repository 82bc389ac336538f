"""Rule group_fits: every group's optimum against its simulation; table and Fig. 4-style figure."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.groups import run_group_fits

p, i = snakemake.params, snakemake.input
with job_log(snakemake):
    run_group_fits(
        p.names,
        list(i.optimum),
        list(i.confirm),
        list(i.human),
        p.analysis,
        p.figures,
        snakemake.output.table,
        list(snakemake.output.figures),
    )
