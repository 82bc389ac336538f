"""Rule recording_ip: one recording group's per-leg IP ratio per band (results/recordings/{group}/ip_trials.parquet)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.recordings import run_recording_ip

p = snakemake.params
with job_log(snakemake):
    run_recording_ip(snakemake.wildcards.group, p.group, p.recordings["estimator"], snakemake.output[0])
