# Snakemake's own process, tuned (dipbalance_workflow/workarounds.py, docs/speed.md; each switchable with
# DIPBALANCE_WITHOUT=name): the garbage collector leaves the parsed workflow and the DAG alone, and two patches
# of the scheduler run on the Snakemake release they were written for (on another, one warning and none).
from snakemake import __version__ as SNAKEMAKE_VERSION
from dipbalance.core.errors import ConfigError
from dipbalance_workflow.workarounds import ENV, WORKAROUNDS, install, settle_gc, unknown_names

if unknown_names():
    raise ConfigError(
        f"environment variable {ENV}: unknown workaround(s) {', '.join(unknown_names())}; allowed: {', '.join(WORKAROUNDS)}"
    )
settle_gc()  # the imported modules, the validated config and the rules


onstart:
    install(workflow.scheduler, SNAKEMAKE_VERSION)
    settle_gc()  # the DAG's jobs, which every scheduling round would otherwise walk
