"""The rerun contract: what every rule reads of the config and which code it runs.

One :class:`Stage` per rule says

- ``keys``: the config paths its stage reads (``"analysis.window"``; a path naming a mapping means
  every key below it). The rule's params are the validated config restricted to them
  (:func:`stage_params`), so an edit of any other key does not rerun it, and the stage cannot read
  an undeclared key (the restricted mapping has none: a ``KeyError`` in the tests' runs);
- ``job_keys``: paths read per job through a wildcard (``"body_models.{body}"``: the body of the
  job's set), passed by the input functions of ``workflow/rules/common.smk``;
- ``structure``: paths that decide which jobs and inputs exist (sets, trials, groups), so that an
  edit adds or removes jobs and reruns the aggregates whose input lists change;
- ``entry``: the rule script (``workflow/scripts/x.py``) or the module its ``run:`` block calls;
  its ``code`` param is the digest of every package module the entry can import
  (:mod:`dipbalance.pipeline.digest`), never a hand list.

:func:`rerun_matrix` derives from these, for every leaf of a config, the rules whose params hold
it, and for every module, the rules whose code includes it (``python -m dipbalance reruns``);
``tests/test_stages.py`` checks both against real dry runs.
"""

from __future__ import annotations

import copy
import hashlib
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.errors import ConfigError
from .digest import SRC, code_digest, module_closure, module_of, script_imports

__all__ = [
    "Stage",
    "STAGES",
    "GROUP_FIELDS",
    "RECORDING_FIELDS",
    "FITTED_UPSTREAM",
    "FITTED_TRIAL_PATH",
    "stage_params",
    "restrict",
    "stage_modules",
    "stage_code",
    "stage_call",
    "check_rules",
    "leaf_paths",
    "key_matches",
    "job_keys",
    "rerun_matrix",
    "module_matrix",
    "format_matrix",
]

_BANDS = ("analysis.f_min", "analysis.f_max", "analysis.f_step")
_FILTER = (*_BANDS, "analysis.bandwidth", "analysis.filter_order", "analysis.window")
_IP = (*_FILTER, "analysis.com_height", "analysis.outlier_sd", "analysis.confidence")
_SPECTRAL = tuple(
    f"analysis.spectral.{k}" for k in ("fs", "window_s", "overlap", "nfft_factor", "method", "f_min", "f_max")
)
_COMPARISON = tuple(f"comparison.{k}" for k in ("low_window", "high_window", "sign", "ci_method", "confidence"))
_WINDOWS = ("comparison.low_window", "comparison.high_window")
_FIGURES = ("figures.style",)
_SETS = (
    "sweeps",
    "delay_study",
    "fit.confirm",
    "fit.body_models",
    "figures.best_fit",
    "human_data",
    "recordings.groups",
)
_TRIALS = ("simulation.trials",)
_GROUPS = ("human_data", "comparison.human_group")
_RECORDINGS = ("recordings.groups",)
_FIT = ("fit.alpha", "fit.rmse_f_min", "fit.scoring", "fit.beta_ref", "fit.refine", "controller.Q", "simulation.fs")
_GROUP_FIT = (
    "fit.alpha",
    "fit.refine",
    "fit.rmse_f_min",
    "fit.scoring",
    "fit.groups",
    "controller.Q",
    "simulation.fs",
    *_FILTER,
    *_SPECTRAL,
)
#: What the group and subject fits read of a ``human_data`` group (not its file, an input, nor its source),
#: and what rule recording_ip reads of a ``recordings`` group: their job keys here, and the per-job params
#: of ``workflow/rules/common.smk`` (``group_spec``, ``recording_spec``), from the one list.
GROUP_FIELDS = ("body_model", "estimator", "com_height")
RECORDING_FIELDS = ("files", "format", "time", "columns")
_GROUP_JOB = (*(f"human_data.{{group}}.{k}" for k in GROUP_FIELDS), "body_models.{body}")


#: The rules whose outputs a fitted set's gains job reads (directly: the fits; or through them), each with the
#: jobs of its fitted sets that rerun when it reruns: it rewrites the fit's output, and so the fitted sets'
#: gains, ``simulation.trials`` trials and IP summaries rerun, even when the optimum stays the same (Snakemake
#: compares file times).
FITTED_UPSTREAM = {
    "fit_grid": ("gains_fitted", "simulate", "ip"),
    "group_fit": ("gains_fitted", "simulate", "ip", "spectral"),
    "recording_ip": ("gains_fitted", "simulate", "recording_sim"),
    "recording_fit": ("gains_fitted", "simulate", "recording_sim"),
}
#: Every rule of a fitted set's trial path, in order.
FITTED_TRIAL_PATH = ("gains_fitted", "simulate", "ip", "spectral", "recording_sim")


