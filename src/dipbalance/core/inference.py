"""Inference primitives for verdicts and group comparisons: equivalence, multiplicity, effect sizes, power.

- :func:`band_reading` -- the continuous value and uncertainty of a crossing printed as a band
  centre (resolution ``w``: uniform over the band below the centre, SD ``w / sqrt(12)``; the
  crossing itself is :func:`dipbalance.core.stats.crossing_frequency`);
- :func:`tost` -- two one-sided tests of equivalence within ``+/- margin`` (Schuirmann 1987);
- :func:`holm` -- Holm's (1979) step-down adjusted p-values;
- :func:`wilson_interval`, :func:`newcombe_difference` -- score interval of a proportion and
  Newcombe's (1998, method 10) hybrid score interval of a difference of two proportions;
  :func:`fisher_exact` -- Fisher's exact test of a 2 x 2 table (scipy);
- :func:`hodges_lehmann` -- the Hodges-Lehmann shift of two samples (median of all pairwise
  differences) with its distribution-free CI (the Mann-Whitney critical value, normal approximation);
- :func:`mann_whitney_power`, :func:`signed_rank_power` -- power of the rank tests for an observed
  effect size (Noether 1987, normal approximation with the null variance); :func:`fisher_power` --
  power of Fisher's test by simulation with a fixed seed.

Pure numpy/scipy; no files.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

__all__ = [
    "band_reading",
    "Tost",
    "tost",
    "tost_p",
    "holm",
    "wilson_interval",
    "newcombe_difference",
    "fisher_exact",
    "HodgesLehmann",
    "hodges_lehmann",
    "mann_whitney_auc",
    "mann_whitney_power",
    "signed_rank_power",
    "signed_rank_power_at",
    "fisher_power",
]


def band_reading(center: float, width: float) -> tuple[float, float]:
    """A crossing printed as the centre of the first band below the level, as a continuous value.

    The first band below is centred at ``center``; the band before it (centre ``center - width``)
    is not below, so the interpolated crossing lies in ``(center - width, center]``. Read as
    uniform over that interval: mean ``center - width / 2``, SD ``width / sqrt(12)``.
    """
    return float(center) - width / 2, width / math.sqrt(12.0)


@dataclass(frozen=True)
class Tost:
    """Result of :func:`tost`: the two one-sided p-values and the equivalence p (their maximum)."""

    p_lower: float  # H0: difference <= -margin
    p_upper: float  # H0: difference >= +margin
    p: float

    def equivalent(self, level: float) -> bool:
        return bool(self.p < level)


def tost_p(difference, se, margin):
    """Equivalence p of :func:`tost` for arrays (normal reference): ``max(p_lower, p_upper)``."""
    d, se, m = (np.asarray(v, dtype=float) for v in (difference, se, margin))
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.maximum(_st.norm.sf((d + m) / se), _st.norm.cdf((d - m) / se))
    exact = np.where(np.abs(d) < m, 0.0, 1.0)  # se = 0: inside or outside the margin
    return np.where(se == 0, np.where(np.isfinite(d), exact, np.nan), p)


def tost(difference: float, se: float, margin: float, df: float | None = None) -> Tost:
    """Two one-sided tests (Schuirmann 1987) that ``|true difference| < margin``.

    ``p_lower = P(T >= (d + margin) / se)``, ``p_upper = P(T <= (d - margin) / se)``, with ``T``
    standard normal (``df=None``) or Student t with ``df`` degrees of freedom; equivalence at level
    ``a`` if ``max(p_lower, p_upper) < a`` (the same as the ``1 - 2a`` CI lying inside
    ``(-margin, margin)``). ``se = 0``: p is 0 inside the margin and 1 outside it.
    """
    if not (math.isfinite(difference) and math.isfinite(se) and math.isfinite(margin)) or margin <= 0:
        return Tost(math.nan, math.nan, math.nan)
    if se == 0:
        lo, hi = float(difference > -margin), float(difference < margin)
        return Tost(1 - lo, 1 - hi, max(1 - lo, 1 - hi))
    dist = _st.norm if df is None else _st.t(df)
    p_lo = float(dist.sf((difference + margin) / se))
    p_hi = float(dist.cdf((difference - margin) / se))
    return Tost(p_lo, p_hi, max(p_lo, p_hi))


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values: ``p_(i) -> max_{j <= i} min(1, (m - j + 1) p_(j))``.

    NaN entries are not part of the family (``m`` counts the finite ones) and stay NaN.
    """
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    fin = np.flatnonzero(np.isfinite(p))
    m = fin.size
    if m == 0:
        return out
    order = fin[np.argsort(p[fin], kind="stable")]
    adj = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out[order] = np.maximum.accumulate(adj)
    return out


