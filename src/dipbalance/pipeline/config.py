"""Config validation: the JSON schema plus the checks a schema cannot express.

:func:`check_config` is called by the workflow before any job is scheduled.
Every problem raises one :class:`~dipbalance.core.errors.ConfigError` whose message
names the key, the bad value and what is allowed.

The config is first *normalised* against the schema (:func:`normalise_config`):
numbers written as text (YAML 1.1, which Snakemake's PyYAML reads, takes ``1e6``
for a string) become numbers where the schema expects one, and omitted optional
keys get their schema defaults. The workflow uses the normalised config,
:attr:`Study.config`, for everything downstream.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import yaml

from ..core.anthropometry import mass_from_height
from ..core.bands import BAND_PASS, NO_CLOSED_FORM, RecordingSettings, SpectralSettings, band_centers, window_mask
from ..core.errors import ConfigError, RecordingError
from ..core.study import PSet, expand_sweeps
from ..io import read_human_curve, read_human_subjects
from ..recordings_io import (
    GroupFiles,
    RecordCheckCache,
    RecordSummary,
    check_columns,
    check_rates,
    check_record,
    column_names,
    entries_from_config,
    group_files,
    implausible,
    leg_kind,
    on_bad_record,
    source_from_config,
)

__all__ = [
    "Study",
    "check_config",
    "check_recordings",
    "fill_masses",
    "check_reliability",
    "load_schema",
    "normalise_config",
    "plain",
    "schema_error_message",
    "show_value",
]

_NUMBER_HINT = "write numbers like 1000 or 1.0e+6"
_INTEGER_HINT = "write whole numbers like 40 or 20210601"


@dataclass(frozen=True)
class Study:
    """The validated study.

    Attributes
    ----------
    psets : tuple of PSet
        Parameter sets in config order.
    centers : tuple of float
        Analysis band centres (Hz).
    config : dict
        The normalised config the workflow must use downstream: a new plain-Python
        dict (``dict``/``list``/``str``/``int``/``float``/``bool``/``None`` only, never
        numpy types), with numbers written as text converted (``"1e6"`` -> ``1000000.0``
        where the schema expects a number, ``"40"`` -> ``40`` where it expects an
        integer), integral floats in integer-only keys made ``int``, and every
        omitted optional key that has a schema ``default`` filled in (the whole
        ``report`` section, for instance). The input config is never modified.
    masses_from_height : dict
        ``{group: mass_kg}`` of the recording groups whose body gave a height alone, the mass filled in
        (:func:`fill_masses`).
    notices : tuple of str
        What the check left out and says so, one line each: recordings skipped (``on_bad_record: skip``) and
        files a recordings glob matched that are not records.
    """

    psets: tuple[PSet, ...]
    centers: tuple[float, ...]
    config: dict = field(default_factory=dict, compare=False, repr=False)
    notices: tuple[str, ...] = field(default=(), compare=False)
    masses_from_height: dict = field(default_factory=dict, compare=False)

    def by_id(self) -> dict[str, PSet]:
        return {p.id: p for p in self.psets}


def load_schema(path) -> dict:
    # libyaml's loader (PyYAML's wheels have it), several times faster than the pure-Python one: the schema
    # is read at every Snakemake start
    return yaml.load(Path(path).read_text(), Loader=yaml.CSafeLoader)


# ============================================================================ plain values and messages
def plain(value: Any) -> Any:
    """``value`` with numpy scalars/arrays turned into Python ones, tuples into lists and
    mappings into dicts (recursively). Uses no numpy import: numpy objects are recognised
    by their module and converted with ``.item()`` / ``.tolist()``."""
    mod = type(value).__module__ or ""
    if mod == "numpy" or mod.startswith("numpy."):
        if hasattr(value, "tolist") and getattr(value, "ndim", 0):
            return plain(value.tolist())
        if hasattr(value, "item"):
            return value.item()
    if isinstance(value, Mapping):
        return {plain(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def _dump(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, float):
        return repr(float(v))  # 0.5, 1000000.0, inf, nan
    if isinstance(v, int):
        return str(int(v))
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_dump(k) if not isinstance(k, str) else k}: {_dump(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_dump(x) for x in v) + "]"
    return repr(v)


def show_value(value: Any, limit: int = 160) -> str:
    """A config value for a message: JSON-like, never a numpy repr (``np.float64(0.5)`` -> ``0.5``),
    strings in double quotes, long values cut with ``...``."""
    text = _dump(plain(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _key(path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _suggest(word: str, candidates: Iterable[str]) -> str | None:
    """The closest candidate to ``word`` (difflib, case-insensitive), or None."""
    cands = [str(c) for c in candidates]
    lower = {c.lower(): c for c in cands}
    hit = difflib.get_close_matches(str(word).lower(), list(lower), n=1, cutoff=0.6)
    return lower[hit[0]] if hit else None


def _quote(k) -> str:
    return f"'{k}'" if isinstance(k, str) else show_value(k)


# ============================================================================ walking config and schema together
def _pointer(root: Mapping, ref: str):
    if not isinstance(ref, str) or not ref.startswith("#"):
        return None
    node: Any = root
    for part in [p for p in ref[1:].split("/") if p]:
        part = part.replace("~1", "/").replace("~0", "~")
        if isinstance(node, Mapping) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            return None
    return node


def _leaves(root: Mapping, schema, combinators=("allOf", "anyOf", "oneOf"), depth: int = 0) -> list[dict]:
    """``schema`` and every subschema that applies to the same instance: through ``$ref`` and
    the given combinators (and ``then``/``else`` when all combinators are followed)."""
    if not isinstance(schema, Mapping) or depth > 64:
        return []
    out = [schema]
    if "$ref" in schema:
        out += _leaves(root, _pointer(root, schema["$ref"]), combinators, depth + 1)
    for k in combinators:
        for sub in schema.get(k, ()) or ():
            out += _leaves(root, sub, combinators, depth + 1)
    if "oneOf" in combinators:
        for k in ("then", "else"):
            out += _leaves(root, schema.get(k), combinators, depth + 1)
    return out


def _types(schema: Mapping) -> set[str]:
    t = schema.get("type")
    return {t} if isinstance(t, str) else set(t or ())


def _admits(schema: Mapping, jtype: str) -> bool:
    """False only if the schema declares a type that excludes ``jtype``."""
    t = _types(schema)
    return not t or jtype in t or (jtype == "integer" and "number" in t)


def _property_schemas(leaves: list[dict], key) -> list:
    out = []
    for s in leaves:
        if not _admits(s, "object"):
            continue
        matched = False
        props = s.get("properties") or {}
        if key in props:
            out.append(props[key])
            matched = True
        for pat, sub in (s.get("patternProperties") or {}).items():
            if re.search(pat, str(key)):
                out.append(sub)
                matched = True
        if not matched and isinstance(s.get("additionalProperties"), Mapping):
            out.append(s["additionalProperties"])
    return out


def _item_schemas(leaves: list[dict], i: int) -> list:
    out = []
    for s in leaves:
        if not _admits(s, "array"):
            continue
        prefix = s.get("prefixItems") or []
        if i < len(prefix):
            out.append(prefix[i])
        elif isinstance(s.get("items"), Mapping):
            out.append(s["items"])
    return out


_INT_TEXT = re.compile(r"^\s*[+-]?\d+(?:_\d+)*\s*$")


def _parse_number(text: str):
    """int for an integer literal, float for any other text that reads as a finite or
    infinite float ("1e6", "1E-4", "1.0e6", "inf", ".inf"); None otherwise (and for NaN)."""
    s = text.strip()
    if _INT_TEXT.match(s):
        return int(s)
    if s.lower() in (".inf", "+.inf", "-.inf"):
        s = s.replace(".", "")
    try:
        x = float(s)
    except ValueError:
        return None
    return None if math.isnan(x) else x


def _coerce(value, schemas: list, root: Mapping):
    value = plain(value) if not isinstance(value, (Mapping, list, tuple)) else value
    leaves = [leaf for s in schemas for leaf in _leaves(root, s)]
    if isinstance(value, Mapping):
        return {plain(k): _coerce(v, _property_schemas(leaves, k), root) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_coerce(v, _item_schemas(leaves, i), root) for i, v in enumerate(value)]
    if value is None or isinstance(value, bool):
        return value
    types = set().union(*(_types(s) for s in leaves)) if leaves else set()
    numeric = types & {"number", "integer"}
    if isinstance(value, str):
        if (
            not numeric
            or "string" in types
            or any(value in (s.get("enum") or ()) or ("const" in s and s["const"] == value) for s in leaves)
        ):
            return value
        num = _parse_number(value)
        if num is None:
            return value
        value = num
    if isinstance(value, float) and numeric == {"integer"} and math.isfinite(value) and value.is_integer():
        return int(value)
    return value


def _fill_defaults(value, schemas: list, root: Mapping) -> None:
    """Fill omitted properties that have a schema ``default`` (in place; follows ``$ref`` and
    ``allOf`` only, so that no default of an alternative that does not apply is added). A key
    given as null (``report:`` with every line below it commented out) counts as omitted when
    its schema has a default and does not allow null."""
    leaves = [leaf for s in schemas for leaf in _leaves(root, s, ("allOf",))]
    if isinstance(value, list):
        for i, v in enumerate(value):
            _fill_defaults(v, _item_schemas(leaves, i), root)
        return
    if not isinstance(value, dict):
        return
    for s in leaves:
        if not _admits(s, "object"):
            continue
        for k, sub in (s.get("properties") or {}).items():
            if not (isinstance(sub, Mapping) and "default" in sub):
                continue
            if k not in value or (value[k] is None and sub["default"] is not None and not _admits_null(root, sub)):
                value[k] = copy.deepcopy(sub["default"])
    for k, v in value.items():
        _fill_defaults(v, _property_schemas(leaves, k), root)


def _admits_null(root: Mapping, schema: Mapping) -> bool:
    leaves = _leaves(root, schema)
    return any("null" in _types(s) or None in (s.get("enum") or ()) for s in leaves)


def normalise_config(config, schema: Mapping) -> dict:
    """A new plain-Python config: numbers written as text converted where the schema expects a
    number (type ``number``/``integer``, also inside arrays, ``oneOf``/``anyOf``/``allOf``,
    ``$ref``, ``additionalProperties`` and ``patternProperties``), integral floats in integer-only
    keys made ``int``, numpy values made Python, and omitted keys with a schema ``default``
    filled in. Text that is not a number is left as it is (schema validation then names it)."""
    out = _coerce(config, [schema], schema)
    _fill_defaults(out, [schema], schema)
    return out


# ============================================================================ schema errors
def _what(err) -> str:
    """What is allowed, for a jsonschema error of a simple keyword."""
    v, vv = err.validator, err.validator_value
    if v == "minimum":
        return f"must be >= {show_value(vv)}"
    if v == "exclusiveMinimum":
        return f"must be > {show_value(vv)}"
    if v == "maximum":
        return f"must be <= {show_value(vv)}"
    if v == "exclusiveMaximum":
        return f"must be < {show_value(vv)}"
    if v == "enum":
        hint = ""
        if isinstance(err.instance, str):
            s = _suggest(err.instance, [x for x in vv if isinstance(x, str)])
            hint = f" — did you mean {show_value(s)}?" if s else ""
        return f"must be one of {', '.join(show_value(x) for x in vv)}{hint}"
    if v == "const":
        return f"must be {show_value(vv)}"
    if v == "minItems":
        return f"needs at least {vv} item{'s' if vv != 1 else ''}"
    if v == "maxItems":
        return f"may have at most {vv} item{'s' if vv != 1 else ''}"
    if v == "minProperties":
        return f"needs at least {vv} entr{'ies' if vv != 1 else 'y'}"
    if v == "minLength":
        return "must not be empty" if vv == 1 else f"needs at least {vv} characters"
    if v == "uniqueItems" and isinstance(err.instance, list):
        seen, dup = [], None
        for x in err.instance:
            if x in seen:
                dup = x
                break
            seen.append(x)
        return f"values must be distinct ({show_value(dup)} appears more than once)"
    if v == "type":
        names = {
            "number": "a number",
            "integer": "an integer",
            "string": "a string (text)",
            "array": "a list",
            "object": "a mapping of keys to values",
            "boolean": "true or false",
            "null": "null",
        }
        ts = [vv] if isinstance(vv, str) else list(vv)
        return "must be " + " or ".join(names.get(t, t) for t in ts)
    return err.message


def _not_a_number(key: str, instance, types: set[str]) -> str | None:
    """The message for text (or a non-integral number) where a number is expected, else None."""
    if isinstance(instance, bool) or not types & {"number", "integer"}:
        return None
    if isinstance(instance, str):
        if "number" in types:
            return f"config key {key}: value {show_value(instance)} is not a number; {_NUMBER_HINT}"
        return f"config key {key}: value {show_value(instance)} is not an integer; {_INTEGER_HINT}"
    if isinstance(instance, float) and types == {"integer"}:
        return f"config key {key}: value {show_value(instance)} is not an integer; {_INTEGER_HINT}"
    return None


def _unknown_keys_message(err) -> str:
    key = _key(err.absolute_path)
    allowed = [str(k) for k in (err.schema.get("properties") or {})]
    inst = err.instance if isinstance(err.instance, Mapping) else {}
    extra = [
        k
        for k in inst
        if k not in allowed and not any(re.search(p, str(k)) for p in (err.schema.get("patternProperties") or {}))
    ]
    missing = [k for k in allowed if k not in inst]
    parts = []
    for k in extra:
        s = _suggest(k, missing) or _suggest(k, allowed)
        parts.append((_quote(k), s))
    if len(parts) == 1 and parts[0][1]:
        return f"config key {key}: unknown key {parts[0][0]} — did you mean '{parts[0][1]}'?"
    names = ", ".join(f"{q} (did you mean '{s}'?)" if s else q for q, s in parts)
    return (
        f"config key {key}: unknown key{'s' if len(parts) != 1 else ''} {names}; "
        f"allowed keys: {', '.join(allowed) or '(none)'}"
    )


def _branch_errors(err) -> list | None:
    """The errors of the one ``oneOf``/``anyOf`` alternative whose type fits the instance, or None."""
    by_branch: dict[int, list] = {}
    for e in err.context:
        by_branch.setdefault(e.relative_schema_path[0], []).append(e)
    # an alternative with a type error at the instance itself (also one reached through $ref) is
    # another shape of value, not what the user meant
    fitting = {
        b: es for b, es in by_branch.items() if not any(e.validator == "type" and not e.relative_path for e in es)
    }
    if len(fitting) == 1:
        return next(iter(fitting.values()))
    return None


def _select(errors) -> Any:
    """The error to report: an unknown key first (it explains the "missing key" errors it
    causes), otherwise jsonschema's most relevant error."""
    errors = list(errors)
    unknown = [e for e in errors if e.validator == "additionalProperties" and e.validator_value is False]
    if unknown:
        return min(unknown, key=lambda e: (len(e.absolute_path), _sortable(e.absolute_path)))

    def rank(e):  # jsonschema's relevance, with paths made comparable (YAML allows non-text keys)
        r = jsonschema.exceptions.relevance(e)
        return (r[0], _sortable(r[1]), *r[2:])

    return max(errors, key=rank)


