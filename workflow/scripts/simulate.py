"""Rules simulate and simulate_replicate: one seeded trial of a set (a replicate: under the base seed of its path)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.trials import simulate_to_file

w = snakemake.wildcards
with job_log(snakemake):
    sim = dict(snakemake.params.simulation)
    if "seed" in w.keys():
        sim["base_seed"] = int(w.seed)
    simulate_to_file(snakemake.input.gains, int(w.trial), sim, snakemake.output.trial)