def wilson_interval(x: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of the proportion ``x / n`` (no continuity correction)."""
    if n <= 0:
        return math.nan, math.nan
    z = _st.norm.isf((1 - confidence) / 2)
    p = x / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def newcombe_difference(x1: int, n1: int, x2: int, n2: int, confidence: float = 0.95) -> tuple[float, float, float]:
    """``p1 - p2`` with Newcombe's (1998) hybrid score interval (his method 10; Wilson limits per group).

    Returns ``(difference, low, high)``.
    """
    p1, p2 = x1 / n1, x2 / n2
    l1, u1 = wilson_interval(x1, n1, confidence)
    l2, u2 = wilson_interval(x2, n2, confidence)
    d = p1 - p2
    low = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    high = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return d, low, high


def fisher_exact(x1: int, n1: int, x2: int, n2: int) -> tuple[float, float]:
    """Fisher's exact test (two-sided) of ``x1 / n1`` against ``x2 / n2``: ``(odds ratio, p)``."""
    res = _st.fisher_exact([[x1, n1 - x1], [x2, n2 - x2]], alternative="two-sided")
    return float(res.statistic), float(res.pvalue)


@dataclass(frozen=True)
class HodgesLehmann:
    """Hodges-Lehmann shift ``x - y`` with its CI, and the Mann-Whitney AUC ``P(X > Y) + P(X = Y) / 2``."""

    shift: float
    low: float
    high: float
    auc: float


def mann_whitney_auc(x, y) -> float:
    """``U / (n_x n_y)`` with ``U`` the Mann-Whitney statistic of ``x``: ``P(X > Y) + P(X = Y) / 2``."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(_st.mannwhitneyu(x, y, alternative="two-sided").statistic / (x.size * y.size))


def hodges_lehmann(x, y, confidence: float = 0.95) -> HodgesLehmann:
    """Hodges-Lehmann estimate of the shift ``x - y`` (median of all ``x_i - y_j``) and its CI.

    The CI is ``[D_(k), D_(nm + 1 - k)]`` of the sorted pairwise differences ``D``, with
    ``k = floor(nm / 2 - z sqrt(nm (n + m + 1) / 12))`` (Hollander & Wolfe: the Mann-Whitney
    critical value in its normal approximation); ``k < 1`` gives an unbounded side.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    n, m = x.size, y.size
    if n == 0 or m == 0:
        return HodgesLehmann(math.nan, math.nan, math.nan, math.nan)
    d = np.sort((x[:, None] - y[None, :]).ravel())
    z = _st.norm.isf((1 - confidence) / 2)
    k = math.floor(n * m / 2 - z * math.sqrt(n * m * (n + m + 1) / 12))
    low = float(d[k - 1]) if k >= 1 else -math.inf
    high = float(d[n * m - k]) if k >= 1 else math.inf
    return HodgesLehmann(float(np.median(d)), low, high, mann_whitney_auc(x, y))


def _two_sided_power(shift_in_se: float, level: float) -> float:
    z = _st.norm.isf(level / 2)
    s = abs(shift_in_se)
    return float(_st.norm.sf(z - s) + _st.norm.cdf(-z - s))


def mann_whitney_power(auc: float, n1: int, n2: int, level: float = 0.05) -> float:
    """Power of the two-sided Mann-Whitney test for a true ``AUC = P(X > Y)`` (Noether 1987).

    ``U / (n1 n2)`` is approximately normal around ``auc`` with the null SD
    ``sqrt((n1 + n2 + 1) / (12 n1 n2))``; the power is
    ``Phi(|auc - 1/2| / SD - z) + Phi(-|auc - 1/2| / SD - z)`` (``level`` at ``auc = 1/2``).
    """
    sd = math.sqrt((n1 + n2 + 1) / (12.0 * n1 * n2))
    return _two_sided_power((auc - 0.5) / sd, level)


def signed_rank_power(x, level: float = 0.05, n: int | None = None) -> float:
    """Power of the two-sided Wilcoxon signed-rank test with ``n`` values (default: as many as ``x``)
    drawn from the distribution of the sample ``x``.

    ``W+`` (sum of the ranks of the positive values) has null mean ``n(n+1)/4`` and SD
    ``sqrt(n(n+1)(2n+1)/24)``; under the alternative its mean is ``n p1 + n(n-1)/2 p2`` with
    ``p1 = P(X > 0)`` and ``p2 = P(X_i + X_j > 0)`` (Noether 1987), both estimated from ``x``
    (ties count one half).
    """
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x) & (x != 0)]
    if x.size < 2:
        return math.nan
    n = x.size if n is None else int(n)
    p1 = float(np.mean(x > 0))
    s = (x[:, None] + x[None, :])[np.triu_indices(x.size, 1)]
    p2 = float(np.mean(s > 0) + 0.5 * np.mean(s == 0))
    return signed_rank_power_at(p1, p2, n, level)


def signed_rank_power_at(p1: float, p2: float, n: int, level: float = 0.05) -> float:
    """Power of the two-sided Wilcoxon signed-rank test with ``n`` values for ``p1 = P(X > 0)`` and
    ``p2 = P(X_i + X_j > 0)`` (Noether 1987; see :func:`signed_rank_power`)."""
    mean0 = n * (n + 1) / 4
    sd0 = math.sqrt(n * (n + 1) * (2 * n + 1) / 24)
    return _two_sided_power((n * p1 + n * (n - 1) / 2 * p2 - mean0) / sd0, level)


def fisher_power(
    p1: float, n1: int, p2: float, n2: int, level: float = 0.05, n_sim: int = 2000, seed: int = 0
) -> float:
    """Power of the two-sided Fisher exact test for true proportions ``p1``, ``p2``, by simulation.

    ``n_sim`` tables are drawn (``Generator(PCG64(seed))``; each distinct table tested once); the
    power is the share with ``p < level``. Its Monte Carlo SE is ``sqrt(P (1 - P) / n_sim)``.
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    a = rng.binomial(n1, p1, n_sim)
    b = rng.binomial(n2, p2, n_sim)
    tables, counts = np.unique(np.stack([a, b], axis=1), axis=0, return_counts=True)
    sig = np.array([fisher_exact(int(u), n1, int(v), n2)[1] < level for u, v in tables])
    return float(np.sum(counts * sig) / n_sim)
