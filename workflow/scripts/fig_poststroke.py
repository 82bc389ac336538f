"""Rule fig_poststroke: the groups' mean +/- SD curves with their fitted closed forms and simulated confirmations;
the per-subject parameters."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.poststroke import poststroke_figure

i = snakemake.input
with job_log(snakemake):
    poststroke_figure(
        i.ip, i.fits, i.subjects, list(i.curves), snakemake.params.figures, list(snakemake.output), list(i.simulated)
    )
