# Config validation, the rules' helpers and input functions. No science here.
import re
import sys
from pathlib import Path

from snakemake.io import is_flagged

from dipbalance.core.errors import ConfigError
from dipbalance.core.study import PSet, fitted_set_id, parse_pset_id
from dipbalance.pipeline.config import check_config
from dipbalance.recordings_io import RecordCheckCache, entries_from_config
from dipbalance_workflow.digest import script_code, use_import_cache
from dipbalance_workflow.keys import ConfigKeys
from dipbalance_workflow.keys import keys as config_keys
from dipbalance_workflow.script import stage_target

# a mistake raises ConfigError, whose one line (key or file, value, what is allowed) is all the console shows
# (snakemake_logger_plugin_progress); what each record's check found is kept by file size and modification time
RECORD_CACHE = RecordCheckCache(".snakemake/dipbalance/recordings.json")
try:
    STUDY = check_config(
        config, Path(workflow.basedir) / "workflow/schemas/config.schema.yaml", record_cache=RECORD_CACHE
    )
finally:
    RECORD_CACHE.save()
for note in STUDY.notices:  # records skipped (on_bad_record: skip), files a glob matched that are not records
    print(f"Note: {note}", file=sys.stderr)
# the validated config (numbers given as text converted, defaults filled in) for everything below;
# in place, because workflow.config is the same object
config.clear()
config.update(STUDY.config)


def keys(section, names=None):
    """A param of the config keys ``names`` (space-separated, dotted below ``section``) of the config section
    ``section``, or all of it: what the rule's script may read, and what reruns the rule when edited
    (dipbalance_workflow/keys.py)."""
    return config_keys(config, section, names)


# what each library file imports, parsed once per version of the file (kept when Snakemake exits)
use_import_cache(".snakemake/dipbalance/imports.json")


STAGE_SCRIPT = Path(workflow.basedir) / "workflow/scripts/stage.py"


def stage(function):
    """The ``stage`` param of a rule: its stage function ``function`` (``<module>.<name>`` of dipbalance.pipeline),
    which the script of every rule (``workflow/scripts/stage.py``) runs on the job, and a digest of the code it
    runs (the script and every library module the stage's module can import), since Snakemake does not track
    imported modules (dipbalance_workflow/digest.py)."""
    named = {"function": f"dipbalance.pipeline.{function}"}
    return {**named, "code": script_code(STAGE_SCRIPT, [stage_target(named)[0]])}


# The study's sections: the paper's sets (sweeps and the sections they need), the recordings, or both; the stages
# of an absent section are not defined (Snakefile).
PAPER_STUDY = "sweeps" in config
SIMULATION = "simulation" in config  # the trial path (rules/simulate.smk), with the controller section
HUMAN_GROUPS = config.get("human_data", {})  # named groups (pipeline.config.human_groups)
# the paper's comparison curve
HUMAN_FILE = HUMAN_GROUPS[config["comparison"]["human_group"]]["file"] if PAPER_STUDY else None
SPECTRAL = PAPER_STUDY and bool(config["analysis"]["spectral"]["enabled"])
PSETS = STUDY.by_id()
PSET_IDS = list(PSETS)
N_TRIALS = int(config["simulation"]["trials"]) if SIMULATION else 0
FORMATS = list(config["figures"]["formats"])
FIT_BODIES = list(config["fit"]["body_models"]) if PAPER_STUDY else []
HUMAN_NAMES = list(HUMAN_GROUPS)
RECORDINGS = config.get("recordings")  # optional section
REC_GROUPS = RECORDINGS["groups"] if RECORDINGS else {}
REC_NAMES = list(REC_GROUPS)


def pathvar_path(path):
    """``path`` with its path variables (``<results>``, ``<logs>``: config ``pathvars``) replaced, as Snakemake
    replaces them in a rule's inputs and outputs: for a path a rule passes in its params."""
    return workflow.pathvars.apply(path)