def _sortable(path) -> list:
    return [(0, p, "") if isinstance(p, int) else (1, 0, str(p)) for p in path]


def schema_error_message(err) -> str:
    """One line for a jsonschema ``ValidationError``: key, value, what is allowed."""
    key = _key(err.absolute_path)
    if err.validator == "additionalProperties" and err.validator_value is False:
        return _unknown_keys_message(err)
    if err.validator == "required":
        inst = err.instance if isinstance(err.instance, Mapping) else {}
        missing = [k for k in err.validator_value if k not in inst]
        return (
            f"config key {key}: missing required key{'s' if len(missing) != 1 else ''} "
            f"{', '.join(_quote(k) for k in missing)}"
        )
    if err.validator == "dependentRequired":  # a section the paper's sets need (sweeps present), as "required"
        inst = err.instance if isinstance(err.instance, Mapping) else {}
        need = (d for k, deps in err.validator_value.items() if k in inst for d in deps if d not in inst)
        missing = list(dict.fromkeys(need))
        return (
            f"config key {key}: missing required key{'s' if len(missing) != 1 else ''} "
            f"{', '.join(_quote(k) for k in missing)}"
        )
    if err.validator == "anyOf" and err.context and all(e.validator == "required" for e in err.context):
        keys = [k for e in err.context for k in e.validator_value]
        return f"config key {key}: missing required key {' or '.join(_quote(k) for k in keys)} (a study needs one)"
    if err.validator in ("oneOf", "anyOf"):
        inner = _branch_errors(err) if err.context else None
        if inner:
            return schema_error_message(_select(inner))
        if err.context:
            types = {
                e.validator_value
                for e in err.context
                if e.validator == "type" and not e.relative_path and isinstance(e.validator_value, str)
            }
            msg = _not_a_number(key, err.instance, types)
            if msg:
                return msg
        desc = err.schema.get("description")
        return (
            f"config key {key}: value {show_value(err.instance)} is not allowed: "
            f"{desc or 'it matches none of the allowed forms (see config/README.md)'}"
        )
    if err.validator == "type":
        vv = err.validator_value
        msg = _not_a_number(key, err.instance, {vv} if isinstance(vv, str) else set(vv))
        if msg:
            return msg
    return f"config key {key}: value {show_value(err.instance)} is not allowed: {_what(err)}"