@dataclass(frozen=True)
class Stage:
    """What one rule reads and runs (see the module docstring)."""

    rule: str
    entry: str
    keys: tuple[str, ...] = ()
    job_keys: tuple[str, ...] = ()
    structure: tuple[str, ...] = ()

    @property
    def script(self) -> bool:
        """Whether the entry is a rule script (``workflow/scripts/x.py``) rather than a module."""
        return self.entry.endswith(".py")


_S = "workflow/scripts/"
STAGES: dict[str, Stage] = {
    s.rule: s
    for s in (
        Stage("gains", "dipbalance.pipeline.gains", ("controller.Q", "simulation.fs"), ("body_models.{body}",), _SETS),
        Stage(
            "gains_fitted",
            "dipbalance.pipeline.gains",
            ("controller.Q", "simulation.fs"),
            ("body_models.{body}", "recordings.groups.{group}.body", "recordings.fit.alpha"),
            _SETS,
        ),
        Stage(
            "simulate",
            "dipbalance.pipeline.trials",
            tuple(f"simulation.{k}" for k in ("fs", "duration", "sigma2", "base_seed", "angle_bound", "on_failure")),
            structure=(*_SETS, *_TRIALS),
        ),
        Stage("ip", "dipbalance.pipeline.analysis", _IP, structure=(*_SETS, *_TRIALS)),
        Stage(
            "spectral",
            "dipbalance.pipeline.spectral",
            (*_SPECTRAL, "analysis.com_height", "analysis.confidence"),
            structure=(*_SETS, *_TRIALS, "analysis.spectral.enabled"),
        ),
        Stage("spectral_tables", "dipbalance.pipeline.spectral", structure=("sweeps", "analysis.spectral.enabled")),
        Stage("tables", _S + "tables.py", (*_BANDS, *_COMPARISON), structure=("sweeps", *_GROUPS)),
        Stage(
            "closed_form",
            _S + "closed_form.py",
            ("simulation.fs", "simulation.sigma2", *_FILTER, "closed_form.f_grid"),
            structure=("sweeps",),
        ),
        Stage(
            "appendix1",
            _S + "appendix1.py",
            (
                "appendix1",
                *(f"simulation.{k}" for k in ("fs", "duration", "base_seed", "angle_bound")),
                *_FILTER,
                "closed_form.f_grid",
            ),
            ("body_models.{body}",),
        ),
        Stage(
            "fit_grid",
            _S + "fit_grid.py",
            (
                *_FIT,
                "fit.beta",
                "fit.sigma_r",
                "figures.best_fit.beta",
                "figures.best_fit.sigma_r",
                *_FILTER,
                *_COMPARISON,
            ),
            ("body_models.{body}",),
            ("fit.body_models", *_GROUPS),
        ),
        Stage(
            "sensitivity",
            _S + "sensitivity.py",
            (
                *_FIT,
                "fit.sensitivity_rel",
                "fit.refit_beta",
                "fit.refit_sigma_r",
                "figures.best_fit.beta",
                "figures.best_fit.sigma_r",
                *_FILTER,
                *_COMPARISON,
            ),
            ("body_models.{body}",),
            ("fit.body_models", *_GROUPS),
        ),
        Stage("fig_fit", _S + "fig_fit.py", _WINDOWS, structure=("fit.body_models", "figures.formats")),
        Stage("fig_tornado", _S + "fig_tornado.py", structure=("fit.body_models", "figures.formats")),
        Stage(
            "fig4",
            _S + "fig4.py",
            (*_FIGURES, "figures.best_fit", "figures.body_model", *_COMPARISON),
            structure=("figures.formats",),
        ),
        Stage(
            "fig5",
            _S + "fig5.py",
            (*_FIGURES, "figures.best_fit", "figures.body_model", *_COMPARISON),
            structure=("figures.formats",),
        ),
        Stage(
            "fig6",
            _S + "fig6.py",
            (*_FIGURES, "figures.best_fit", "figures.body_model"),
            structure=("figures.formats",),
        ),
        Stage("figA1", _S + "figA1.py", _FIGURES, structure=("figures.formats",)),
        Stage(
            "group_fit",
            _S + "group_fit.py",
            _GROUP_FIT,
            _GROUP_JOB,
            _GROUPS,
        ),
        Stage(
            "group_fits",
            _S + "group_fits.py",
            (*_FIGURES, "analysis.com_height"),
            structure=(*_GROUPS, *_SETS, "figures.formats"),
        ),
        Stage(
            "subject_fits",
            _S + "subject_fits.py",
            (*_GROUP_FIT, *_FIGURES),
            _GROUP_JOB,
            (*_GROUPS, "figures.formats"),
        ),
        Stage(
            "estimator_bias",
            _S + "estimator_bias.py",
            (*_FILTER, *_SPECTRAL, "analysis.com_height", *_FIGURES),
            structure=("fit.body_models", "figures.best_fit", *_TRIALS, "figures.formats"),
        ),
        Stage("groups_report", _S + "groups_report.py", structure=_GROUPS),
        Stage(
            "delay_closed_form",
            _S + "delay_closed_form.py",
            (
                "delay_study",
                "simulation.fs",
                "simulation.sigma2",
                "fit.rmse_f_min",
                "fit.scoring",
                "fit.beta_ref",
                "controller.Q",
                *_FILTER,
                *_COMPARISON,
                "closed_form.f_grid",
            ),
            ("body_models.{body}",),
            _GROUPS,
        ),
        Stage(
            "delay_effect",
            _S + "delay_effect.py",
            (*_BANDS, *_COMPARISON, "fit.rmse_f_min"),
            structure=("delay_study", *_GROUPS),
        ),
        Stage("fig_delay", _S + "delay_figure.py", _FIGURES, structure=("delay_study", "figures.formats")),
        Stage("delay_report", _S + "delay_report.py", structure=("delay_study",)),
        Stage(
            "recording_ip",
            _S + "recording_ip.py",
            ("recordings.estimator",),
            tuple(f"recordings.groups.{{group}}.{k}" for k in RECORDING_FIELDS),
            _RECORDINGS,
        ),
        Stage(
            "recording_fit",
            _S + "recording_fit.py",
            ("recordings.fit", "recordings.estimator.com_height_factor"),
            ("recordings.groups.{group}.body", "body_models.{body}"),
            _RECORDINGS,
        ),
        Stage(
            "recording_sim",
            _S + "recording_sim.py",
            ("recordings.estimator",),
            ("recordings.groups.{group}.body", "body_models.{body}"),
            (*_RECORDINGS, *_TRIALS),
        ),
        Stage("poststroke_tables", _S + "poststroke_tables.py", ("recordings.comparison",), structure=_RECORDINGS),
        Stage("fig_poststroke", _S + "fig_poststroke.py", _FIGURES, structure=(*_RECORDINGS, "figures.formats")),
        Stage(
            "poststroke_report",
            _S + "poststroke_report.py",
            ("recordings.comparison.confidence",),
            ("recordings.groups.{group}.source",),
            _RECORDINGS,
        ),
        Stage(
            "reproduction",
            _S + "reproduction.py",
            (*_BANDS, "analysis.outlier_sd", *_COMPARISON, "figures.best_fit", "fit.confirm", "report"),
            structure=(*_SETS, *_GROUPS, "report.replicate_seeds"),
        ),
    )
}
# the replicate rules (rules/replicates.smk) are the study's rules under another base seed
STAGES["simulate_replicate"] = Stage(
    "simulate_replicate",
    STAGES["simulate"].entry,
    tuple(k for k in STAGES["simulate"].keys if k != "simulation.base_seed"),
    structure=(*STAGES["simulate"].structure, "report.replicate_seeds"),
)
STAGES["ip_replicate"] = Stage(
    "ip_replicate", STAGES["ip"].entry, STAGES["ip"].keys, structure=(*STAGES["ip"].structure, "report.replicate_seeds")
)