def _fitted(kind, source, body_path, key=None, alpha=None, body_key=None):
    """A fitted set: its kind, the fit output it reads, its body (``body_path``: the config path of the body's
    values; ``body_key``: the key that picks that body, if any: a group's body model, a recording group's body, which
    may be the body's values themselves) and, for a grid fit, its ``fit.confirm`` key."""
    return {"kind": kind, "source": source, "key": key, "alpha": alpha, "body_path": body_path, "body_key": body_key}


def _recording_body(name):
    """The config path of a recording group's body: its body model's entry, or its own {mass_kg, height_m}."""
    body = REC_GROUPS[name]["body"]
    return f"body_models.{body}" if isinstance(body, str) else f"recordings.groups.{name}.body"


# The fitted sets (docs/architecture.md, "Fitted sets"): fixed ids known here, before any fit runs; each is
# simulated like a configured set, with the parameters its gains job reads from the fit's output.
def _fitted_sets():
    return {
        **{
            fitted_set_id("fit", b, k): _fitted(
                "fit", pathvar_path(f"<results>/fit/{b}/optimum.json"), f"body_models.{b}", k
            )
            for b in FIT_BODIES
            for k in config["fit"]["confirm"]
        },
        **{
            fitted_set_id("group", g): _fitted(
                "group",
                pathvar_path(f"<results>/fit/groups/{g}/optimum.json"),
                f"body_models.{HUMAN_GROUPS[g]['body_model']}",
                body_key=f"human_data.{g}.body_model",
            )
            for g in HUMAN_NAMES
        },
        **{
            fitted_set_id("recording", g): _fitted(
                "recording",
                pathvar_path(f"<results>/recordings/{g}/fit.csv"),
                _recording_body(g),
                alpha=RECORDINGS["fit"]["alpha"],
                body_key=f"recordings.groups.{g}.body",
            )
            for g in (REC_NAMES if SIMULATION else [])
        },
    }


try:
    FITTED = _fitted_sets()
except ValueError as err:  # a name that cannot be part of a set id (fitted_set_id)
    raise ConfigError(str(err)) from None
PSET_PATTERN = r"[A-Za-z0-9_\-]+/alpha=[^/]+"  # a parameter-set id (dipbalance.core.study.pset_id)
FITTED_PATTERN = "|".join(re.escape(n) for n in FITTED) or "(?!)"  # exactly the fitted sets' ids


wildcard_constraints:
    pset=rf"{PSET_PATTERN}|{FITTED_PATTERN}",
    trial=r"\d+",
    group=r"[A-Za-z0-9_\-]+",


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
    """The body model of the job's set (its entry of config body_models)."""
    return keys(f"body_models.{pset_of(wildcards).body_model}")


def fitted_params(wildcards):
    """What the gains job of a fitted set reads (its kind, the fit's output, key, alpha), not its body; a
    recording group's alpha is recordings.fit.alpha."""
    f = FITTED[wildcards.pset]
    read = ["recordings.fit.alpha"] if f["kind"] == "recording" else []
    return ConfigKeys({k: v for k, v in f.items() if k not in ("body_path", "body_key")}, read)


def fitted_body(wildcards):
    """The body of a fitted set: that of its fit (config body_models, or a recording group's own body), with
    the key that names it (a group's body_model) among the paths it holds."""
    f = FITTED[wildcards.pset]
    body = keys(f["body_path"])
    return ConfigKeys(body, dict.fromkeys([*body.paths, *([f["body_key"]] if f["body_key"] else [])]))


def fit_body(wildcards):
    """The body model of a fit_grid or sensitivity job (wildcard body)."""
    return keys(f"body_models.{wildcards.body}")


# The grid fits' optima of every fit.confirm key, simulated as fitted sets (two keys with the same optimum
# simulate the same trials twice: docs/speed.md)
CONFIRM_SETS = [
    f"<results>/ip/{fitted_set_id('fit', b, k)}/summary.parquet"
    for b in FIT_BODIES
    for k in (config["fit"]["confirm"] if PAPER_STUDY else [])
]


def fitted_trial_files(pset):
    return [f"<results>/sim/{pset}/trial_{k:02d}.parquet" for k in range(N_TRIALS)]


