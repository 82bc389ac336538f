"""Rule poststroke_tables: the recording groups' tables and the comparisons of their per-subject fits."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.poststroke import poststroke_tables

p, i, o = snakemake.params, snakemake.input, snakemake.output
with job_log(snakemake):
    out = {k: o.get(k) for k in ("ip", "fits", "subjects", "comparisons", "skipped", "curve")}
    poststroke_tables(
        p.names,
        list(i.ip),
        list(i.fits),
        list(i.subjects),
        p.recordings["comparison"],
        out,
        list(i.simulated),
        list(i.skipped),
    )
