"""Every result of ``make bench``, typed: one frozen dataclass per part, their goals, the printed table.

:class:`BenchResult` holds the parts a run measured (None for those it skipped); :func:`as_json` is what
``results/bench.json`` holds (``dataclasses.asdict`` and each goal's verdict), :func:`print_table` what the
terminal shows. A field's goal is its ``goal`` metadata (:func:`goal`); a unit follows from its name's
ending (:func:`unit`). The docstring of ``bench/run.py`` says how each measure is taken.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "BenchResult",
    "Floors",
    "Goal",
    "Meta",
    "Micro",
    "Ratios",
    "Speedup",
    "StudyMeasures",
    "VariantMeasures",
    "as_json",
    "goal",
    "print_table",
    "unit",
]


@dataclass(frozen=True)
class Goal:
    """A measure's goal: at most ``at_most`` (with a stricter ``aim``), or at least ``at_least``."""

    at_most: float | None = None
    at_least: float | None = None
    aim: float | None = None

    def met(self, v: float) -> bool:
        return (self.at_most is None or v <= self.at_most) and (self.at_least is None or v >= self.at_least)

    def text(self, u: str) -> str:
        num = "{:,}".format if isinstance(self.at_most, int) else "{:g}".format
        if self.at_least is not None:
            return f"≥ {num(self.at_least)}{u}"
        return f"≤ {num(self.at_most)}{u}" + (f", aim {num(self.aim)}{u}" if self.aim is not None else "")

    def verdict(self, v: float) -> str:
        if not self.met(v):
            return "NO"
        return "yes" if self.aim is None else ("yes (aim met)" if v <= self.aim else "yes (aim not met)")


def goal(**kw) -> Any:
    """A float field with a :class:`Goal` (``at_most=``, ``at_least=``, ``aim=``)."""
    return field(metadata={"goal": Goal(**kw)})


@dataclass(frozen=True)
class Meta:
    """The sitting: when, which study (and the arguments every Snakemake run of it gets), the options, the
    machine."""

    measured_at: str
    study: str
    study_args: tuple[str, ...]
    quick: bool
    floors_only: bool
    speedup_rounds: int
    cpus: int
    load_avg_1min_at_start: float
    python: str
    platform: str
    snakemake: str


@dataclass(frozen=True)
class Micro:
    """In-process measures (no Snakemake)."""

    kernel: str
    sim_per_trial_s: float = goal(at_most=0.05)
    analysis_per_trial_s: float = goal(at_most=0.05)
    analysis_per_trial_2_threads_s: float
    trial_job_wall_s: float
    bytes_per_trial: int = goal(at_most=3_000_000)
    recordings_78_s: float = goal(at_most=10.0)
    recordings_78_six_definitions_s: float = goal(at_most=10.0)
    recordings_fit_grid_per_group_s: float = goal(at_most=20.0)
    cli_ip_help_s: float
    import_numpy_scipy_signal_s: float
    ratio_cli_start_to_numpy_scipy: float = goal(at_most=2.0)


@dataclass(frozen=True)
class StudyMeasures:
    """The study from an empty ``results/`` on ``--cores 2`` (traced: ``--warm-trace``), and its no-op."""

    full_study_s: float
    full_study_cpu_s: float
    full_study_snakemake_cpu_s: float | None
    full_study_jobs: int
    full_study_jobs_by_rule: dict[str, int]
    full_study_trials: int
    full_study_utilisation: float = goal(at_least=0.90)
    full_study_steal_share: float | None
    full_study_snakemake_cpu_per_job_s: float | None
    full_study_snakemake_peak_rss_mb: float
    trial_path_cpu_s: float
    noop_s: float = goal(at_most=3.0)


@dataclass(frozen=True)
class Floors:
    """(a) the trial path in a plain process pool, (b) a trivial Snakefile of the study's shape, (c) every job
    of the study replayed without Snakemake."""

    floor_pool_s: float
    floor_pool_cpu_s: float
    floor_pool_utilisation: float
    floor_pool_steal_share: float | None
    floor_trivial_jobs: int
    floor_trivial_s: float
    floor_trivial_cpu_per_job_s: float | None
    trivial_noop_s: float
    replay_floor_jobs: int
    replay_floor_s: float
    replay_floor_pool_s: float
    replay_floor_cpu_s: float
    replay_floor_utilisation: float
    replay_floor_steal_share: float | None


@dataclass(frozen=True)
class Ratios:
    """The study against its floors of the same sitting."""

    ratio_study_to_pool_floor: float | None
    ratio_trial_path_cpu_to_pool_floor: float | None = goal(at_most=1.1)
    ratio_snakemake_cpu_per_job_to_trivial: float | None = goal(at_most=1.2)
    ratio_noop_to_trivial: float | None = goal(at_most=1.25)
    ratio_study_to_replay_floor: float | None
    ratio_study_cpu_to_replay_floor: float | None


