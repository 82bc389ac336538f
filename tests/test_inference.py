"""Tests of dipbalance.core.inference against closed forms, published examples, scipy and
seeded simulations (tolerances from the simulations' standard errors)."""

from __future__ import annotations

import math
from itertools import product

import numpy as np
import pytest
from human_reference import CENTERS
from scipy import stats as sps

from dipbalance.core.inference import (
    band_reading,
    fisher_exact,
    fisher_power,
    hodges_lehmann,
    holm,
    mann_whitney_auc,
    mann_whitney_power,
    newcombe_difference,
    signed_rank_power,
    signed_rank_power_at,
    tost,
    tost_p,
    wilson_interval,
)


def _se(p: float, n: int) -> float:
    return math.sqrt(p * (1 - p) / n)


# --------------------------------------------------------------------------- crossing


def test_band_reading_is_the_uniform_distribution_of_a_crossing_inside_the_band():
    """True crossings spread uniformly: band centre of the first band below, minus half a band, has mean 0
    error and SD 0.2/sqrt(12) (simulation, tolerances from its SE)."""
    rng = np.random.default_rng(2)
    n = 20000
    f0 = rng.uniform(1.0, 3.0, n)
    curves = 1.0 + 0.3 * (f0[:, None] - CENTERS[None, :])
    below = curves < 1.0
    centre = CENTERS[np.argmax(below, axis=1)]
    mean, sd = band_reading(1.5, 0.2)
    assert mean == pytest.approx(1.4) and sd == pytest.approx(0.2 / math.sqrt(12))
    err = np.array([band_reading(c, 0.2)[0] for c in centre]) - f0
    assert abs(err.mean()) < 4 * sd / math.sqrt(n)
    assert err.std() == pytest.approx(sd, rel=4 / math.sqrt(2 * n) * 1.2)  # SE of an SD of a uniform


# --------------------------------------------------------------------------- TOST


def test_tost_closed_form_and_boundaries():
    z = sps.norm.isf(0.05)
    t = tost(0.0, 1.0, z)  # the 90 % CI touches the margin: p = 0.05 exactly
    assert t.p == pytest.approx(0.05, rel=1e-12) and t.p_lower == pytest.approx(t.p_upper)
    t2 = tost(0.3, 0.1, 0.5)
    assert t2.p_lower == pytest.approx(sps.norm.sf(8.0)) and t2.p_upper == pytest.approx(sps.norm.cdf(-2.0))
    assert t2.p == pytest.approx(sps.norm.cdf(-2.0)) and t2.equivalent(0.05)
    assert not tost(0.6, 0.1, 0.5).equivalent(0.05)
    assert tost(0.3, 0.1, 0.5, df=10).p == pytest.approx(sps.t.cdf(-2.0, 10))
    assert tost(0.2, 0.0, 0.5).p == 0.0 and tost(0.7, 0.0, 0.5).p == 1.0
    assert math.isnan(tost(float("nan"), 0.1, 0.5).p)
    d = np.array([0.3, 0.6, -0.2, 0.2, 0.7])
    se = np.array([0.1, 0.1, 0.05, 0.0, 0.0])
    np.testing.assert_allclose(tost_p(d, se, 0.5), [tost(a, b, 0.5).p for a, b in zip(d, se, strict=True)])


def test_tost_size_at_the_margin_is_at_most_the_level():
    """At a true difference equal to the margin, TOST declares equivalence in <= 5 % of samples."""
    rng = np.random.default_rng(3)
    n_sim, se, margin = 20000, 0.1, 0.3
    d = margin + se * rng.standard_normal(n_sim)
    rate = np.mean([tost(x, se, margin).equivalent(0.05) for x in d])
    assert rate < 0.05 + 4 * _se(0.05, n_sim)
    assert rate > 0.05 - 4 * _se(0.05, n_sim)  # the other test never binds at margin/se = 3


# --------------------------------------------------------------------------- Holm


