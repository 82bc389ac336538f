"""Study definition: parameter sets from the config, and per-set identities.

Pure functions used by the workflow's ``common.smk`` (and testable without
Snakemake). A parameter set is (body model, alpha, beta, sigma_r), plus the
feedback options beyond the paper (a delay and sensory noise,
:mod:`dipbalance.core.delay`); its id is readable and derived from its values,
never from its position in a list, e.g. ``table1/alpha=1e+06_beta=0.3_sigma_r=0.9``.
The feedback options appear in the id only when they are not at their default
(``..._sigma_r=0.9_delay=0.05_sn=0.001,0.001,0.005,0.005``), so the ids (and
every artifact path) of the paper's sets are those of the paper's model.

:class:`DelayStudy` is the config's ``delay_study``: the sets of the delay and
sensory-noise study.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .delay import check_sensory, delay_samples
from .errors import ConfigError

__all__ = [
    "ConfigError",
    "PSET_COLUMNS",
    "R_MIN_EIGENVALUE",
    "r_definiteness",
    "omega_limit",
    "beta_interval",
    "PSet",
    "pset_id",
    "expand_sweeps",
    "parse_pset_id",
    "DelayStudy",
    "SENSORY_TAGS",
    "FITTED_KINDS",
    "FITTED_ID_PATTERN",
    "fitted_set_id",
    "feedback_record",
]

_ZERO4 = (0.0, 0.0, 0.0, 0.0)
#: The columns that name a parameter set in every table of sets (its id and the values of eq. 7 and eq. 3).
PSET_COLUMNS = ("pset", "body_model", "alpha", "beta", "sigma_r")
#: A cross-weighted ``R`` is accepted when the smallest eigenvalue of ``R / alpha`` exceeds this.
R_MIN_EIGENVALUE = 1e-4


def r_definiteness(beta, omega):
    """Smallest eigenvalue of ``R / alpha = [[beta, omega], [omega, 1/beta]]`` (the controller with a
    cross-weight; eq. 7 at ``omega = 0``), ``(tr - sqrt((beta - 1/beta)^2 + 4 omega^2)) / 2`` with
    ``tr = beta + 1/beta``; elementwise on arrays."""
    beta, omega = np.asarray(beta, dtype=float), np.asarray(omega, dtype=float)
    return 0.5 * (beta + 1.0 / beta - np.sqrt((beta - 1.0 / beta) ** 2 + 4.0 * omega**2))


def omega_limit(beta):
    """The edge of the valid region of omega at ``beta``: ``R / alpha`` has smallest eigenvalue above
    :data:`R_MIN_EIGENVALUE` (``eps``) exactly where ``|omega| < sqrt(1 - eps (beta + 1/beta) + eps^2)``
    (:func:`r_definiteness` ``= eps`` solved for omega: with ``t = beta + 1/beta`` and ``d = beta - 1/beta``,
    ``(t - 2 eps)^2 > d^2 + 4 omega^2`` and ``t^2 - d^2 = 4``); 0 where no cross-weight is valid;
    elementwise on arrays."""
    beta = np.asarray(beta, dtype=float)
    eps = R_MIN_EIGENVALUE
    return np.sqrt(np.maximum(1.0 - eps * (beta + 1.0 / beta) + eps**2, 0.0))


def beta_interval(omega: float) -> tuple[float, float]:
    """The open interval of beta where ``omega`` is valid (:func:`omega_limit` inverted): ``beta + 1/beta <
    T = (1 + eps^2 - omega^2) / eps``, i.e. ``beta`` between the roots ``(T -/+ sqrt(T^2 - 4)) / 2``; every
    beta for ``omega = 0`` (eq. 7), none (``(1, 1)``) where ``T <= 2``."""
    if omega == 0:
        return 0.0, math.inf
    eps = R_MIN_EIGENVALUE
    T = (1.0 + eps**2 - float(omega) ** 2) / eps
    if T <= 2.0:
        return 1.0, 1.0
    h = math.sqrt(T * T - 4.0)
    return 2.0 / (T + h), (T + h) / 2.0


#: The kinds of fitted set: the optimum of a grid fit (rule fit_grid, per body model and ``fit.confirm`` key),
#: of a human group's fit (rule group_fit), of a recording group's fit (rule recording_fit).
FITTED_KINDS = ("fit", "group", "recording")
#: A fitted set's id, ``fitted/<kind>-<name>[-<key>]`` (:func:`fitted_set_id`); never a parameter-set id,
#: which has ``/alpha=``.
FITTED_ID_PATTERN = r"fitted/(?:fit|group|recording)-[A-Za-z0-9_\-]+"


def fitted_set_id(kind: str, name: str, key: str | None = None) -> str:
    """The fixed id of a fitted set: ``fitted/fit-<body>-<key>`` (the ``key`` optimum of the grid fit of a
    body model), ``fitted/group-<group>`` (a human group's fit), ``fitted/recording-<group>`` (a recording
    group's fit). Known before any fit runs; the set's parameters are its fit's optimum, read by its gains
    job (:func:`dipbalance.pipeline.gains.fitted_gains`), and its trials are seeded by its parameter-set id."""
    if kind not in FITTED_KINDS:
        raise ValueError(f"fitted set kind {kind!r}: allowed {FITTED_KINDS}")
    sid = f"fitted/{kind}-{name}" + (f"-{key}" if key else "")
    if not re.fullmatch(FITTED_ID_PATTERN, sid):
        raise ValueError(f"fitted set {sid!r}: names may hold letters, digits, '_' and '-' only")
    return sid


#: Id tag of the sensory-noise SD per kind.
SENSORY_TAGS = {"white": "sn", "random_walk": "snrw"}


@dataclass(frozen=True)
class PSet:
    """One parameter set of the study (Table 2), with the optional feedback delay (s) and
    sensory noise (SD per sample of ``q1, q2, dq1, dq2``, ``white`` or ``random_walk``).

    ``omega`` is the cross-weight of ``R = alpha [[beta, omega], [omega, 1/beta]]`` (the post-stroke
    study's controller); a set whose ``R / alpha`` has its smallest eigenvalue <= 1e-4 is rejected.

    Zero delay, zero sensory SD and zero omega are the paper's model; such a set's id and
    :meth:`as_dict` are those of the four parameters alone.
    """

    body_model: str
    alpha: float
    beta: float
    sigma_r: float
    delay: float = 0.0
    sensory_sd: tuple = field(default=_ZERO4)
    sensory_kind: str = "white"
    omega: float = 0.0

    def __post_init__(self):
        sd = check_sensory(self.sensory_sd, self.sensory_kind, "sensory_kind", "")
        if not (math.isfinite(float(self.delay)) and float(self.delay) >= 0):
            raise ValueError(f"delay must be finite and >= 0 s, got {self.delay!r}")
        object.__setattr__(self, "sensory_sd", sd)
        object.__setattr__(self, "delay", float(self.delay))
        object.__setattr__(self, "omega", float(self.omega))
        if self.omega != 0 and not float(r_definiteness(self.beta, self.omega)) > R_MIN_EIGENVALUE:
            raise ValueError(
                f"omega={self.omega!r} with beta={self.beta!r}: R/alpha = [[beta, omega], [omega, 1/beta]] has "
                f"smallest eigenvalue {float(r_definiteness(self.beta, self.omega)):.3g} <= {R_MIN_EIGENVALUE:g}; "
                f"R must be positive definite"
            )
        if not any(sd):  # the kind of no noise is immaterial; one spelling keeps one id
            object.__setattr__(self, "sensory_kind", "white")

    @property
    def has_feedback_options(self) -> bool:
        """A delay or sensory noise (beyond the paper)."""
        return self.delay > 0 or any(self.sensory_sd)

    @property
    def id(self) -> str:
        return pset_id(
            self.body_model,
            self.alpha,
            self.beta,
            self.sigma_r,
            self.delay,
            self.sensory_sd,
            self.sensory_kind,
            self.omega,
        )

    def as_dict(self) -> dict:
        """``body_model, alpha, beta, sigma_r`` (+ ``delay, sensory_sd, sensory_kind`` when set) and ``pset``."""
        d = {"body_model": self.body_model, "alpha": self.alpha, "beta": self.beta, "sigma_r": self.sigma_r}
        if self.omega:
            d["omega"] = self.omega
        if self.has_feedback_options:
            d.update(delay=self.delay, sensory_sd=list(self.sensory_sd), sensory_kind=self.sensory_kind)
        d["pset"] = self.id
        return d


def _fmt(v: float) -> str:
    return "inf" if math.isinf(v) else format(float(v), "g")


def pset_id(
    body_model: str,
    alpha: float,
    beta: float,
    sigma_r: float,
    delay: float = 0.0,
    sensory_sd=None,
    sensory_kind: str = "white",
    omega: float = 0.0,
) -> str:
    """``{body_model}/alpha={alpha:g}_beta={beta:g}_sigma_r={sigma_r:g}``, then ``_omega={omega:g}``
    if ``omega != 0``, ``_delay={delay:g}`` if ``delay > 0`` and ``_sn={sd:g,...}`` (``_snrw=`` for a
    random walk) if any sensory SD is > 0."""
    pid = f"{body_model}/alpha={_fmt(alpha)}_beta={_fmt(beta)}_sigma_r={_fmt(sigma_r)}"
    if omega:
        pid += f"_omega={_fmt(omega)}"
    if delay and delay > 0:
        pid += f"_delay={_fmt(delay)}"
    if sensory_sd is not None and any(float(v) > 0 for v in sensory_sd):
        pid += f"_{SENSORY_TAGS[sensory_kind]}={','.join(_fmt(v) for v in sensory_sd)}"
    return pid


_ID = re.compile(
    r"(?P<body_model>[^/]+)/alpha=(?P<alpha>[^_]+)_beta=(?P<beta>[^_]+)_sigma_r=(?P<sigma_r>[^_]+)"
    r"(?:_omega=(?P<omega>[^_]+))?(?:_delay=(?P<delay>[^_]+))?(?:_(?P<tag>snrw|sn)=(?P<sd>[^_,]+,[^_,]+,[^_,]+,[^_,]+))?"
)


def parse_pset_id(pid: str) -> dict:
    """Inverse of :func:`pset_id` (values as floats): ``body_model, alpha, beta, sigma_r``, plus
    ``omega``, ``delay`` and ``sensory_sd`` / ``sensory_kind`` when the id has them."""
    m = _ID.fullmatch(pid)
    if m is None:
        raise ValueError(
            f"{pid!r} is not a parameter-set id "
            f"({{body}}/alpha=..._beta=..._sigma_r=...[_omega=...][_delay=...][_sn=q1,q2,dq1,dq2])"
        )
    out = {"body_model": m["body_model"], **{k: float(m[k]) for k in ("alpha", "beta", "sigma_r")}}
    if m["omega"] is not None:
        out["omega"] = float(m["omega"])
    if m["delay"] is not None:
        out["delay"] = float(m["delay"])
    if m["sd"] is not None:
        out["sensory_sd"] = tuple(float(v) for v in m["sd"].split(","))
        out["sensory_kind"] = {t: k for k, t in SENSORY_TAGS.items()}[m["tag"]]
    return out


def _bodies(key: str, spec, body_models: Mapping) -> list[str]:
    bodies = [spec] if isinstance(spec, str) else list(spec)
    for b in bodies:
        if b not in body_models:
            raise ConfigError(
                f"{key}: value {str(b)!r} is not a defined body model; allowed: {sorted(map(str, body_models))}"
            )
    return [str(b) for b in bodies]


def _delays(spec) -> list[float]:
    """A sweep's ``delay``: absent (0), one value or a list (s)."""
    if spec is None:
        return [0.0]
    return [float(v) for v in (spec if isinstance(spec, (list, tuple)) else [spec])]


def _sensory(spec) -> tuple[tuple, str]:
    """A sweep's ``sensory: {sd: [q1, q2, dq1, dq2], kind}`` as ``(sd, kind)``; absent: none."""
    if not spec:
        return _ZERO4, "white"
    return tuple(float(v) for v in spec["sd"]), str(spec["kind"])


def _sweep_sets(name: str, sw: Mapping, body_models: Mapping) -> list[PSet]:
    key = f"config key sweeps.{name}"
    bodies = _bodies(f"{key}.body_model", sw["body_model"], body_models)
    if "points" in sw:
        triples = [(p["alpha"], p["beta"], p["sigma_r"]) for p in sw["points"]]
    else:
        triples = list(itertools.product(sw["alpha"], sw["beta"], sw["sigma_r"]))
    sd, kind = _sensory(sw.get("sensory"))
    out, local = [], set()
    for b in bodies:
        for (a, be, s), d in itertools.product(triples, _delays(sw.get("delay"))):
            ps = PSet(b, float(a), float(be), float(s), d, sd, kind)
            if ps.id in local:
                raise ConfigError(f"{key}: parameter set {ps.id!r} is listed twice; each set may appear once per sweep")
            local.add(ps.id)
            out.append(ps)
    return out


def _keep(seen: dict, ps: PSet, key: str) -> None:
    prev = seen.get(ps.id)
    if prev is not None and prev != ps:
        raise ConfigError(
            f"{key}: values (alpha, beta, sigma_r) = ({ps.alpha!r}, {ps.beta!r}, {ps.sigma_r!r}) and "
            f"({prev.alpha!r}, {prev.beta!r}, {prev.sigma_r!r}) give the same id {ps.id!r} "
            f"(ids keep 6 significant digits); make them differ more"
        )
    seen[ps.id] = ps


def expand_sweeps(sweeps: Mapping, body_models: Mapping) -> list[PSet]:
    """Expand ``config['sweeps']`` into distinct parameter sets, in config order.

    Each sweep has ``body_model`` (a name or a list of names) and either grid
    lists ``alpha``, ``beta``, ``sigma_r`` (their Cartesian product) or
    ``points``, a list of ``{alpha, beta, sigma_r}``; optionally ``delay``
    (s, one value or a list: every set once per delay) and ``sensory``
    (``{sd: [q1, q2, dq1, dq2], kind: white | random_walk}``, for every set of
    the sweep). A set listed twice within one sweep is an error; sets shared
    by several sweeps (the best-fit set lies on every one-at-a-time sweep) are
    kept once.
    """
    seen: dict[str, PSet] = {}
    for name, sw in sweeps.items():
        for ps in _sweep_sets(name, sw, body_models):
            _keep(seen, ps, f"config key sweeps.{name}")
    return list(seen.values())


@dataclass(frozen=True)
class DelayStudy:
    """The config's ``delay_study``: one set (alpha, beta, sigma_r) per body model, every
    feedback delay combined with every sensory-noise level (none, then the configured ones).

    Attributes
    ----------
    body_models : tuple of str
    alpha, beta, sigma_r : float
        The set studied (default: the paper's best fit, 1e6, 0.3, 0.9).
    delays : tuple of float
        Feedback delays (s); the first is the reference of the sensory-noise levels.
    sensory : tuple of (sd, kind)
        Sensory-noise levels; the first is always "none" (zeros, white).
    simulate : {"margins", "cross", "none"}
        Which cells are also simulated: ``margins`` every delay without sensory
        noise and every sensory level at the first delay; ``cross`` every cell;
        ``none`` only the closed form.
    """

    body_models: tuple
    alpha: float
    beta: float
    sigma_r: float
    delays: tuple
    sensory: tuple
    simulate: str = "margins"

    @classmethod
    def from_config(cls, ds: Mapping, body_models: Mapping) -> DelayStudy:
        """From ``config['delay_study']`` validated by the schema (which fills ``set``, ``sensory`` and
        ``simulate``); body models are checked here."""
        bodies = _bodies("config key delay_study.body_models", ds["body_models"], body_models)
        st = ds["set"]
        levels = [(_ZERO4, "white")]
        for lv in ds["sensory"]:
            sd, kind = _sensory(lv)
            if any(sd) and (sd, kind) not in levels:
                levels.append((sd, kind))
        return cls(
            tuple(bodies),
            float(st["alpha"]),
            float(st["beta"]),
            float(st["sigma_r"]),
            tuple(dict.fromkeys(float(d) for d in ds["delay"])),
            tuple(levels),
            str(ds["simulate"]),
        )

    def cell(self, body: str, delay: float, level: int) -> PSet:
        sd, kind = self.sensory[level]
        return PSet(body, self.alpha, self.beta, self.sigma_r, delay, sd, kind)

    def cells(self) -> list[tuple[str, float, int, PSet]]:
        """Every ``(body model, delay, sensory level, PSet)``, body models outermost."""
        return [
            (b, d, i, self.cell(b, d, i))
            for b in self.body_models
            for d in self.delays
            for i in range(len(self.sensory))
        ]

    def is_simulated(self, delay: float, level: int) -> bool:
        if self.simulate == "cross":
            return True
        return self.simulate == "margins" and (level == 0 or delay == self.delays[0])

    def simulated(self) -> list[PSet]:
        """The sets of the cells that are simulated (see ``simulate``), each once."""
        return list(dict.fromkeys(p for _, d, i, p in self.cells() if self.is_simulated(d, i)))


def feedback_record(pset: Mapping, fs: float | None = None) -> dict:
    """The feedback options of a set as recorded in its gains JSON (``{}`` for the paper's model).

    ``delay`` (s, as configured), ``sensory_sd``, ``sensory_kind`` and ``noise_set``:
    the id of the same set without these options, whose noise seeds the trials
    (so a trial's motor noise is the same with or without them); with ``fs``,
    also ``fs``, ``delay_samples`` (:func:`~dipbalance.core.delay.delay_samples`)
    and ``delay_applied`` (``delay_samples / fs``, the delay the simulation applies).
    """
    delay, sd = float(pset.get("delay", 0.0)), [float(v) for v in pset.get("sensory_sd", [0.0] * 4)]
    if delay == 0 and not any(sd):
        return {}
    rec = {
        "delay": delay,
        "sensory_sd": sd,
        "sensory_kind": str(pset.get("sensory_kind", "white")),
        "noise_set": pset_id(pset["body_model"], pset["alpha"], pset["beta"], pset["sigma_r"]),
    }
    if fs is not None:
        d = delay_samples(delay, fs)
        rec.update(fs=float(fs), delay_samples=d, delay_applied=d / float(fs))
    return rec
