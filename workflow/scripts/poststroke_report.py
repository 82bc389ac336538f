"""Rule poststroke_report: the report section on the recording groups (results/report/poststroke.md)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.poststroke import write_poststroke_report

p, i = snakemake.params, snakemake.input
with job_log(snakemake):
    sources = {g: v["source"] for g, v in p.sources.items()}
    write_poststroke_report(
        i.fits, i.subjects, i.comparisons, i.skipped, sources, p.recordings, snakemake.output[0], p.masses
    )