# ============================================================================ the check
def _check_fit_grids(fit: Mapping, prefix: str = "fit") -> None:
    for name in ("beta", "sigma_r"):
        spec = fit.get(name)
        if not isinstance(spec, Mapping):
            continue
        lo, hi, n = spec["min"], spec["max"], spec["n"]
        if not (lo < hi and math.isfinite(hi)):
            raise ConfigError(
                f"config key {prefix}.{name}: value {show_value(spec)} has min = {show_value(lo)} "
                f"and max = {show_value(hi)}; need finite 0 < min < max "
                f"(n = {show_value(n)} log-spaced values from min to max)"
            )


def _inherit_grids(config: dict) -> None:
    """``fit.groups`` and ``delay_study.refit`` default to the grids of ``fit`` (``beta``, ``sigma_r``):
    filled in here, the one place, so that every stage reads them directly."""
    for sect in (config["fit"].setdefault("groups", {}), (config.get("delay_study") or {}).get("refit")):
        if sect is not None:
            for name in ("beta", "sigma_r"):
                sect.setdefault(name, copy.deepcopy(config["fit"][name]))


def _check_report(config: Mapping) -> None:
    base = config["simulation"]["base_seed"]
    for i, s in enumerate(config["report"]["replicate_seeds"]):
        if s == base:
            raise ConfigError(
                f"config key report.replicate_seeds[{i}]: value {show_value(s)} is "
                f"simulation.base_seed; replicate seeds must differ from it (the study itself "
                f"is simulated under base_seed)"
            )


