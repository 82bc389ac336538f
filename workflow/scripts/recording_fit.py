"""Rule recording_fit: the three-parameter (beta, sigma_r, omega) fit of one recording group's curve and of
each subject's, and the fitted closed form."""

from dipbalance_workflow.script import job_log

from dipbalance.fit.recordings import FitSettings, GroupBody
from dipbalance.pipeline.recordings import run_recording_fit

p, o = snakemake.params, snakemake.output
with job_log(snakemake):
    rec = p.recordings
    body = GroupBody.from_config(p.body["body"], p.body_spec, rec["estimator"]["com_height_factor"])
    run_recording_fit(snakemake.input.ip, body, FitSettings.from_config(rec["fit"]), o.fit, o.subjects, o.curve)
