# Config validation, parameter sets and input functions. No science here.
import re
from pathlib import Path

from snakemake import __version__ as SNAKEMAKE_VERSION

from dipbalance.core.errors import ConfigError
from dipbalance.core.study import PSet, fitted_set_id, parse_pset_id
from dipbalance.pipeline.config import check_config
from dipbalance.pipeline.digest import save_import_cache, use_import_cache
from dipbalance.io import logged
from dipbalance.pipeline.runner import POOL_JOBS_PER_CORE, RuleJob, in_pool, run_script, run_script_fresh, set_pool_size
from dipbalance.pipeline.workarounds import check_snakemake
from dipbalance.pipeline.stages import (
    GROUP_FIELDS,
    RECORDING_FIELDS,
    STAGES,
    check_rules,
    stage_call,
    stage_code,
    stage_params,
)
from dipbalance.recordings_io import entries_from_config

# The workaround of Snakemake's internals was written for one release (dipbalance/pipeline/workarounds.py)
try:
    check_snakemake(SNAKEMAKE_VERSION)
except ConfigError as err:
    raise WorkflowError(str(err)) from None

try:
    STUDY = check_config(config, Path(workflow.basedir) / "workflow/schemas/config.schema.yaml")
except ConfigError as err:
    raise WorkflowError(f"Invalid config: {err}") from None
# the validated config (numbers given as text converted, defaults filled in) for everything below;
# in place, because workflow.config is the same object
config.clear()
config.update(STUDY.config)

HUMAN_GROUPS = config["human_data"]  # named groups (pipeline.config.human_groups)
HUMAN_FILE = HUMAN_GROUPS[config["comparison"]["human_group"]]["file"]  # the paper's comparison curve
SPECTRAL = bool(config["analysis"]["spectral"]["enabled"])
PSETS = STUDY.by_id()
PSET_IDS = list(PSETS)
N_TRIALS = int(config["simulation"]["trials"])
FORMATS = list(config["figures"]["formats"])
FIT_BODIES = list(config["fit"]["body_models"])
HUMAN_NAMES = list(HUMAN_GROUPS)
RECORDINGS = config.get("recordings")  # optional section
REC_GROUPS = RECORDINGS["groups"] if RECORDINGS else {}
REC_NAMES = list(REC_GROUPS)


def _fitted(kind, source, body_spec, key=None, alpha=None):
    return {"kind": kind, "source": source, "key": key, "alpha": alpha, "body_spec": dict(body_spec)}


def _recording_body(name):
    """A recording group's body spec: its body model's entry, or its {mass_kg, height_m}."""
    body = REC_GROUPS[name]["body"]
    return config["body_models"][body] if isinstance(body, str) else body


# The fitted sets (docs/architecture.md, "Fitted sets"): fixed ids known here, before any fit runs; each is
# simulated like a configured set, with the parameters its gains job reads from the fit's output.
def _fitted_sets():
    return {
        **{
            fitted_set_id("fit", b, k): _fitted("fit", f"results/fit/{b}/optimum.json", config["body_models"][b], k)
            for b in FIT_BODIES
            for k in config["fit"]["confirm"]
        },
        **{
            fitted_set_id("group", g): _fitted(
                "group", f"results/fit/groups/{g}/optimum.json", config["body_models"][HUMAN_GROUPS[g]["body_model"]]
            )
            for g in HUMAN_NAMES
        },
        **{
            fitted_set_id("recording", g): _fitted(
                "recording", f"results/recordings/{g}/fit.csv", _recording_body(g), alpha=RECORDINGS["fit"]["alpha"]
            )
            for g in REC_NAMES
        },
    }


try:
    FITTED = _fitted_sets()
except ValueError as err:  # a name that cannot be part of a set id (fitted_set_id)
    raise WorkflowError(f"Invalid config: {err}") from None
