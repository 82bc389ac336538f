"""Test-retest reliability of the IP of force-plate recordings (beyond the paper), after rikasd/zIP_methods
(``analyze_ICC_trial_length_allSubj.m``): a group of subjects with repeated trials (the controls: 22 older adults x
3 trials x 2 legs), each leg on its own.

- :func:`length_curves` -- each leg-record's IP ratio per band from its first ``L`` seconds, for each trial length
  ``L`` (zIP_methods: one curve per trial, trials not pooled) and each IP definition studied;
- :func:`cop_velocities` -- the mean CoP velocity (:func:`dipbalance.core.sway.mean_cop_velocity`) of the same
  cuts, the reference measure;
- :func:`record_fits` -- the three-parameter (beta, sigma_r, omega) fit of each leg-record's own curve (of one
  definition) at the longest trial length, on the recordings' engine (:mod:`dipbalance.fit.recordings`: its
  closed form, grid, objective and Nelder-Mead refinement; a parameter at a bound flagged as there);
- :func:`reliability_tables` -- per estimator, leg and trial length: ICC(A,1) and ICC(C,1) per band and of the
  whole curve with percentile bootstrap intervals over subjects, SEM and MDC95 per band, the trials needed
  (Spearman-Brown) for each target; the same for the scalar measures (the CoP velocity at each length, the
  fitted parameters) (:mod:`dipbalance.core.reliability`);
- :func:`shortest_length` -- the shortest trial length from which a whole-curve coefficient stays at a target.

A leg's subjects are those with every trial (the group's trial labels) finite in every band at every length;
the same subjects at every length, so that lengths compare; the bootstrap draws depend on the seed and the
number of subjects only (the same for every band, length and measure of a leg; zIP_methods draws once). The
trial label is the trial's identity: ICC(A,1) counts a systematic difference between trials 0, 1 and 2.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from ..core.errors import RecordingError
from ..core.recordings import RecordingSettings, record_ips
from ..core.reliability import Reliability, bootstrap_indices, reliability, trials_needed
from ..core.sway import mean_cop_velocity
from .engine import FitProblem, grid_search, optimum_bounds, refine
from .recordings import PARAMS, REFINEMENT, SCORING, FitSettings, GroupBody, recording_model

__all__ = [
    "LegRecord",
    "ReliabilitySettings",
    "trial_lengths",
    "CURVE_COLUMNS",
    "SWAY_COLUMNS",
    "FIT_COLUMNS",
    "length_curves",
    "cop_velocities",
    "record_fits",
    "reliability_tables",
    "shortest_length",
]

RECORD = ["group", "record", "subject", "trial", "leg"]
#: Columns of the per-record tables: IP ratio per band, CoP velocity, fitted parameters.
CURVE_COLUMNS = ["estimator", "length_s", *RECORD, "f_hz", "ip_ratio"]
SWAY_COLUMNS = ["length_s", *RECORD, "cop_velocity"]
FIT_COLUMNS = ["estimator", "length_s", *RECORD, *PARAMS, "rmse", "at_bound"]
#: The scalar measure of the CoP, named in the measures' table (its ``estimator`` is ``none``).
COP_VELOCITY = "cop_velocity"


@dataclass(frozen=True, eq=False)
class LegRecord:
    """One leg of one record (or the legs' sum): its forces and CoP, the inputs of
    :func:`dipbalance.core.recordings.record_ip_ratio`, and what identifies it."""

    path: str
    group: str
    record: str
    subject: str
    trial: str
    leg: str
    fs: float
    height_m: float
    fap: np.ndarray
    fvert: np.ndarray
    cop: np.ndarray

    def first(self, seconds: float) -> LegRecord:
        """Its first ``seconds`` (``round(seconds fs)`` samples).

        Raises
        ------
        RecordingError
            If the record is shorter.
        """
        n = int(round(seconds * self.fs))
        have = len(self.cop)
        if n > have:
            raise RecordingError(
                f"recording {self.path}: {have / self.fs:g} s long, shorter than the trial length {seconds:g} s "
                f"of recordings.reliability.trial_lengths; allowed: lengths up to the shortest record's"
            )
        return replace(self, fap=self.fap[:n], fvert=self.fvert[:n], cop=self.cop[:n])


def trial_lengths(values) -> tuple:
    """The trial lengths of config ``recordings.reliability.trial_lengths`` (s), ascending."""
    return tuple(sorted(float(v) for v in values))


@dataclass(frozen=True)
class ReliabilitySettings:
    """Config ``recordings.reliability`` as the tables read it: the trial lengths (s, ascending), the bootstrap's
    size and seed, the intervals' level and the reliabilities whose trials needed are reported (the group is the
    records', named in every table)."""

    trial_lengths: tuple
    n_boot: int
    seed: int
    confidence: float
    targets: tuple

    @classmethod
    def from_config(cls, rel: Mapping) -> ReliabilitySettings:
        return cls(
            trial_lengths(rel["trial_lengths"]),
            int(rel["n_boot"]),
            int(rel["seed"]),
            float(rel["confidence"]),
            tuple(float(v) for v in rel["targets"]),
        )


def _ids(leg: LegRecord) -> dict:
    return {k: getattr(leg, k) for k in RECORD}


def length_curves(definitions: Sequence[str], legs: Sequence[LegRecord], settings: RecordingSettings, lengths):
    """Each IP definition of ``definitions`` (:func:`~dipbalance.core.recordings.record_ips`, on ``settings``) on
    the first ``L`` s of every leg-record, for each ``L`` of ``lengths``: :data:`CURVE_COLUMNS`, one row per
    definition, length, leg-record and frequency."""
    rows = []
    for length in lengths:
        for leg in legs:
            cut = leg.first(length)
            try:
                ips = record_ips(cut.fap, cut.fvert, cut.cop, cut.fs, cut.height_m, settings, definitions)
            except RecordingError as err:
                raise RecordingError(f"recording {leg.path}, leg {leg.leg!r}, first {length:g} s: {err}") from None
            for name in definitions:
                head = {"estimator": name, "length_s": float(length), **_ids(leg)}  # CURVE_COLUMNS' order
                rows += [
                    {**head, "f_hz": float(fk), "ip_ratio": float(v)} for fk, v in zip(ips[name].f, ips[name].ip_ratio)
                ]
    return pd.DataFrame(rows, columns=CURVE_COLUMNS)


def cop_velocities(legs: Sequence[LegRecord], lengths) -> pd.DataFrame:
    """The mean CoP velocity (m/s) of the first ``L`` s of every leg-record for each ``L``: :data:`SWAY_COLUMNS`."""
    rows = [
        {"length_s": float(length), **_ids(leg), COP_VELOCITY: float(mean_cop_velocity(cut.cop, cut.fs))}
        for length in lengths
        for leg in legs
        for cut in (leg.first(length),)
    ]
    return pd.DataFrame(rows, columns=SWAY_COLUMNS)


def record_fits(curves: pd.DataFrame, body: GroupBody, settings: FitSettings, length: float) -> pd.DataFrame:
    """The three-parameter fit of each leg-record's own curve at trial length ``length`` (per estimator; the
    closed form is the recordings' band-pass one, :func:`~dipbalance.fit.recordings.recording_model`): the
    grid search of every curve at once, then each curve's refinement from its best cell (the first steps of the
    group fits, :func:`dipbalance.fit.recordings.fit_curve`, without their profile intervals and restarts), and
    the parameters at a bound (:func:`~dipbalance.fit.engine.optimum_bounds`: a grid limit or the edge of omega's
    valid region): :data:`FIT_COLUMNS`."""
    rows = []
    for name, d in curves[curves["length_s"] == float(length)].groupby("estimator", sort=False):
        wide = d.pivot(index=RECORD, columns="f_hz", values="ip_ratio").sort_index()
        model = recording_model(body, settings.alpha, wide.columns.to_numpy(float))
        problem = FitProblem(model, settings.grid, wide.to_numpy(float), SCORING)
        search = grid_search(problem)
        for i, ids in enumerate(wide.index):
            fitted = refine(problem, problem.curves[i], search.best(i), REFINEMENT)
            bounds = optimum_bounds(problem, fitted, REFINEMENT.xatol)
            head = {"estimator": name, "length_s": float(length), **dict(zip(RECORD, ids))}
            rows.append({**head, **fitted, "at_bound": ",".join(n for n in problem.grid.params if bounds[n])})
    return pd.DataFrame(rows, columns=FIT_COLUMNS)


# ============================================================================ the tables
def _complete(table: pd.DataFrame, value: str, over: Sequence[str]) -> tuple[np.ndarray, list]:
    """``(array (*over sizes, n, k), subjects)`` of one leg's ``value`` by ``over`` x subject x trial, the
    subjects with every trial finite at every ``over`` value."""
    wide = table.pivot(index="subject", columns=[*over, "trial"], values=value).sort_index()  # raises on duplicates
    trials = sorted(table["trial"].unique())
    levels = [sorted(table[c].unique()) for c in over]
    full = pd.MultiIndex.from_product([*levels, trials], names=[*over, "trial"])
    wide = wide.reindex(columns=full)
    wide = wide[np.isfinite(wide.to_numpy(float)).all(axis=1)]
    y = wide.to_numpy(float).reshape(len(wide), *map(len, levels), len(trials))
    return np.moveaxis(y, 0, -2), list(wide.index)


def _values(r: Reliability, i=()) -> dict:
    keys = ("mean", "icc_a1", "icc_a1_lo", "icc_a1_hi", "icc_c1", "icc_c1_lo", "icc_c1_hi", "sem", "mdc95")
    return {k: float(np.asarray(getattr(r, k))[i]) for k in keys}


def _needed(icc_a1, targets, suffix: str = "") -> dict:
    return {f"trials_{round(100 * t):02d}{suffix}": float(trials_needed(icc_a1, t)) for t in targets}


def _curve_rows(block: pd.DataFrame, head: dict, s: ReliabilitySettings) -> tuple[list[dict], list[dict]]:
    """Per-band and whole-curve rows of one estimator and leg."""
    y, subjects = _complete(block, "ip_ratio", ["length_s", "f_hz"])  # (lengths, bands, n, k)
    if len(subjects) < 2:
        where = ", ".join(f"{k} {v}" for k, v in head.items())
        raise RecordingError(
            f"reliability of {where}: {len(subjects)} subjects with every trial finite in every band at every length; "
            "at least 2 needed"
        )
    idx = bootstrap_indices(len(subjects), s.n_boot, s.seed)
    freqs, bands, curve = sorted(block["f_hz"].unique()), [], []
    for j, length in enumerate(sorted(block["length_s"].unique())):
        per, whole = reliability(y[j], idx, s.confidence), reliability(y[j], idx, s.confidence, pooled=True)
        at = {**head, "length_s": float(length), "n_subjects": per.n, "n_trials": per.k}
        for b, f in enumerate(freqs):
            v = _values(per, b)
            bands.append({**at, "f_hz": float(f), **v, **_needed(v["icc_a1"], s.targets)})
        v = _values(whole)
        curve.append(
            {
                **at,
                "n_bands": len(freqs),
                **{k: v[k] for k in ("icc_a1", "icc_a1_lo", "icc_a1_hi", "icc_c1", "icc_c1_lo", "icc_c1_hi")},
                "median_band_icc_a1": float(np.median(per.icc_a1)),
                "min_band_icc_a1": float(np.min(per.icc_a1)),
                **_needed(v["icc_a1"], s.targets),
                **_needed(v["icc_a1_lo"], s.targets, "_lo"),
            }
        )
    return bands, curve


def _measure_rows(table: pd.DataFrame, measure: str, head: dict, s: ReliabilitySettings, bound=None) -> list[dict]:
    """Rows of one scalar measure of one leg, per trial length."""
    y, subjects = _complete(table, measure, ["length_s"])  # (lengths, n, k)
    if len(subjects) < 2:
        return []
    idx = bootstrap_indices(len(subjects), s.n_boot, s.seed)
    rows = []
    for j, length in enumerate(sorted(table["length_s"].unique())):
        r = reliability(y[j], idx, s.confidence)
        row = {**head, "measure": measure, "length_s": float(length), "n_subjects": r.n, "n_trials": r.k}
        row |= {**_values(r), **_needed(r.icc_a1, s.targets)}
        row["n_at_bound"] = 0 if bound is None else int(bound.str.split(",").map(lambda b: measure in b).sum())
        rows.append(row)
    return rows


def reliability_tables(
    curves: pd.DataFrame, sway: pd.DataFrame, fits: pd.DataFrame, settings: ReliabilitySettings
) -> dict[str, pd.DataFrame]:
    """The study's tables from the per-record tables (:func:`length_curves`, :func:`cop_velocities`,
    :func:`record_fits`): ``bands`` (per estimator, leg, trial length and band: the coefficients, intervals,
    SEM, MDC95, trials needed), ``curve`` (the whole curve's, with the trials needed from the coefficient and from
    its lower limit, ``trials_<target>_lo``), ``measures`` (per measure, leg and length: the CoP velocity and
    each fitted parameter, with the number of records whose parameter is at a bound)."""
    bands, curve, measures = [], [], []
    for (group, est, leg), block in curves.groupby(["group", "estimator", "leg"], sort=False):
        b, c = _curve_rows(block, {"group": group, "estimator": est, "leg": leg}, settings)
        bands, curve = bands + b, curve + c
    for (group, leg), block in sway.groupby(["group", "leg"], sort=False):
        measures += _measure_rows(block, COP_VELOCITY, {"group": group, "estimator": "none", "leg": leg}, settings)
    for (group, est, leg), block in fits.groupby(["group", "estimator", "leg"], sort=False):
        for p in PARAMS:
            head = {"group": group, "estimator": est, "leg": leg}
            measures += _measure_rows(block, p, head, settings, block["at_bound"].fillna("").astype(str))
    return {"bands": pd.DataFrame(bands), "curve": pd.DataFrame(curve), "measures": pd.DataFrame(measures)}


def shortest_length(curve: pd.DataFrame, target: float, column: str = "icc_a1") -> pd.DataFrame:
    """Per estimator and leg of a ``curve`` table, the shortest trial length from which ``column`` is at least
    ``target`` at every longer length too (a single crossing is not enough, as zIP_methods guards); NaN if
    none: columns ``estimator, leg, length_s``."""
    rows = []
    for (est, leg), d in curve.groupby(["estimator", "leg"], sort=False):
        d = d.sort_values("length_s")
        ok = d[column].to_numpy(float) >= target
        tail = np.flip(np.logical_and.accumulate(np.flip(ok)))  # at this length and every longer one
        first = float(d["length_s"].to_numpy()[tail][0]) if tail.any() else np.nan
        rows.append({"estimator": est, "leg": leg, "length_s": first})
    return pd.DataFrame(rows, columns=["estimator", "leg", "length_s"])
