"""Rule recording_fit: the three-parameter (beta, sigma_r, omega) fit of one recording group's curve and of
each subject's, and the fitted closed form."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.recordings import FitSettings, run_recording_fit

p, o = snakemake.params, snakemake.output
with job_log(snakemake):
    rec = p.recordings
    settings = FitSettings.from_config(rec["fit"], rec["estimator"]["com_height_factor"], p.body["body"], p.body_spec)
    run_recording_fit(snakemake.input.ip, settings, o.fit, o.subjects, o.curve)
