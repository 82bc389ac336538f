"""Rule recording_sim: the recording estimator on the simulated trials of a recording group's fitted set
(results/recordings/{group}/simulated.parquet)."""

from dipbalance.core.recordings import RecordingSettings
from dipbalance.io import rule_log
from dipbalance.pipeline.recordings import FitSettings, simulated_recording_ip

p = snakemake.params
with rule_log(snakemake.log[0]):
    est = RecordingSettings.from_config(p.recordings["estimator"])
    settings = FitSettings.from_body(p.body, p.body_spec, est.com_height_factor)
    simulated_recording_ip(snakemake.wildcards.group, list(snakemake.input.trials), est, settings, snakemake.output[0])
