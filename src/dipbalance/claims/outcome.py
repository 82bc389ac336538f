"""The three-outcome rule: *reproduced*, *differs* or *inconclusive*, one per distinct quantity.

Continuous quantities (a difference from the paper's value ``d = ours - reading``)::

    se       = sqrt(SE_ours^2 + SE_paper^2)
    SE_ours  = SD of the bootstrap replicates (trials resampled per set)
    SE_paper = sqrt(SE_mc^2 + (resolution / sqrt(12))^2): the paper's Monte Carlo SE (ours scaled to its
               40 trials per set: it prints none) and its printed resolution (one unit of its last
               digit; a crossing printed as a band centre: the band, 0.2 Hz)
    reproduced   if TOST within +/- margin at ``level`` (both one-sided p < level)
    differs      if Holm-adjusted p(d = 0) < level over the family of distinct quantities and |d| > margin
    inconclusive otherwise

Quantities that the paper prints from the same data as ours (the human curve) are judged by the
rounding of the paper's last digit, without a test. Categories (a count, a choice, a yes/no
statement) are judged as what the paper states against what we find: *reproduced* if the data as
run satisfy the statement; if not, *differs* when the closed form (infinitely many trials) does
not satisfy it either, *inconclusive* when it does (finite-trial noise). No z for categories.

A quantity that another row restates (the same sets, and replicate for replicate the same values
up to a constant and a sign: claim 3's asymptote and the 3-8 Hz differences of claims 4 and 10;
the best fit's crossing in claims 6 and 7) is judged once, at its first row; the others name it
in ``restates`` and carry its outcome.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

from ..core.inference import holm, tost_p
from .claims import Measure

__all__ = [
    "REPRODUCED",
    "DIFFERS",
    "INCONCLUSIVE",
    "NA",
    "Assessment",
    "margin_for",
    "assess",
    "category_holds",
    "outcome_of",
    "restatements",
    "family_holm",
]

REPRODUCED, DIFFERS, INCONCLUSIVE, NA = "reproduced", "differs", "inconclusive", "n/a"
_EQ = 1e-9


def margin_for(m: Measure, ip_ratio: float, crossing_hz: float) -> tuple[float, str]:
    """The equivalence margin of a continuous quantity and why (``ip_ratio``, ``crossing_hz``: config)."""
    if m.kind == "category":
        return math.nan, "category: the statement holds or not"
    if m.scale == "printed":
        h = 0.5 * 10.0**-m.decimals
        return h, f"±{h:g}: half a unit of the paper's last printed digit (the same data on both sides)"
    if m.scale == "crossing_hz":
        return crossing_hz, f"±{crossing_hz:g} Hz: one band, the resolution at which the paper reads crossings"
    if m.scale == "relative":
        r = ip_ratio / m.margin_ref
        return r, f"±{100 * r:.1f} %: ±{ip_ratio:g} IP/CoM relative to the best-fit asymptote {m.margin_ref:g}"
    return ip_ratio, (
        f"±{ip_ratio:g} IP/CoM: field-relevant (below the 0.024 the paper interprets and the human curve's "
        "±0.028); half the paper's last digit (±0.0005) is below its own Monte Carlo error"
    )


@dataclass(frozen=True)
class Assessment:
    """One quantity before the family's Holm correction."""

    kind: str
    reading: float  # the paper's value as compared
    paper_se: float  # SE_paper (Monte Carlo and resolution)
    margin: float
    basis: str
    difference: float
    se: float
    z: float
    p: float  # two-sided p of d = 0 (NaN: not a test)
    p_tost: float
    holds: bool | None  # category: does the data as run satisfy the statement
    cf_holds: bool | None  # category: does the closed form
    finding: str


def category_holds(m: Measure, v) -> np.ndarray:
    """Per value: does it satisfy the paper's statement (a count or choice equal to the paper's, a property
    beyond its threshold, a height within the tolerance of the upright height)?"""
    v = np.asarray(v, dtype=float)
    with np.errstate(invalid="ignore"):
        if m.rule == "above":
            return v > m.threshold
        if m.rule == "below":
            return v < m.threshold
        if m.rule == "within":
            ref = m.reading if math.isfinite(m.reading) else m.paper
            return np.abs(v - ref) <= m.threshold + _EQ
        return np.abs(v - m.paper) <= _EQ


def _finding(m: Measure, ours: float) -> str:
    """What we find, with the exceptions named (data as run)."""
    if m.rule == "within":
        ref = m.reading if math.isfinite(m.reading) else m.paper
        return f"{ours:.4f} m, {1000 * (ours - ref):+.1f} mm from the upright {ref:.4f} m"
    if m.rule in ("above", "below"):
        ok = bool(category_holds(m, [ours])[0])
        rel = {("above", True): " > ", ("above", False): " ≤ ", ("below", True): " < ", ("below", False): " ≥ "}
        head = f"{ours:.3g} {m.unit}".strip() + rel[(m.rule, ok)] + f"{m.threshold:g}"
    elif m.rule == "category":
        return f"{ours:g}"
    else:
        head = f"{ours:g} of {len(m.items) or m.paper:g} {m.item_what}".strip()
    if m.item_values is None or not len(m.items):
        return head
    row0 = np.asarray(m.item_values[0], dtype=bool)
    miss = [m.items[i] + (f" ({m.item_detail[i]})" if i < len(m.item_detail) else "") for i in np.flatnonzero(~row0)]
    return head + (f"; not {m.item_what}: " + ", ".join(miss) if miss else "")


