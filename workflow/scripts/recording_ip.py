"""Rule recording_ip: one recording group's per-leg IP ratio per band (results/recordings/{group}/ip_trials.parquet)
and the records it left out (skipped.csv)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.recordings import run_recording_ip

p = snakemake.params
with job_log(snakemake):
    o = snakemake.output
    run_recording_ip(snakemake.wildcards.group, p.group, p.recordings, o.ip, o.skipped)