PSET_PATTERN = r"[A-Za-z0-9_\-]+/alpha=[^/]+"  # a parameter-set id (dipbalance.core.study.pset_id)
FITTED_PATTERN = "|".join(re.escape(n) for n in FITTED) or "(?!)"  # exactly the fitted sets' ids


wildcard_constraints:
    pset=rf"{PSET_PATTERN}|{FITTED_PATTERN}",
    trial=r"\d+",


def settings(rule):
    """The params of ``rule``'s stage: the validated config restricted to the keys it reads, one param per
    top-level section (dipbalance/pipeline/stages.py). An edit of any other key does not rerun it."""
    return stage_params(config, rule)


# what each library file imports, parsed once per version of the file (dipbalance/pipeline/digest.py);
# the Snakefile writes it back after its last rule
use_import_cache(".snakemake/dipbalance/imports.json")


def code(rule):
    """Digest of every library module ``rule``'s stage can import, and of its script: a param, since
    Snakemake does not track imported modules (dipbalance/pipeline/digest.py)."""
    return stage_code(rule, workflow.basedir)


SCRIPTS = Path(workflow.basedir) / "workflow/scripts"


# At most pool_jobs pooled jobs at once (a resource, default POOL_JOBS_PER_CORE x --cores): the pool's --cores
# workers always have the next job queued while Snakemake records the last one, and an interrupt waits
# for no more than these. `--resources pool_jobs=N` sets another bound.
if (
    workflow.local_exec
    and not workflow.remote_exec
    and workflow.resource_settings.cores
    and "pool_jobs" not in workflow.global_resources
):
    workflow.register_resource("pool_jobs", POOL_JOBS_PER_CORE * int(workflow.resource_settings.cores))


def pooled(rule, log_path, func, *args, **kwargs):
    """``func(*args, **kwargs)`` of a short library job (gains, simulate, ip, spectral) under its log, in a worker of the
    pool of --cores processes (dipbalance/pipeline/runner.py); in a SLURM job step, which runs one job or
    a group of them, in the step's own process (a pool would not pay back its start there). ``func`` is the
    name of a function of ``rule``'s stage module (stage_call), imported where the job runs: Snakemake's
    process imports none of the stage modules (scipy.signal, control), and a rule can call only what its
    code digest covers."""
    target = stage_call(rule, func)
    if workflow.remote_exec:
        return logged(log_path, target, *args, **kwargs)
    return in_pool(logged, log_path, target, *args, **kwargs)


def warm_script(name, input, output, params, wildcards, threads, log):
    """Run ``workflow/scripts/<name>`` for a ``run:`` job in a process forked from a warm server
    (dipbalance/pipeline/runner.py): the script as under ``script:``, without a new interpreter; in a
    SLURM job step, which runs this one job, in a new interpreter with one BLAS thread (a forkserver's
    start would not pay back, and the step's own process has loaded BLAS with its default threads,
    which changes the closed forms' last digits)."""
    job = RuleJob.of(input, output, params, wildcards, threads, log)
    (run_script_fresh if workflow.remote_exec else run_script)(SCRIPTS / name, job)


def pset_of(wildcards):
    """A configured set, or one named only by its id (a set asked for by name, e.g. the best-fit sets of
    rule estimator_bias when no sweep has them)."""
    if wildcards.pset in PSETS:
        return PSETS[wildcards.pset]
    p = parse_pset_id(wildcards.pset)
    if p["body_model"] not in config["body_models"]:
        raise WorkflowError(f"set {wildcards.pset}: body model {p['body_model']!r} is not in the config")
    return PSet(**p)


def pset_params(wildcards):
    return pset_of(wildcards).as_dict()


def body_spec(wildcards):
    return dict(config["body_models"][pset_of(wildcards).body_model])


def fitted_params(wildcards):
    """What the gains job of a fitted set reads (its kind, the fit's output, key, alpha), not its body."""
    return {k: v for k, v in FITTED[wildcards.pset].items() if k != "body_spec"}


