# SLURM execution (snakemake-executor-plugin-slurm, pinned in environment.lock); see docs/slurm.md,
# which also says why the default study is best run in three steps:
#   S="snakemake --workflow-profile profiles/slurm --default-resources slurm_partition=<p> slurm_account=<a>"
#   $S results/tables/human_comparison.csv && $S --until fit_grid && $S
# This replaces profiles/default, so its settings are repeated here. Site-specific values (partition,
# account, status command) are not set here: give them on the command line.
executor: slurm
jobs: 50                    # SLURM jobs queued or running at once
rerun-incomplete: true      # after an interruption, redo what was running instead of stopping
printshellcmds: false
scheduler: greedy           # as in profiles/default: the ILP scheduler is slow with thousands of jobs
force-use-threads: true     # as in profiles/default: every `run:` job in the job step's own Snakemake process
# Locally the trial-path rules take no core of Snakemake's count (threads: 0: their work queues for the
# worker pool of --cores processes). A SLURM job step runs them in its own process, one core each, so a
# group of 10 trials runs them one after the other instead of all at once on its one core.
set-threads:
  gains: 1
  gains_fitted: 1
  simulate: 1
  simulate_replicate: 1
  ip: 1
  ip_replicate: 1
  spectral: 1
  spectral_tables: 1
latency-wait: 60            # s to wait for outputs to appear on a shared file system
# The most cores one submission asks for. It matters for group jobs (below): the executor runs a
# group's jobs one after the other inside its allocation, so a group of 10 trials asks for 1 core,
# the summed runtime of its trials and the memory of one; without this cap it would ask for 10 cores
# and use 1.
cores: 1

# Every rule has its own entry in set-resources (tests/test_stages.py checks it against the rules), so that
# a --default-resources given on the command line (which replaces the list below) only adds partition/account.
default-resources:
  mem_mb: 1000
  runtime: 30               # minutes

set-resources:
  gains: {mem_mb: 500, runtime: 5}
  gains_fitted: {mem_mb: 500, runtime: 5}
  simulate: {mem_mb: 400, runtime: 5}        # one trial; ~0.1 s and ~30 MB at 50 s x 1 kHz
  simulate_replicate: {mem_mb: 400, runtime: 5}
  ip: {mem_mb: 3000, runtime: 20}            # reads the set's 40 trials at once
  ip_replicate: {mem_mb: 3000, runtime: 20}
  spectral: {mem_mb: 3000, runtime: 20}      # as ip
  spectral_tables: {mem_mb: 1000, runtime: 10}
  tables: {mem_mb: 2000, runtime: 10}
  closed_form: {mem_mb: 2000, runtime: 30}
  appendix1: {mem_mb: 1000, runtime: 20}
  fit_grid: {mem_mb: 2000, runtime: 30}
  sensitivity: {mem_mb: 2000, runtime: 30}
  group_fit: {mem_mb: 2000, runtime: 30}
  group_fits: {mem_mb: 2000, runtime: 10}
  subject_fits: {mem_mb: 2000, runtime: 30}
  estimator_bias: {mem_mb: 3000, runtime: 30}  # reads the trials of the best-fit sets
  groups_report: {mem_mb: 500, runtime: 5}
  delay_closed_form: {mem_mb: 2000, runtime: 30}
  delay_effect: {mem_mb: 1000, runtime: 10}
  fig_delay: {mem_mb: 1000, runtime: 10}
  delay_report: {mem_mb: 500, runtime: 5}
  fig4: {mem_mb: 2000, runtime: 10}
  fig5: {mem_mb: 2000, runtime: 10}
  fig6: {mem_mb: 2000, runtime: 10}
  figA1: {mem_mb: 1000, runtime: 10}
  fig_fit: {mem_mb: 1000, runtime: 10}
  fig_tornado: {mem_mb: 1000, runtime: 10}
  recording_ip: {mem_mb: 1000, runtime: 10}     # one recording group's records (the 66 control records: ~2 s)
  recording_fit: {mem_mb: 2000, runtime: 20}    # the 24,192-cell grid, the group's and every subject's fit
  recording_sim: {mem_mb: 1000, runtime: 10}    # the recordings' estimator on the fitted set's 40 trials
  poststroke_tables: {mem_mb: 1000, runtime: 10}
  fig_poststroke: {mem_mb: 1000, runtime: 10}
  poststroke_report: {mem_mb: 500, runtime: 5}
  reproduction: {mem_mb: 2000, runtime: 10}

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
