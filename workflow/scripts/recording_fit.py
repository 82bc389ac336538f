"""Rule recording_fit: the three-parameter (beta, sigma_r, omega) fit of one recording group's curve and of
each subject's, and the fitted closed form."""

from dipbalance.fit.recordings import FitSettings, GroupBody
from dipbalance.io import rule_log
from dipbalance.pipeline.recordings import run_recording_fit

p, o = snakemake.params, snakemake.output
with rule_log(snakemake.log[0]):
    rec = p.recordings
    body = GroupBody.from_config(p.body, p.body_spec, rec["estimator"]["com_height_factor"])
    run_recording_fit(snakemake.input.ip, body, FitSettings.from_config(rec["fit"]), o.fit, o.subjects, o.curve)