# ============================================================================ settings
def _split(path: str) -> list[str]:
    return path.split(".")


def restrict(config: Mapping, keys: Iterable[str]) -> dict:
    """``config`` restricted to ``keys`` (dotted paths; a path to a mapping keeps all of it), as a new
    nested plain dict. A path absent from ``config`` (an optional key without a default) is left out,
    but the section it belongs to is there (maybe empty), so that a stage finds its sections."""
    out: dict = {}
    for path in keys:
        node: Any = config
        parts = _split(path)
        if len(parts) > 1:
            out.setdefault(parts[0], {})
        for p in parts:
            if not isinstance(node, Mapping) or p not in node:
                break
            node = node[p]
        else:
            tgt = out
            for p in parts[:-1]:
                tgt = tgt.setdefault(p, {})
            tgt[parts[-1]] = copy.deepcopy(node)
    return out


def stage_params(config: Mapping, rule: str) -> dict:
    """The params of ``rule``: one per top-level config section it reads, each restricted to its keys."""
    return restrict(config, STAGES[rule].keys)


# ============================================================================ code
def _root(workflow_dir) -> Path:
    return Path(workflow_dir) if workflow_dir is not None else Path.cwd()


def stage_modules(rule: str, workflow_dir=None) -> set[str]:
    """Every package module ``rule``'s entry can import (its script's imports, or its ``run:`` module)."""
    st = STAGES[rule]
    if st.script:
        return module_closure(script_imports(_root(workflow_dir) / st.entry))
    return module_closure([st.entry])