def _holm_by_hand(p, level):
    """Step-down rejection: reject the i-th smallest while p_(i) <= level / (m - i)."""
    order = np.argsort(p)
    reject = np.zeros(len(p), bool)
    for i, k in enumerate(order):
        if p[k] > level / (len(p) - i):
            break
        reject[k] = True
    return reject


def test_holm_adjusted_values_by_hand():
    np.testing.assert_allclose(holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])
    out = holm([0.2, np.nan, 0.01])
    assert np.isnan(out[1]) and out[2] == pytest.approx(0.02) and out[0] == pytest.approx(0.2)
    assert np.all(np.isnan(holm([np.nan])))


def test_holm_rejects_what_the_step_down_procedure_rejects():
    rng = np.random.default_rng(4)
    for _ in range(300):
        p = rng.uniform(0, 0.2, rng.integers(2, 15)) ** 2
        for level in (0.05, 0.01):
            np.testing.assert_array_equal(holm(p) <= level, _holm_by_hand(p, level))


# --------------------------------------------------------------------------- proportions


def test_wilson_matches_scipy():
    for x, n in [(0, 10), (3, 10), (12, 65), (17, 38), (38, 38)]:
        ci = sps.binomtest(x, n).proportion_ci(0.95, method="wilson")
        assert wilson_interval(x, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_newcombe_reproduces_newcombe_1998_table_ii():
    """Newcombe (1998), Stat Med 17:873, Table II, method 10: 56/70 - 48/80 and 9/10 - 3/10."""
    d, lo, hi = newcombe_difference(56, 70, 48, 80)
    assert d == pytest.approx(0.2) and (lo, hi) == pytest.approx((0.0524, 0.3339), abs=5e-5)
    d, lo, hi = newcombe_difference(9, 10, 3, 10)
    assert d == pytest.approx(0.6) and (lo, hi) == pytest.approx((0.1705, 0.8090), abs=5e-5)


def test_newcombe_coverage_by_simulation():
    rng = np.random.default_rng(5)
    n_sim, n1, n2, p1, p2 = 4000, 65, 38, 0.2, 0.45
    a, b = rng.binomial(n1, p1, n_sim), rng.binomial(n2, p2, n_sim)
    cover = np.mean([lo <= p1 - p2 <= hi for _, lo, hi in (newcombe_difference(u, n1, v, n2) for u, v in zip(a, b))])
    assert abs(cover - 0.95) < 4 * _se(0.95, n_sim) + 0.01  # score intervals are near-exact, not exact


def test_fisher_matches_scipy_and_the_hypergeometric_sum():
    orr, p = fisher_exact(12, 65, 17, 38)
    res = sps.fisher_exact([[12, 53], [17, 21]])
    assert (orr, p) == pytest.approx((res.statistic, res.pvalue))
    # two-sided p: sum of the hypergeometric pmf of tables no more likely than the observed one
    h = sps.hypergeom(103, 29, 65)
    pmf = h.pmf(np.arange(0, 30))
    assert p == pytest.approx(pmf[pmf <= h.pmf(12) * (1 + 1e-7)].sum(), rel=1e-9)


def test_fisher_power_by_simulation_matches_exact_enumeration():
    n1, n2, p1, p2 = 20, 15, 0.2, 0.6
    exact = sum(
        sps.binom.pmf(u, n1, p1) * sps.binom.pmf(v, n2, p2) * (fisher_exact(u, n1, v, n2)[1] < 0.05)
        for u, v in product(range(n1 + 1), range(n2 + 1))
    )
    n_sim = 4000
    sim = fisher_power(p1, n1, p2, n2, n_sim=n_sim, seed=7)
    assert abs(sim - exact) < 4 * _se(exact, n_sim)
    assert fisher_power(p1, n1, p2, n2, n_sim=n_sim, seed=7) == sim  # fixed seed


# --------------------------------------------------------------------------- Hodges-Lehmann and rank-test power


def test_hodges_lehmann_of_a_shifted_copy_is_the_shift():
    y = np.random.default_rng(6).normal(0, 1, 30)
    hl = hodges_lehmann(y + 0.37, y)
    assert hl.shift == pytest.approx(0.37, abs=1e-12)
    assert hl.low < 0.37 < hl.high


def test_hodges_lehmann_ci_coverage_and_auc():
    rng = np.random.default_rng(8)
    n_sim, shift = 2000, 0.5
    hits = 0
    for _ in range(n_sim):
        x, y = rng.normal(shift, 1, 20), rng.normal(0, 1, 25)
        hl = hodges_lehmann(x, y)
        hits += hl.low <= shift <= hl.high
    # normal approximation of the discrete critical value: at least nominal, within 4 SE + one step
    assert 0.95 - 4 * _se(0.95, n_sim) < hits / n_sim < 0.95 + 4 * _se(0.95, n_sim) + 0.01
    x, y = np.array([1.0, 2.0, 3.0]), np.array([0.0, 2.0])
    assert mann_whitney_auc(x, y) == pytest.approx((4 + 0.5) / 6)  # 4 pairs x > y, one tie counting 1/2


def test_mann_whitney_power_closed_form_and_simulation():
    assert mann_whitney_power(0.5, 65, 38) == pytest.approx(0.05, rel=1e-12)
    rng = np.random.default_rng(9)
    n1, n2, d, n_sim = 40, 30, 0.6, 3000
    auc = sps.norm.cdf(d / math.sqrt(2))  # P(X > Y) for unit normals shifted by d
    sim = np.mean([sps.mannwhitneyu(rng.normal(d, 1, n1), rng.normal(0, 1, n2)).pvalue < 0.05 for _ in range(n_sim)])
    # the null variance slightly overstates the alternative's: the approximation is a little conservative
    approx = mann_whitney_power(auc, n1, n2)
    assert abs(approx - sim) < 4 * _se(sim, n_sim) + 0.02


def test_signed_rank_power_against_simulation():
    rng = np.random.default_rng(10)
    n, mu, n_sim = 30, 0.45, 3000
    p1, p2 = sps.norm.cdf(mu), sps.norm.cdf(2 * mu / math.sqrt(2))  # X ~ N(mu, 1): X_i + X_j ~ N(2 mu, 2)
    sim = np.mean([sps.wilcoxon(rng.normal(mu, 1, n)).pvalue < 0.05 for _ in range(n_sim)])
    # the null variance of W+ overstates the alternative's a little: the approximation is slightly conservative
    assert abs(signed_rank_power_at(p1, p2, n) - sim) < 4 * _se(sim, n_sim) + 0.02
    assert signed_rank_power_at(0.5, 0.5, n) == pytest.approx(0.05, rel=1e-12)
    v = np.linspace(0.1, 1, 10)
    zero = np.r_[-v, v]
    assert signed_rank_power(zero) == pytest.approx(0.05, rel=1e-9)  # symmetric sample: no effect
    x = rng.normal(mu, 1, 40)
    s = (x[:, None] + x[None, :])[np.triu_indices(40, 1)]
    assert signed_rank_power(x, n=n) == pytest.approx(signed_rank_power_at(np.mean(x > 0), np.mean(s > 0), n))


def test_hodges_lehmann_ci_uses_the_tabled_mann_whitney_critical_value():
    """n = m = 10, two-sided 5 %: the tabled critical U is 23, so the CI is [D_(24), D_(77)] of the 100 sorted
    pairwise differences (Hollander & Wolfe, Table A.6)."""
    rng = np.random.default_rng(11)
    x, y = rng.normal(0.3, 1, 10), rng.normal(0, 1, 10)
    d = np.sort((x[:, None] - y[None, :]).ravel())
    hl = hodges_lehmann(x, y)
    assert (hl.low, hl.high) == (d[23], d[76])
    assert hl.shift == pytest.approx(0.5 * (d[49] + d[50]))
