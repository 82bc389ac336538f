"""Rule recording_sim: the recording estimator on the simulated trials of a recording group's fitted set
(results/recordings/{group}/simulated.parquet)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.recordings import run_recording_sim

p = snakemake.params
with job_log(snakemake):
    trials = list(snakemake.input.trials)
    run_recording_sim(
        snakemake.wildcards.group,
        trials,
        snakemake.input.gains,
        p.simulation["base_seed"],
        p.recordings["estimator"],
        p.body["body"],
        p.body_spec,
        snakemake.output[0],
    )