def _check_delays(key: str, delays, duration: float) -> None:
    for i, d in enumerate(delays if isinstance(delays, list) else [delays]):
        if d >= duration:
            where = f"{key}[{i}]" if isinstance(delays, list) else key
            raise ConfigError(
                f"config key {where}: value {show_value(d)} s is not shorter than a trial "
                f"(simulation.duration = {show_value(duration)} s); give a feedback delay in seconds"
            )


def _check_feedback(config: Mapping) -> None:
    """The feedback delays and sensory noise beyond the paper: sweeps' ``delay`` and ``delay_study``."""
    duration = config["simulation"]["duration"]
    for name, sw in config["sweeps"].items():
        if "delay" in sw:
            _check_delays(f"sweeps.{name}.delay", sw["delay"], duration)
    ds = config.get("delay_study")
    if not ds:
        return
    for i, b in enumerate(ds["body_models"]):
        if b not in config["body_models"]:
            raise _body_model_error(f"delay_study.body_models[{i}]", b, config["body_models"])
    _check_delays("delay_study.delay", ds["delay"], duration)
    _check_fit_grids(ds["refit"], "delay_study.refit")


def _body_model_error(key: str, name, bodies: Mapping) -> ConfigError:
    s = _suggest(name, bodies) if isinstance(name, str) else None
    hint = f" — did you mean '{s}'?" if s else ""
    return ConfigError(
        f"config key {key}: value {show_value(name)} is not a defined body model; "
        f"allowed: {', '.join(sorted(map(str, bodies)))}{hint}"
    )


