# Reproduction of Shiozawa, Lee, Russo, Sternad & Hogan (2021), J NeuroEngineering Rehabil.
# `snakemake --cores all` runs the default study in config/config.yaml; see README.md and docs/architecture.md.
from snakemake.utils import min_version

min_version("9.27.1")


# --configfile replaces the default config (Snakemake would merge their nested keys); --config k=v edits it.
if not workflow.overwrite_configfiles:

    configfile: "config/config.yaml"


include: "workflow/rules/common.smk"


# the stages of the sections a study has (common.smk): the trial path, the paper's sets, the recordings
if SIMULATION:

    include: "workflow/rules/simulate.smk"


if PAPER_STUDY:

    include: "workflow/rules/analysis.smk"
    include: "workflow/rules/figures.smk"
    include: "workflow/rules/fit.smk"
    include: "workflow/rules/replicates.smk"
    include: "workflow/rules/delay.smk"
    include: "workflow/rules/groups.smk"


include: "workflow/rules/recordings.smk"
include: "workflow/rules/reliability.smk"


if PAPER_STUDY:

    include: "workflow/rules/report.smk"  # after the stages whose report sections it reads


include: "workflow/rules/workarounds.smk"


rule all:
    default_target: True
    input:
        final_targets(),
