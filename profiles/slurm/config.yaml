# SLURM execution (snakemake-executor-plugin-slurm, pinned in environment.lock); see docs/slurm.md,
# which also says why the default study is best run in three steps:
#   S="snakemake --workflow-profile profiles/slurm --default-resources slurm_partition=<p> slurm_account=<a>"
#   $S results/tables/human_comparison.csv && $S --until fit_grid && $S
# This replaces profiles/default, so its settings are repeated here. Site-specific values (partition,
# account, status command) are not set here: give them on the command line.
executor: slurm
jobs: 50                    # SLURM jobs queued or running at once
logger: [progress]          # as in profiles/default: the progress in one line, errors in one line
rerun-incomplete: true      # after an interruption, redo what was running instead of stopping
printshellcmds: false
scheduler: greedy           # as in profiles/default: the ILP scheduler is slow with thousands of jobs
latency-wait: 60            # s to wait for outputs to appear on a shared file system
# The most cores one submission asks for. It matters for group jobs (below): the executor runs a
# group's jobs one after the other inside its allocation, so a group of 10 trials asks for 1 core,
# the summed runtime of its trials and the memory of one; without this cap it would ask for 10 cores
# and use 1.
cores: 1

# What a job asks for unless its rule says otherwise (the trial path's rules: resources in workflow/rules); a
# --default-resources given on the command line replaces this list, so give these values with your partition
# and account there too if you set it (docs/slurm.md).
default-resources:
  mem_mb: 2000
  runtime: 30               # minutes

# Pack the trial jobs: all simulate jobs form group "trials", and one submission takes 10 of its
# connected components (each trial is its own component), so 40 trials of a set need 4 submissions,
# not 40. Chunks are cut across sets, so a submission may hold trials of two sets. Snakemake 9.27
# packed more than 10 once the DAG held a checkpoint's dependants, and a checkpoint that finished
# while group jobs were pending made it submit trials twice and stop: hence the steps of docs/slurm.md
# (the fits are no longer checkpoints; docs/slurm.md, "Why three steps").
groups:
  simulate: trials
group-components:
  trials: 10