def _check_bands(sim: Mapping, an: Mapping) -> np.ndarray:
    """Band layout: edges inside (0, fs/2), at least 4 cycles of the lowest edge per record. Returns the centres."""
    fs = sim["fs"]
    if an["f_max"] < an["f_min"]:
        raise ConfigError(
            f"config key analysis.f_max: value {show_value(an['f_max'])} is below analysis.f_min "
            f"= {show_value(an['f_min'])}; need f_min <= f_max"
        )
    lo_edge = an["f_min"] - an["bandwidth"] / 2
    hi_edge = an["f_max"] + an["bandwidth"] / 2
    if lo_edge <= 0:
        raise ConfigError(
            f"config key analysis.f_min: value {show_value(an['f_min'])} puts the lowest band edge "
            f"at {lo_edge:g} Hz; band edges must be > 0 (f_min > bandwidth/2 = "
            f"{an['bandwidth'] / 2:g})"
        )
    if hi_edge >= fs / 2:
        raise ConfigError(
            f"config key analysis.f_max: value {show_value(an['f_max'])} puts the highest band edge "
            f"at {hi_edge:g} Hz; band edges must be < fs/2 = {fs / 2:g} Hz"
        )
    min_dur = 4.0 / lo_edge
    if sim["duration"] < min_dur:
        raise ConfigError(
            f"config key simulation.duration: value {show_value(sim['duration'])} s is too short "
            f"for the lowest band (edge {lo_edge:g} Hz); at least 4 cycles, {min_dur:g} s, "
            f"are required"
        )
    if sim["duration"] * fs < 10:
        raise ConfigError(
            f"config key simulation.duration: value {show_value(sim['duration'])} s gives fewer "
            f"than 10 samples at fs = {show_value(fs)} Hz"
        )
    sp = an["spectral"]
    if sp and sp["f_max"] <= sp["f_min"]:
        raise ConfigError(
            f"config key analysis.spectral.f_max: value {show_value(sp['f_max'])} is not above "
            f"analysis.spectral.f_min = {show_value(sp['f_min'])}"
        )
    if sp and sp["window_s"] > sim["duration"]:
        raise ConfigError(
            f"config key analysis.spectral.window_s: value {show_value(sp['window_s'])} s is longer "
            f"than a trial (simulation.duration = {show_value(sim['duration'])} s)"
        )
    return band_centers(an["f_min"], an["f_max"], an["f_step"])


def _check_windows(comp: Mapping, centers) -> None:
    """Comparison windows: ordered, each containing at least 2 band centres."""
    for name in ("low_window", "high_window"):
        lo, hi = comp[name]
        if not lo < hi:
            raise ConfigError(
                f"config key comparison.{name}: value {show_value([lo, hi])} is empty; need "
                f"[low, high] with low < high (Hz)"
            )
        nb = int(window_mask(centers, lo, hi).sum())
        if nb < 2:
            raise ConfigError(
                f"config key comparison.{name}: value {show_value([lo, hi])} contains {nb} band "
                f"centre(s) of {centers[0]:g} ... {centers[-1]:g} Hz; at least 2 are needed for "
                f"a CI"
            )


