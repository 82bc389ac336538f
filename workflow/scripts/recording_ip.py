"""Rule recording_ip: one recording group's per-leg IP ratio per band (results/recordings/{group}/ip_trials.parquet)."""

from dipbalance.io import rule_log
from dipbalance.pipeline.recordings import run_recording_ip

p = snakemake.params
with rule_log(snakemake.log[0]):
    run_recording_ip(snakemake.wildcards.group, p.group, p.recordings["estimator"], snakemake.output[0])