def fit_params(wildcards):
    return dict(config["body_models"][wildcards.body])


# The grid fits' optima of every fit.confirm key, simulated as fitted sets (two keys with the same optimum
# simulate the same trials twice: docs/speed.md)
CONFIRM_SETS = [
    f"results/ip/{fitted_set_id('fit', b, k)}/summary.parquet" for b in FIT_BODIES for k in config["fit"]["confirm"]
]


def fitted_trial_files(pset):
    return [f"results/sim/{pset}/trial_{k:02d}.parquet" for k in range(N_TRIALS)]


def trial_files(wildcards):
    return fitted_trial_files(wildcards.pset)


def figure_files(name):
    return [f"results/figures/{name}.{ext}" for ext in FORMATS]


# Markdown sections that other stages write for the reproduction report (groups.smk, delay.smk append)
REPORT_SECTIONS = []

FINAL_TARGETS = [
    "results/tables/ip_summary.csv",
    "results/tables/ip_summary.parquet",
    "results/tables/human_comparison.csv",
    "results/closed_form/ip_curves.parquet",
    *[f for name in ("fig4", "fig5", "fig6", "figA1", "fit_grid", "tornado") for f in figure_files(name)],
    "results/report/reproduction.md",
    *(["results/tables/spectral_summary.csv"] if SPECTRAL else []),
]


# Per-group and per-subject fits (rules/groups.smk).
GROUP_NAMES = HUMAN_NAMES
SUBJECT_GROUPS = [g for g in GROUP_NAMES if HUMAN_GROUPS[g].get("subjects")]


def group_spec(name):
    """What the group and subject fits read of a human_data group (not its file, an input, nor its source)."""
    g = HUMAN_GROUPS[name]
    return {k: g[k] for k in GROUP_FIELDS if k in g}


def group_optimum_files(names):
    return [f"results/fit/groups/{g}/optimum.json" for g in names]


def group_confirm_files(names):
    """Per group, the summary of its fitted set (fitted/group-<group>): the filter estimator's summary.parquet
    or the co-spectral spectral.parquet, as the group's curve was made."""
    kinds = {"filter": "summary", "spectral": "spectral"}
    return [f"results/ip/{fitted_set_id('group', g)}/{kinds[HUMAN_GROUPS[g]['estimator']]}.parquet" for g in names]


# True replicates (rules/replicates.smk): the configured sets under extra base seeds.
REPLICATE_SEEDS = [int(s) for s in config["report"]["replicate_seeds"]]


def replicate_trial_files(wildcards):
    return [
        f"results/replicates/seed={wildcards.seed}/sim/{wildcards.pset}/trial_{k:02d}.parquet" for k in range(N_TRIALS)
    ]


def replicate_bands(wildcards=None):
    """{base seed: {set id: bands.parquet}} of every replicate run."""
    return {s: {p: f"results/replicates/seed={s}/ip/{p}/bands.parquet" for p in PSET_IDS} for s in REPLICATE_SEEDS}


# Force-plate recordings (rules/recordings.smk): the optional config section recordings (REC_GROUPS above).


def recording_files(name):
    """The files a recording group reads: its manifest or heights file and every record."""
    files = REC_GROUPS[name]["files"]
    return [*(files[k] for k in ("manifest", "heights") if k in files), *(e.path for e in entries_from_config(files))]


def recording_spec(name):
    """What rule recording_ip reads of a group (not its body, read by the fit, nor its source)."""
    return {k: REC_GROUPS[name][k] for k in RECORDING_FIELDS}


def recording_body_spec(name):
    """The body_models entry of a group whose body is a body model name (else None)."""
    body = REC_GROUPS[name]["body"]
    return dict(config["body_models"][body]) if isinstance(body, str) else None


def recording_outputs(kind):
    return [f"results/recordings/{g}/{kind}" for g in REC_NAMES]