def human_groups(config: Mapping, base_dir: Path, centers) -> dict:
    """The ``human_data`` groups, checked (files, estimator, body model, frequency axis), as a mapping.

    A single path is the group named after the file's stem, estimator ``bpf_pca`` (the filter method of
    eqs. 9-10), body model ``figures.body_model``. Also sets ``comparison.human_group`` when it is omitted
    (the only group, or ``boehm2019_young``) and checks that it names a ``bpf_pca`` group.
    """
    hd = config["human_data"]
    if isinstance(hd, str):
        hd = {
            Path(hd).stem: {
                "file": hd,
                "estimator": "bpf_pca",
                "body_model": config["figures"]["body_model"],
                "source": f"{hd} (see the header of the file)",
            }
        }
    bins = SpectralSettings.from_config(config["analysis"]["spectral"]).bins()
    for name, g in hd.items():
        key = f"human_data.{name}"
        if g["body_model"] not in config["body_models"]:
            raise _body_model_error(f"{key}.body_model", g["body_model"], config["body_models"])
        _check_group_estimator(key, g["estimator"], config["analysis"]["spectral"]["estimator"])
        freqs, what = (centers, "bands") if g["estimator"] in BAND_PASS else (bins, "spectral bins")
        for part in ("file", "subjects"):
            if part in g:
                _check_human_file(f"{key}.{part}", base_dir / g[part], freqs, part == "subjects", what)
    comp = config["comparison"]
    chosen = comp.get("human_group") or (next(iter(hd)) if len(hd) == 1 else "boehm2019_young")
    if chosen not in hd or hd[chosen]["estimator"] != "bpf_pca":
        allowed = sorted(n for n, g in hd.items() if g["estimator"] == "bpf_pca")
        raise ConfigError(
            f"config key comparison.human_group: value {show_value(chosen)} is not a human_data "
            f"group made with estimator bpf_pca (the filter method of eqs. 9-10); allowed: {allowed}"
        )
    comp["human_group"] = chosen
    return hd


def _no_closed_form(key: str, estimator: str, what: str) -> ConfigError:
    return ConfigError(
        f"config key {key}: value {show_value(estimator)} has no closed form in this model, which {what} needs "
        f"({NO_CLOSED_FORM[estimator]})"
    )


def _check_closed_forms(config: Mapping) -> None:
    """The estimators the workflow compares with their closed form have one (:data:`NO_CLOSED_FORM`):
    ``analysis.spectral.estimator`` (rule estimator_bias) and ``recordings.estimator.estimator`` (the fits)."""
    keys = []
    if "analysis" in config:
        keys.append(("analysis.spectral.estimator", config["analysis"]["spectral"]["estimator"], "rule estimator_bias"))
    if config.get("recordings"):
        est = config["recordings"]["estimator"]["estimator"]
        keys.append(("recordings.estimator.estimator", est, "every recording group's fit"))
    for key, value, what in keys:
        if value in NO_CLOSED_FORM:
            raise _no_closed_form(key, value, what)


def _check_group_estimator(key: str, estimator: str, spectral_estimator: str) -> None:
    """A human group's estimator: one with a closed form (its fit), and the one the study's simulated sets are
    analysed with (its fitted set's confirmation: rule ip's ``bpf_pca``, or ``analysis.spectral.estimator``)."""
    if estimator in NO_CLOSED_FORM:
        raise _no_closed_form(f"{key}.estimator", estimator, "the group's fit")
    if estimator not in ("bpf_pca", spectral_estimator):
        raise ConfigError(
            f"config key {key}.estimator: value {show_value(estimator)} is not an estimator the study's simulated "
            f"sets are analysed with, which the group's fitted set needs; allowed: 'bpf_pca' (rule ip, eqs. 9-10) "
            f"or analysis.spectral.estimator = {show_value(spectral_estimator)}"
        )


def _check_human_file(key: str, path: Path, freqs, subjects: bool = False, what: str = "bands") -> None:
    if not path.is_file():
        raise ConfigError(
            f"config key {key}: file {show_value(str(path))} does not exist; give a CSV with columns "
            f"{'subject, trial, ' if subjects else ''}f_center_hz (or f_hz), ip_ratio, one row per "
            f"analysis frequency"
        )
    if subjects:
        read_human_subjects(path, freqs, as_frame=False, key=key)
    else:
        read_human_curve(path, freqs, what, key=key)


def _group_files(key: str, g: Mapping, base_dir: Path) -> GroupFiles:
    """A recording group's files; a manifest, glob or heights problem, or a record that does not exist, is the
    group's error."""
    try:
        files = group_files(g["files"], base_dir)
    except RecordingError as e:  # a glob is a config value, named by its key; a file is named as a file
        glob = str(e).startswith("recordings glob ")
        raise ConfigError(f"config key {key}.files.glob: {e}" if glob else str(e)) from None
    for e in files.entries:
        if not Path(e.path).is_file():
            raise ConfigError(f"recording {e.path}: does not exist (subject {e.subject!r})")
    return files


def _record_problem(g: Mapping, entry, settings: RecordingSettings, cache) -> tuple[str, str, RecordSummary | None]:
    """``(key, problem, summary)`` of one record: the config key a problem is under (``columns`` for a missing
    column) and the problem, or ``""`` and what the check found: a missing column from the header alone, then the
    full check (:func:`~dipbalance.recordings_io.check_record`) and the length the band-pass estimator needs."""
    want = [g["time"], *(c[k] for c in g["columns"].values() for k in ("fap", "fvert", "cop") if k in c)]
    if g["format"] != "c3d":
        try:
            found = column_names(entry.path, g["format"])
        except RecordingError as err:
            return "files", str(err), None
        try:
            check_columns(entry.path, g["format"], want, found)
        except RecordingError as err:
            return "columns", str(err), None
    try:
        summary = check_record(entry, source_from_config(g["format"], g["columns"], g["time"]), cache)
    except RecordingError as err:
        return "files", str(err), None
    try:
        if settings.estimator in BAND_PASS:
            settings.check_length(summary.n, summary.fs)
    except RecordingError as err:
        return "files", f"recording {entry.path}: {err}", None
    return "files", "", summary