@dataclass(frozen=True)
class VariantMeasures:
    """The study and its no-op with something off (``how``); ``gain_share`` = (variant - study) / variant,
    of the wall time, ``gain_noop_share`` the same of the no-op; ``gain_goal`` its lower bound, if any."""

    variant: str
    how: str
    wall_s: float
    cpu_s: float
    snakemake_cpu_per_job_s: float | None
    gain_share: float | None
    noop_s: float
    gain_noop_share: float | None
    gain_goal: float | None

    def goal(self, name: str) -> Goal | None:
        return Goal(at_least=self.gain_goal) if name == "gain_share" and self.gain_goal is not None else None


@dataclass(frozen=True)
class Speedup:
    """``--speedup N``: N ABBA rounds of the study and of floor (a), on 2 cores and pinned to one CPU."""

    measured_at: str
    study: str
    rounds: int
    study_2_cores_s: tuple[float, ...]
    study_1_core_s: tuple[float, ...]
    floor_2_cores_s: tuple[float, ...]
    floor_1_core_s: tuple[float, ...]
    study_2_cores_steal: tuple[float | None, ...]
    study_1_core_steal: tuple[float | None, ...]
    speedup_median_ratio: float = goal(at_least=1.9)
    floor_speedup_median_ratio: float
    ratio_speedup_to_floor_speedup_median: float
    speedup_of_unstolen_time_median_ratio: float


@dataclass(frozen=True)
class BenchResult:
    """One run of the bench: every part it measured."""

    meta: Meta
    micro: Micro | None = None
    study: StudyMeasures | None = None
    floors: Floors | None = None
    ratios: Ratios | None = None
    side_by_side: tuple[VariantMeasures, ...] | None = None
    speedup: Speedup | None = None


def unit(name: str) -> str:
    """The unit of a measure, from its name."""
    if name.startswith("bytes"):
        return " B"
    if "ratio" in name:
        return " x"
    if name.endswith(("_share", "_utilisation", "_steal")):
        return ""
    return {"_s": " s", "mb": " MB"}.get(name[-2:], "")


def _fmt(name: str, v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, (tuple, list)):
        return ", ".join(_fmt(name, x) for x in v)
    digits = {" s": ".3f", " x": ".2f", " MB": ",.0f"}.get(unit(name), ".3f" if isinstance(v, float) else ",")
    return f"{v:{digits}}{unit(name)}"


def _goal_of(part, f: dataclasses.Field) -> Goal | None:
    return part.goal(f.name) if hasattr(part, "goal") else f.metadata.get("goal")


def verdicts(res: BenchResult) -> dict[str, bool]:
    """``part.field`` (``side_by_side.<variant>.field``) -> met, for every measured value with a goal."""
    out = {}
    for name, part in _parts(res):
        for f in dataclasses.fields(part):
            g, v = _goal_of(part, f), getattr(part, f.name)
            if g is not None and isinstance(v, (int, float)):
                out[f"{name}.{f.name}"] = g.met(v)
    return out


def _parts(res: BenchResult):
    for f in dataclasses.fields(res):
        v = getattr(res, f.name)
        if f.name == "side_by_side" and v:
            yield from ((f"side_by_side.{m.variant}", m) for m in v)
        elif v is not None and f.name != "meta":
            yield f.name, v


def as_json(res: BenchResult) -> dict:
    """``results/bench.json``: every part (``dataclasses.asdict``) and ``goals_met`` (:func:`verdicts`)."""
    return {**dataclasses.asdict(res), "goals_met": verdicts(res)}


def print_table(res: BenchResult) -> None:
    """Every measure with its value, its goal and whether it is met; the side-by-side runs as a table."""
    print(f"{'measure':<42}{'value':>16}  {'goal':<22}met")
    for name, part in _parts(res):
        if name.startswith("side_by_side"):
            continue
        print(f"-- {name}")
        for f in dataclasses.fields(part):
            v, g = getattr(part, f.name), _goal_of(part, f)
            if isinstance(v, dict):
                print(f"{f.name:<42}  {', '.join(f'{k} {n}' for k, n in v.items())}")
            elif isinstance(v, str):
                print(f"{f.name:<42}  {v}")
            else:
                ok = g is not None and isinstance(v, (int, float))
                print(
                    f"{f.name:<42}{_fmt(f.name, v):>16}  {g.text(unit(f.name)) if g else '':<22}"
                    f"{g.verdict(v) if ok else ''}"
                )
    if res.side_by_side:
        print("-- side by side: the study and its no-op with each off; gain = (off - study) / off")
        print(f"{'off':<14}{'how':<48}{'wall':>10}{'gain':>8}  {'goal':<8}{'met':<5}{'no-op':>9}{'gain':>8}")
        for m in res.side_by_side:
            g = m.goal("gain_share")
            met = g.verdict(m.gain_share) if g and m.gain_share is not None else ""
            walls = f"{_fmt('wall_s', m.wall_s):>10}{_fmt('gain_share', m.gain_share):>8}"
            noops = f"{_fmt('noop_s', m.noop_s):>9}{_fmt('gain_share', m.gain_noop_share):>8}"
            print(f"{m.variant:<14}{m.how:<48}{walls}  {g.text('') if g else '':<8}{met:<5}{noops}")