def stage_code(rule: str, workflow_dir=None) -> str:
    """The ``code`` param of ``rule``: the digest of :func:`stage_modules` and, for a rule with a script,
    of the script's own text."""
    st = STAGES[rule]
    digest = code_digest(stage_modules(rule, workflow_dir))
    if st.script:
        text = (_root(workflow_dir) / st.entry).read_bytes()
        digest = hashlib.sha256(digest.encode() + b"\0" + text).hexdigest()[:16]
    return digest


def stage_call(rule: str, func: str) -> str:
    """The name ``"module:function"`` of function ``func`` of ``rule``'s ``run:`` module (its stage's entry),
    which :func:`dipbalance.io.logged` resolves in the process that runs the job: a ``run:`` block can call
    only what its code digest covers, and Snakemake's own process does not import the stage modules (scipy.signal,
    control).

    Raises :class:`~dipbalance.core.errors.ConfigError` for a rule whose entry is a script."""
    st = STAGES[rule]
    if st.script:
        raise ConfigError(f"rule {rule} runs the script {st.entry}, not a function of a module")
    return f"{st.entry}:{func}"


def check_rules(rules: Iterable, config: Mapping, workflow_dir=None) -> None:
    """Every rule of a workflow (Snakemake ``Rule`` objects: ``name``, ``params``) has a :class:`Stage`
    and passes that stage's settings and ``code``: a new rule cannot skip the contract, nor pass another
    rule's settings. Raises :class:`~dipbalance.core.errors.ConfigError` naming the rule."""
    for rule in rules:
        if rule.name == "all":
            continue
        if rule.name not in STAGES:
            raise ConfigError(f"rule {rule.name} has no entry in dipbalance.pipeline.stages.STAGES")
        params = dict(rule.params.items())
        want = {**stage_params(config, rule.name), "code": stage_code(rule.name, workflow_dir)}
        wrong = [k for k, v in want.items() if params.get(k) != v]
        if wrong:
            raise ConfigError(
                f"rule {rule.name}: params {', '.join(wrong)} are not those of its stage "
                "(pass **settings(rule) and code=code(rule); dipbalance.pipeline.stages)"
            )


# ============================================================================ the matrix
def leaf_paths(config: Mapping, prefix: str = "") -> list[str]:
    """Every leaf of ``config`` as a dotted path (a list is one leaf)."""
    out = []
    for k, v in config.items():
        p = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            out += leaf_paths(v, p + ".")
        else:
            out.append(p)
    return out


def _pattern(key: str) -> re.Pattern:
    parts = [r"[^.]+" if re.fullmatch(r"\{\w+\}", p) else re.escape(p) for p in _split(key)]
    return re.compile(r"\.".join(parts) + r"(\..+)?$")


def key_matches(key: str, leaf: str) -> bool:
    """Whether the declared ``key`` (maybe with ``{wildcard}`` parts) holds the config ``leaf``."""
    return bool(_pattern(key).match(leaf))


def _set_bodies(config: Mapping) -> list[str]:
    """Body models of every set named by its id that a study simulates: the sweeps, the delay study and the
    best-fit sets of ``fit.body_models`` (rule estimator_bias)."""
    out = [sw["body_model"] for sw in config["sweeps"].values()]
    out += list((config.get("delay_study") or {}).get("body_models", []))
    out += list(config["fit"]["body_models"])
    return list(dict.fromkeys(out))


def _fitted_bodies(config: Mapping) -> list[str]:
    """Body models of the fitted sets: those of ``fit.body_models``, of the human groups, and of the recording
    groups whose body is a body model name."""
    out = list(config["fit"]["body_models"])
    out += [g["body_model"] for g in _groups(config).values()]
    out += _recording_bodies(config)
    return list(dict.fromkeys(out))


def _groups(config: Mapping) -> Mapping:
    hd = config["human_data"]
    return hd if isinstance(hd, Mapping) else {}


def _recording_groups(config: Mapping) -> Mapping:
    return (config.get("recordings") or {}).get("groups", {})


def _recording_bodies(config: Mapping) -> list[str]:
    """The body models named by recording groups (a group's body may instead be ``{mass_kg, height_m}``)."""
    return [g["body"] for g in _recording_groups(config).values() if isinstance(g["body"], str)]