def _check_recording_files(name: str, g: Mapping, base_dir: Path, settings: RecordingSettings, cache) -> list[str]:
    """Every record of the recording group ``name`` exists and passes the record checks before any job runs; a
    bad record is the group's error, or with ``on_bad_record: skip`` a notice (the record is left out). Returns
    the notices: the skipped records, and the files the group's glob matched that are not records."""
    key = f"recordings.groups.{name}"
    files = _group_files(key, g, base_dir)
    notices = []
    if files.ignored:
        listed = "; ".join(f"{f} ({why})" for f, why in files.ignored)
        notices.append(f"recordings group {name!r}: not records, left out: {listed}")
    good, bad = [], []
    for e in files.entries:
        sub, problem, summary = _record_problem(g, e, settings, cache)
        if problem:
            bad.append((sub, problem))
        else:
            good.append(summary)
    if bad and g["on_bad_record"] == "error":  # a bad file is named as a file (its problem begins with it)
        _, problem = bad[0]
        raise ConfigError(f"{problem} (on_bad_record: skip leaves such a record out)")
    if not good:
        raise ConfigError(
            f"config key {key}.files: every record of the group is bad ({len(bad)}); the first: {bad[0][1]}"
        )
    notices += [f"recordings group {name!r}: left out (on_bad_record: skip): {problem}" for _, problem in bad]
    try:
        check_rates(name, good)
    except RecordingError as err:
        raise ConfigError(f"config key {key}.files: {err}") from None
    return notices


def _check_body(key: str, body) -> None:
    """A group's own ``{mass_kg, height_m}``: a person's mass in kg and height in metres."""
    if isinstance(body, Mapping):
        for kind, name in (("mass", "mass_kg"), ("height", "height_m")):
            why = implausible(kind, body[name])
            if why:
                raise ConfigError(f"config key {key}.body.{name}: value {show_value(body[name])} {why}")


def _check_column_keys(key: str, g: Mapping) -> None:
    """Each leg's ``columns`` entry has the keys its group's ``format`` reads (the schema allows both kinds): the
    fields of :func:`~dipbalance.recordings_io.leg_kind`, those without a default required."""
    kind = fields(leg_kind(g["format"]))
    need = [f.name for f in kind if f.default is MISSING]
    may = [f.name for f in kind if f.default is not MISSING]
    for leg, spec in g["columns"].items():
        missing, extra = [k for k in need if k not in spec], sorted(set(spec) - set(need) - set(may))
        if missing or extra:
            raise ConfigError(
                f"config key {key}.columns.{leg}: keys {sorted(spec)} do not fit format {g['format']!r}; allowed: "
                f"{list(need)} (required){f' and {list(may)}' if may else ''}"
            )


def fill_masses(rec: dict) -> dict[str, float]:
    """A recording group's body given by its height alone gets the mass of ``recordings.mass_bmi``
    (:func:`~dipbalance.core.anthropometry.mass_from_height`), in place; returns ``{group: mass_kg}`` of those."""
    filled = {}
    for name, g in rec["groups"].items():
        body = g["body"]
        if isinstance(body, dict) and "mass_kg" not in body:
            body["mass_kg"] = filled[name] = mass_from_height(body["height_m"], rec["mass_bmi"])
    return filled


def check_recordings(rec: Mapping, bodies: Mapping, base_dir: Path, cache: RecordCheckCache | None = None) -> list[str]:
    """The ``recordings`` section: estimator settings, ascending fit grids, groups named by the comparisons,
    body models and plausible body masses and heights, and every record of every group before any job runs (it
    exists, its columns, samples, time, vertical forces, length and height:
    :func:`~dipbalance.recordings_io.check_record`, through ``cache``), under the group's ``on_bad_record`` (or the
    section's). Returns the notices (records skipped, files that are not records)."""
    try:
        settings = RecordingSettings.from_config(rec["estimator"])
    except ValueError as e:
        raise ConfigError(f"config key {str(e).replace('recordings.', 'recordings.estimator.', 1)}") from None
    for name in ("beta", "sigma_r", "omega"):
        v = rec["fit"][name]
        if any(b <= a for a, b in zip(v, v[1:])):
            raise ConfigError(
                f"config key recordings.fit.{name}: value {show_value(v)} is not strictly increasing; "
                "give the grid values in increasing order"
            )
    groups = rec["groups"]
    cmp = rec["comparison"]
    for key, names in (("paired", cmp["paired"] or []), ("reference", [cmp["reference"]] if cmp["reference"] else [])):
        for n in names:
            if n not in groups:
                raise ConfigError(
                    f"config key recordings.comparison.{key}: value {show_value(n)} is not a recordings group; "
                    f"allowed: {', '.join(groups)} (or null for no such comparison)"
                )
    notices = []
    cache = cache if cache is not None else RecordCheckCache()
    for name, g in groups.items():
        key = f"recordings.groups.{name}"
        if isinstance(g["body"], str) and g["body"] not in bodies:
            raise _body_model_error(f"{key}.body", g["body"], bodies)
        _check_body(key, g["body"])
        _check_column_keys(key, g)
        policy = {"on_bad_record": on_bad_record(g, rec["on_bad_record"])}
        notices += _check_recording_files(name, {**g, **policy}, base_dir, settings, cache)
    return notices


