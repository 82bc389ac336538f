# Config validation, parameter sets and input functions. No science here.
import hashlib
import sys
from pathlib import Path

import dipbalance
from dipbalance import __version__ as PACKAGE_VERSION
from dipbalance.configcheck import check_config
from dipbalance.study import ConfigError, PSet, parse_pset_id

SRC = Path(dipbalance.__file__).parent  # the installed library's sources
# The environment's interpreter, named the same however Snakemake was started (`snakemake`,
# `python -m snakemake`, `python3 -m snakemake`): it is a param of rule simulate, and a param that
# changes reruns every trial.
_python = Path(sys.prefix) / "bin" / "python"
PYTHON = str(_python) if _python.exists() else sys.executable

try:
    STUDY = check_config(config, Path(workflow.basedir) / "workflow/schemas/config.schema.yaml")
except ConfigError as err:
    raise WorkflowError(f"Invalid config: {err}") from None

PSETS = STUDY.by_id()
PSET_IDS = list(PSETS)
N_TRIALS = int(config["simulation"]["trials"])
FORMATS = list(config["figures"]["formats"])


wildcard_constraints:
    pset=r"[A-Za-z0-9_\-]+/alpha=[^/]+",
    trial=r"\d+",


def source_digest(*names):
    """Digest of library sources: a rule that declares it reruns when they change."""
    h = hashlib.sha256(PACKAGE_VERSION.encode())
    for n in names:
        h.update((SRC / n).read_bytes())
    return h.hexdigest()[:16]


def pset_of(wildcards):
    """A configured set, or one named only by its id (the fitted optima of rule fit_grid)."""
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


def read_fit_optimum(path):
    import json

    return json.loads(Path(path).read_text())


FIT_BODIES = list(config["fit"]["body_models"])
FIT_CFG = {**config["fit"], "paper_best_fit": dict(config["figures"]["best_fit"])}


def fit_params(wildcards):
    return dict(config["body_models"][wildcards.body])


def confirm_sets(wildcards):
    """Summaries of the fitted optima, simulated like any other set (read from the fit checkpoints)."""
    out = []
    for body in FIT_BODIES:
        opt = read_fit_optimum(checkpoints.fit_grid.get(body=body).output.optimum)
        for key in config["fit"]["confirm"]:
            out.append(f"results/ip/{opt[key]['pset']}/summary.parquet")
    return sorted(set(out))


def trial_files(wildcards):
    return [f"results/sim/{wildcards.pset}/trial_{k:02d}.parquet" for k in range(N_TRIALS)]


def figure_files(name):
    return [f"results/figures/{name}.{ext}" for ext in FORMATS]


FINAL_TARGETS = [
    "results/tables/ip_summary.csv",
    "results/tables/ip_summary.parquet",
    "results/tables/human_comparison.csv",
    "results/closed_form/ip_curves.parquet",
    *[f for name in ("fig4", "fig5", "fig6", "figA1", "fit_grid", "tornado") for f in figure_files(name)],
    "results/report/reproduction.md",
]
