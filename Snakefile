# Reproduction of Shiozawa, Lee, Russo, Sternad & Hogan (2021), J NeuroEngineering Rehabil.
# `snakemake --cores all` runs the default study in config/config.yaml; see README.md.

from snakemake.utils import min_version

min_version("9.27.1")  # the release the workarounds were written for (dipbalance/pipeline/workarounds.py)

from dipbalance.pipeline.workarounds import settle_gc

settle_gc()  # Snakemake's own modules out of the garbage collector's walks; again below, and after the DAG

# A config given with --configfile replaces the default instead of being merged into it (Snakemake merges
# nested keys, which would mix the default sweeps into a user's study); --config k=v alone edits the default.
if not workflow.overwrite_configfiles:

    configfile: "config/config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/analysis.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/fit.smk"
include: "workflow/rules/replicates.smk"
include: "workflow/rules/delay.smk"
include: "workflow/rules/groups.smk"
include: "workflow/rules/recordings.smk"
# report.smk last: it reads REPORT_SECTIONS, which groups.smk, delay.smk and recordings.smk extend
include: "workflow/rules/report.smk"


rule all:
    default_target: True
    input:
        FINAL_TARGETS,


# every rule passes its own stage's settings and code (dipbalance/pipeline/stages.py)
try:
    check_rules(workflow.rules, config, workflow.basedir)
except ConfigError as err:
    raise WorkflowError(str(err)) from None

save_import_cache()
settle_gc()  # the validated config, the parameter sets and the rules


# Two workarounds for Snakemake 9.27's scheduler (a SIGTERM deadlock; re-evaluation timers that multiply
# with the default job rate limiter; docs/speed.md), on the running scheduler (dipbalance/pipeline/scheduler.py);
# the worker pool's size (rules/common.smk: pooled). The run: blocks name their functions (pooled), which the
# pool's workers import: no job thread of this process imports a module.
onstart:
    from dipbalance.pipeline.scheduler import install as _install_scheduler_workarounds

    _install_scheduler_workarounds(workflow.scheduler)
    settle_gc()  # the DAG's jobs, which every scheduling round would otherwise walk
    set_pool_size(workflow.cores)