def trial_files(wildcards):
    return fitted_trial_files(wildcards.pset)


def figure_files(name):
    return [f"<results>/figures/{name}.{ext}" for ext in FORMATS]


# Markdown sections that other stages write for the reproduction report (groups.smk, delay.smk and
# recordings.smk append)
REPORT_SECTIONS = []

# Per-group and per-subject fits (rules/groups.smk).
GROUP_NAMES = HUMAN_NAMES
SUBJECT_GROUPS = [g for g in GROUP_NAMES if HUMAN_GROUPS[g].get("subjects")]
GROUP_FIELDS = ("body_model", "estimator", "com_height")  # what the fits read of a human_data group


def group_spec(name):
    """What the group and subject fits read of a human_data group (not its file, an input, nor its source)."""
    return keys(f"human_data.{name}", GROUP_FIELDS)


def group_body(name):
    """The body model of a human_data group."""
    return keys(f"body_models.{HUMAN_GROUPS[name]['body_model']}")


def group_optimum_files(names):
    return [f"<results>/fit/groups/{g}/optimum.json" for g in names]


def group_confirm_files(names):
    """Per group, the summary of its fitted set (fitted/group-<group>): rule ip's summary.parquet (bpf_pca) or
    rule spectral's spectral.parquet (analysis.spectral.estimator), as the group's curve was made."""
    kinds = ["summary" if HUMAN_GROUPS[g]["estimator"] == "bpf_pca" else "spectral" for g in names]
    return [f"<results>/ip/{fitted_set_id('group', g)}/{k}.parquet" for g, k in zip(names, kinds)]


# True replicates (rules/replicates.smk): the configured sets under extra base seeds.
REPLICATE_SEEDS = [int(s) for s in config["report"]["replicate_seeds"]] if PAPER_STUDY else []


def replicate_trial_files(wildcards):
    return [
        f"<results>/replicates/seed={wildcards.seed}/sim/{wildcards.pset}/trial_{k:02d}.parquet"
        for k in range(N_TRIALS)
    ]


# every replicate run's bands files, seed by seed, each seed's sets in the order of PSET_IDS (rule reproduction)
REPLICATE_BANDS = [f"<results>/replicates/seed={s}/ip/{p}/bands.parquet" for s in REPLICATE_SEEDS for p in PSET_IDS]


# Force-plate recordings (rules/recordings.smk): the optional config section recordings (REC_GROUPS above).
RECORDING_FIELDS = ("files", "format", "time", "columns", "on_bad_record")  # what rule recording_ip reads of a group


def recording_files(name):
    """The files a recording group reads: its manifest or heights file and every record."""
    files = REC_GROUPS[name]["files"]
    return [*(files[k] for k in ("manifest", "heights") if k in files), *(e.path for e in entries_from_config(files))]


def recording_spec(name):
    """What rule recording_ip reads of a group (not its body, read by the fit, nor its source)."""
    return keys(f"recordings.groups.{name}", RECORDING_FIELDS)


def recording_body(name):
    """A recording group's body: ``{"body": <a body model's name or {mass_kg, height_m}>}``."""
    return keys(f"recordings.groups.{name}", "body")


def recording_body_spec(name):
    """The body_models entry of a group whose body is a body model name (else None)."""
    body = REC_GROUPS[name]["body"]
    return keys(f"body_models.{body}") if isinstance(body, str) else None


def recording_outputs(kind):
    return [f"<results>/recordings/{g}/{kind}" for g in REC_NAMES]


def final_targets():
    """The default target's inputs: every output that the HTML report shows (flagged ``report()``), and with it
    everything they are made from (the rules' inputs); without the paper's sets, whose reproduction report composes
    the stages' report sections, the sections themselves. Called after every rule is defined."""
    flagged = [str(f) for r in workflow.rules for f in r.output if is_flagged(f, "report") and not r.wildcard_names]
    return flagged if PAPER_STUDY else [*flagged, *(pathvar_path(p) for p in REPORT_SECTIONS)]