def _subject_groups(config: Mapping) -> dict:
    return {n: g for n, g in _groups(config).items() if "subjects" in g}


#: The values of a job key's wildcards, per rule: which bodies and groups its jobs read.
_WILDCARDS = {
    "gains": lambda c: {"body": _set_bodies(c)},
    "gains_fitted": lambda c: {"body": _fitted_bodies(c), "group": list(_recording_groups(c))},
    "appendix1": lambda c: {"body": [c["appendix1"]["body_model"]]},
    "fit_grid": lambda c: {"body": list(c["fit"]["body_models"])},
    "sensitivity": lambda c: {"body": list(c["fit"]["body_models"])},
    "group_fit": lambda c: {"group": list(_groups(c)), "body": [g["body_model"] for g in _groups(c).values()]},
    "subject_fits": lambda c: {
        "group": list(_subject_groups(c)),
        "body": [g["body_model"] for g in _subject_groups(c).values()],
    },
    "delay_closed_form": lambda c: {"body": list((c.get("delay_study") or {}).get("body_models", []))},
    "recording_ip": lambda c: {"group": list(_recording_groups(c))},
    "recording_sim": lambda c: {
        "group": list(_recording_groups(c)),
        "body": _recording_bodies(c),
    },
    "recording_fit": lambda c: {
        "group": list(_recording_groups(c)),
        "body": _recording_bodies(c),
    },
    "poststroke_report": lambda c: {"group": list(_recording_groups(c))},
}


def job_keys(config: Mapping, rule: str) -> list[str]:
    """``rule``'s job keys with their wildcards replaced by the bodies and groups of ``config``."""
    out = []
    values = _WILDCARDS[rule](config) if rule in _WILDCARDS else {}
    for key in STAGES[rule].job_keys:
        names = re.findall(r"\{(\w+)\}", key)
        if not names:
            out.append(key)
            continue
        name = names[0]  # one wildcard per key
        out += [key.replace("{" + name + "}", str(v)) for v in values.get(name, [])]
    return out


def rerun_matrix(config: Mapping, rules: Iterable[str] | None = None) -> dict[str, dict[str, list[str]]]:
    """For every leaf of ``config``: ``{"params": rules whose params hold it, "structure": rules whose
    jobs or inputs it decides, "fitted": the fitted sets' rules it reruns through a fit}`` (rules in the
    order of :data:`STAGES`; ``fitted``: the :data:`FITTED_UPSTREAM` jobs of every fit whose params hold
    the leaf)."""
    names = list(rules) if rules is not None else list(STAGES)
    held = {r: (*STAGES[r].keys, *job_keys(config, r)) for r in names}
    out = {}
    for leaf in leaf_paths(config):
        params = [r for r in names if any(key_matches(k, leaf) for k in held[r])]
        out[leaf] = {
            "params": params,
            "structure": [r for r in names if any(key_matches(k, leaf) for k in STAGES[r].structure)],
            "fitted": [r for r in FITTED_TRIAL_PATH if any(r in FITTED_UPSTREAM.get(u, ()) for u in params)],
        }
    return out


def module_matrix(workflow_dir=None, rules: Iterable[str] | None = None) -> dict[str, list[str]]:
    """For every module of the package: the rules whose ``code`` param includes it."""
    names = list(rules) if rules is not None else list(STAGES)
    mods = {r: stage_modules(r, workflow_dir) for r in names}
    every = sorted(module_of(p) for p in [*SRC.rglob("*.py"), *SRC.rglob("*.c")] if "__pycache__" not in p.parts)
    return {m: [r for r in names if m in mods[r]] for m in every}


def format_matrix(config: Mapping, workflow_dir=None) -> str:
    """The rerun matrix as text (``python -m dipbalance reruns``): per config leaf the rules whose
    params hold it (and, after ``|``, those whose jobs or inputs it decides), per module the rules
    whose code digest includes it."""
    lines = [
        "# config key: rules it reruns | rules whose jobs or inputs it decides"
        " [+ the fitted sets' jobs it reruns through a fit]"
    ]
    for leaf, v in rerun_matrix(config).items():
        tail = f" | {' '.join(v['structure'])}" if v["structure"] else ""
        tail += f" + fitted sets: {' '.join(v['fitted'])}" if v["fitted"] else ""
        lines.append(f"{leaf} {' '.join(v['params']) or '-'}{tail}")
    lines.append("")
    lines.append("# module: rules whose code digest includes it")
    lines += [f"{m} {' '.join(r) or '-'}" for m, r in module_matrix(workflow_dir).items()]
    return "\n".join(lines) + "\n"