def check_reliability(rec: Mapping, base_dir: Path) -> None:
    """``recordings.reliability`` (when enabled): its group is a recordings group with at least 2 subjects that
    have every one of the group's trials, and at least 2 trials."""
    rel = rec["reliability"]
    if not rel["enabled"]:
        return
    groups, name = rec["groups"], rel["group"]
    if name not in groups:
        raise ConfigError(
            f"config key recordings.reliability.group: value {show_value(name)} is not a recordings group; "
            f"allowed: {', '.join(groups)} (or recordings.reliability.enabled: false for no reliability study)"
        )
    entries = entries_from_config(groups[name]["files"], base_dir)
    trials = sorted({str(e.trial) for e in entries})
    by_subject: dict = {}
    for e in entries:
        by_subject.setdefault(e.subject, set()).add(str(e.trial))
    complete = [s for s, t in by_subject.items() if t == set(trials)]
    if len(trials) < 2 or len(complete) < 2:
        raise ConfigError(
            f"config key recordings.reliability.group: group {show_value(name)} has {len(complete)} subjects with "
            f"every one of its trials ({', '.join(trials)}); allowed: a group with at least 2 subjects with 2 or "
            "more trials each"
        )


def _check_paper(config: dict, base_dir: Path) -> tuple[list, np.ndarray]:
    """The sections of the paper's study (present together with ``sweeps``): band layout, comparison windows, body
    models named, fit grids, replicate seeds, feedback delays, the sets and the human-data files; returns the sets
    and the band centres. ``config`` gets the inherited fit grids and the checked human groups."""
    centers = _check_bands(config["simulation"], config["analysis"])
    _check_windows(config["comparison"], centers)
    bodies = config["body_models"]
    for key in ("figures.body_model", "appendix1.body_model"):
        sect, sub = key.split(".")
        if config[sect][sub] not in bodies:
            raise _body_model_error(key, config[sect][sub], bodies)
    for i, b in enumerate(config["fit"]["body_models"]):
        if b not in bodies:
            raise _body_model_error(f"fit.body_models[{i}]", b, bodies)
    _inherit_grids(config)
    _check_fit_grids(config["fit"])
    _check_fit_grids(config["fit"]["groups"], "fit.groups")
    _check_report(config)
    _check_feedback(config)
    psets = expand_sweeps(config["sweeps"], bodies)
    _check_closed_forms(config)
    config["human_data"] = human_groups(config, base_dir, centers)
    return psets, centers


def check_config(config: Mapping, schema_path, base_dir=".", record_cache: RecordCheckCache | None = None) -> Study:
    """Validate ``config`` and return the :class:`Study` it defines.

    ``config`` is not modified; :attr:`Study.config` is the normalised config
    (numbers written as text converted, schema defaults filled in; see
    :func:`normalise_config`) that the workflow must use downstream.

    Raises
    ------
    ConfigError
        On the first problem found: schema violations (unknown keys, reported
        with the closest allowed key, before the missing keys they cause; text
        where a number is expected; wrong types; alpha <= 0, beta <= 0,
        sigma_r < 0, sigma2 <= 0, trials < 2, fs or duration <= 0; fit grids
        with n < 1 or values <= 0; report.bootstrap < 100, report.stability
        outside (0.5, 1), repeated replicate seeds), then band layout (edges
        must lie in (0, fs/2); the record must hold at least 4 cycles of the
        lowest band edge), comparison windows (ordered, each containing >= 2
        bands), unknown body models, fit grids with min >= max, replicate seeds
        equal to simulation.base_seed, duplicate sets, the human-data file, and
        the recordings (:func:`check_recordings`; ``record_cache``, a
        :class:`~dipbalance.recordings_io.RecordCheckCache`, keeps what each
        record's check found between starts).
    """
    schema = load_schema(schema_path)
    config = normalise_config(config, schema)
    validator = jsonschema.Draft202012Validator(schema)
    errors = list(validator.iter_errors(config))
    if errors:
        raise ConfigError(schema_error_message(_select(errors)))

    psets, centers = _check_paper(config, Path(base_dir)) if "sweeps" in config else ([], [])
    if "sweeps" not in config:
        _check_closed_forms(config)
    notices, masses = [], {}
    if config.get("recordings"):
        masses = fill_masses(config["recordings"])
        notices = check_recordings(config["recordings"], config.get("body_models", {}), Path(base_dir), record_cache)
        check_reliability(config["recordings"], Path(base_dir))
    return Study(tuple(psets), tuple(float(c) for c in centers), config, tuple(notices), masses)