def assess(m: Measure, ours: float, mc_se: float, paper_mc_se: float, cf: float, ip_margin: float, hz_margin: float):
    """The :class:`Assessment` of one measure (``ours``, ``mc_se``: from its bootstrap; ``paper_mc_se``: the
    paper's Monte Carlo SE as modelled; ``cf``: the closed-form value or NaN)."""
    margin, basis = margin_for(m, ip_margin, hz_margin)
    nan = math.nan
    if m.kind == "category":
        ok = bool(category_holds(m, [ours])[0]) if math.isfinite(ours) else None
        cf_ok = bool(category_holds(m, [cf])[0]) if math.isfinite(cf) else None
        fin = _finding(m, ours) if math.isfinite(ours) else ""
        ref = m.reading if math.isfinite(m.reading) else m.paper
        return Assessment("category", ref, nan, nan, basis, nan, nan, nan, nan, nan, ok, cf_ok, fin)
    reading = m.reading if math.isfinite(m.reading) else m.paper
    res = m.resolution if math.isfinite(m.resolution) else 10.0**-m.decimals
    pmc = paper_mc_se if math.isfinite(paper_mc_se) else 0.0
    paper_se = math.hypot(pmc, res / math.sqrt(12)) if m.scale != "printed" else 0.0
    d = ours - reading
    se = math.hypot(mc_se, paper_se) if m.mc != "none" else 0.0
    if not (math.isfinite(d) and math.isfinite(se)) or m.scale == "printed":
        return Assessment("continuous", reading, paper_se, margin, basis, d, se, nan, nan, nan, None, None, "")
    z = d / se if se > 0 else math.copysign(math.inf, d) if abs(d) > _EQ else 0.0
    p = float(2 * _st.norm.sf(abs(z)))
    pt = float(tost_p(d, se, margin))
    return Assessment("continuous", reading, paper_se, margin, basis, d, se, z, p, pt, None, None, "")


def outcome_of(a: Assessment, m: Measure, values, holm_factor: float, level: float) -> np.ndarray:
    """Outcome of each value in ``values`` under the assessment's reading, SE, margin and Holm factor."""
    v = np.asarray(values, dtype=float)
    if a.kind == "category":
        ok = category_holds(m, v)
        return np.where(ok, REPRODUCED, INCONCLUSIVE if a.cf_holds else DIFFERS)
    d = v - a.reading
    if m.scale == "printed" or a.se == 0:
        return np.where(np.abs(d) <= a.margin + _EQ, REPRODUCED, DIFFERS)
    with np.errstate(invalid="ignore"):
        p = 2 * _st.norm.sf(np.abs(d) / a.se)
        differs = (np.minimum(1.0, p * holm_factor) < level) & (np.abs(d) > a.margin)
        out = np.where(tost_p(d, a.se, a.margin) < level, REPRODUCED, np.where(differs, DIFFERS, INCONCLUSIVE))
    return np.where(np.isfinite(d), out, NA)


def _same_up_to_sign_and_constant(a: np.ndarray, b: np.ndarray) -> bool:
    """Replicate for replicate ``b = +/- a + c`` (NaN, e.g. a curve that never crosses, in the same replicates)."""
    if a.shape != b.shape or not np.array_equal(np.isfinite(a), np.isfinite(b)):
        return False
    ok = np.isfinite(a)
    a, b = a[ok], b[ok]
    if a.size < 3:
        return False
    tol = 1e-9 * (1 + np.abs(a).max() + np.abs(b).max())
    return bool(np.ptp(b - a) <= tol or np.ptp(b + a) <= tol) and np.ptp(a) > tol


def restatements(keys: Sequence[tuple], values: Sequence[np.ndarray]) -> dict[int, int]:
    """``{row: first row it restates}``: rows with the same key (body model, sets) whose replicate values are
    the same up to a sign and a constant."""
    out: dict[int, int] = {}
    for j in range(len(keys)):
        for i in range(j):
            if i not in out and keys[i] == keys[j] and _same_up_to_sign_and_constant(values[i], values[j]):
                out[j] = i
                break
    return out


def family_holm(p: Sequence[float], members: Sequence[bool]) -> np.ndarray:
    """Holm-adjusted p of the family members (NaN elsewhere)."""
    p = np.asarray(p, dtype=float)
    return holm(np.where(np.asarray(members, dtype=bool), p, np.nan))
