"""The paper's quantitative claims, one small function each, registered in :data:`CLAIMS`.

A claim function takes an :class:`~dipbalance.claims.evidence.Evidence` (per-set
band statistics with a replicate axis), a body model and the :class:`Context`
(the paper's numbers, the best-fit set, the comparison windows) and returns one
:class:`Measure` per claimed quantity: the quantity for every replicate (row 0
is the data as run), the paper's value in the config's sign convention, and the
rule that compares them. The same function gives our value and its bootstrap
distribution, the closed-form (infinite-trial) value and the values of true
replicate runs; :mod:`dipbalance.claims.verdict` turns a Measure into a verdict.

The paper's numbers come from ``paper.json`` (:mod:`dipbalance.claims.paper`);
the only numbers here are our own reading rules, named below.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats as _st

from ..core.bands import window_mask
from ..core.inference import band_reading
from ..core.stats import crossing_frequency, mean_ci, window_difference
from ..formatting import format_window
from .evidence import Evidence
from .paper import claim_values, load_paper, points, signed

__all__ = [
    "Context",
    "Measure",
    "Claim",
    "CLAIMS",
    "COM_TOLERANCE_M",
    "MISPRINT_ALPHA",
    "HIGH_FREQUENCY_HZ",
    "TREND_BANDS",
    "window_mean",
    "linear_slope",
]

#: Ours, not the paper's: "did not deviate far from 0.97 m" read as within 5 mm.
COM_TOLERANCE_M = 0.005
#: Ours: the paper's "alpha from 1e4 to 1e6 moves the crossing from 3.9 to 1.5 Hz" read as alpha 1e-4 (a likely
#: misprint: the text also says alpha > 1e4 changes little); printed alpha -> the alpha judged as well.
MISPRINT_ALPHA = {1e4: 1e-4}
#: Ours: "high frequency" of Appendix 1 read as band centres from 5 Hz up.
HIGH_FREQUENCY_HZ = 5.0
#: Ours: a curve "decreases" if its linear trend is negative and its first bands lie above its last.
TREND_BANDS = 5

NAN = math.nan


@dataclass(frozen=True)
class Context:
    """What a claim needs besides the evidence: the paper's numbers and the comparison settings."""

    paper: Mapping
    best_fit: Mapping
    low_window: tuple
    high_window: tuple
    sign: str = "sim_minus_human"
    ci_method: str = "t"
    confidence: float = 0.95

    @classmethod
    def from_config(cls, comparison: Mapping, best_fit: Mapping | None = None, paper: Mapping | None = None) -> Context:
        """From the config's ``comparison`` section and ``figures.best_fit`` (default: the paper's)."""
        paper = load_paper() if paper is None else paper
        bf = best_fit or paper["design"]["best_fit"]
        return cls(
            paper,
            {k: float(bf[k]) for k in ("alpha", "beta", "sigma_r")},
            tuple(comparison["low_window"]),
            tuple(comparison["high_window"]),
            comparison["sign"],
            comparison["ci_method"],
            float(comparison["confidence"]),
        )

    @property
    def best(self) -> tuple[float, float, float]:
        return self.best_fit["alpha"], self.best_fit["beta"], self.best_fit["sigma_r"]

    @property
    def paper_trials(self) -> int:
        return int(self.paper["design"]["trials_per_set"]["value"])

    def labels(self) -> dict:
        """Placeholders of the claim texts."""
        return {
            "alpha": f"{self.best_fit['alpha']:g}",
            "beta": f"{self.best_fit['beta']:g}",
            "sigma_r": f"{self.best_fit['sigma_r']:g}",
            "low": format_window(self.low_window),
            "high": format_window(self.high_window),
        }


@dataclass(frozen=True)
class Measure:
    """One claimed quantity: our value per replicate and how the paper's value is judged.

    ``rule``: ``z`` (the paper's value against ours, Monte Carlo error of both
    studies), ``category`` (the same choice), ``above`` / ``below`` (ours beyond
    ``threshold``), ``within`` (``|ours - paper| <= threshold``), ``rounding``
    (same data, ours rounds to the paper's printed digits), ``report`` (no
    paper value). ``discrete``: a band, a count or a choice (its bootstrap
    distribution is read value by value). ``mc``: ``resampled`` (``values`` has one entry per
    replicate), ``none`` (no Monte Carlo in the quantity) or ``unavailable``
    (Monte Carlo, but not resampled; the reason is in ``note``).

    The three-outcome rule (:mod:`dipbalance.claims.outcome`) reads ``kind`` (``continuous``: a
    difference from the paper with an equivalence margin; ``category``: a count, choice or yes/no
    statement, judged as what the paper states against what we find), ``scale`` (which margin:
    ``ip_ratio``, ``relative`` (of ``margin_ref``), ``crossing_hz``, ``printed``: half a unit of
    the paper's last digit), ``reading`` (the paper's value as compared, if not ``paper``: a
    crossing printed as a band centre is read as the middle of the band below it),
    ``resolution`` (the width over which the paper's printed value is uniformly uncertain;
    default one unit of its last digit) and ``legacy`` (the quantity as the previous rule judged
    it, for the report's comparison).
    """

    quantity: str
    values: np.ndarray = field(default_factory=lambda: np.array([NAN]))
    paper: float = NAN
    rule: str = "z"
    threshold: float = NAN
    paper_pm: float = NAN  # the paper's printed +/- (spread across bands): the paper's own quantity
    ours_pm: float = NAN  # the same across-band statistic of ours
    paper_se: float = NAN  # the paper's Monte Carlo SE, if it printed one (it never does)
    sets: tuple = ()
    items: tuple = ()  # labels of the components that decide a count
    item_values: np.ndarray | None = None  # (R, len(items)) bool
    item_what: str = ""
    discrete: bool = False  # takes few values (a band, a count, a choice)
    mc: str = "resampled"
    missing: str = ""
    note: str = ""
    sign: str = ""
    where: str = ""
    unit: str = ""
    decimals: int = 3
    kind: str = "continuous"
    scale: str = "ip_ratio"
    margin_ref: float = 1.0
    reading: float = NAN
    resolution: float = NAN
    legacy: np.ndarray | None = None
    legacy_rule: str = ""  # the previous rule's rule, if not ``rule`` ("report": it judged no paper value)
    item_detail: tuple = ()  # per item, for the data as run (e.g. a band's p-value)
    statement: str = ""  # category: what the paper states


@dataclass(frozen=True)
class Claim:
    """A registered claim: its number, where the paper makes it, what it says, and its function."""

    number: int
    section: str
    text: str  # placeholders: {alpha} {beta} {sigma_r} (best fit), {low} {high} (windows)
    evaluate: Callable[[Evidence, str, Context], list[Measure]]


# --------------------------------------------------------------------------- vectorised curve quantities


def window_mean(mean: np.ndarray, centers, window) -> np.ndarray:
    """Mean over the bands strictly inside ``window`` of each row of ``mean`` (R, n_bands)."""
    return np.asarray(mean)[..., window_mask(centers, *window)].mean(axis=-1)


def _banded(mean: np.ndarray, human, sign: str) -> np.ndarray:
    d = np.asarray(mean) - np.asarray(human)
    return d if sign == "sim_minus_human" else -d


def linear_slope(y: np.ndarray, x) -> np.ndarray:
    """Least-squares slope of each row of ``y`` against ``x`` (``np.polyfit(x, y, 1)[0]``)."""
    x = np.asarray(x, dtype=float)
    xc = x - x.mean()
    return (np.asarray(y) - np.asarray(y).mean(axis=-1, keepdims=True)) @ xc / (xc @ xc)


def _across(values, ctx: Context) -> float:
    """Half-width of the across-band CI (the paper's "±") of one curve's window values."""
    return mean_ci(values, ctx.ci_method, ctx.confidence)[1]


def _pset_label(alpha, beta, sigma_r) -> str:
    return f"α {alpha:g}, β {beta:g}, σr {sigma_r:g}"


def _missing(quantity: str, why: str, **kw) -> Measure:
    return Measure(quantity, missing=why, **kw)


def _count(quantity: str, flags: np.ndarray, items: tuple, item_what: str, **kw) -> Measure:
    """A count claim: how many of ``items`` are ``item_what`` in each replicate (``flags``: (R, len(items))
    bool), a discrete category quantity printed without decimals."""
    return Measure(
        quantity,
        flags.sum(axis=-1).astype(float),
        items=items,
        item_values=flags,
        item_what=item_what,
        decimals=0,
        discrete=True,
        kind="category",
        **kw,
    )


def _se(entry: Mapping) -> float:
    v = entry.get("mc_se")
    return NAN if v is None else float(v)


# --------------------------------------------------------------------------- claims 1-13


def com_height(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """1: the CoM height stays near its upright value (range over every set of the body)."""
    e = claim_values(ctx.paper, 1)["com_height_m"]
    sel = [(s, c) for s, c in ev.select(body) if c.com_z is not None]
    upright = [s.com_height for s, _ in sel if math.isfinite(s.com_height)]
    kw = dict(
        paper=float(e["value"]),
        reading=float(np.mean(upright)) if upright else NAN,
        rule="within",
        threshold=COM_TOLERANCE_M,
        unit="m",
        decimals=4,
        where=e["where"],
        kind="category",
        statement=f"within {1000 * COM_TOLERANCE_M:g} mm of the upright CoM height ('did not deviate far from "
        f"{e['value']:g} m')",
    )
    names = ("com_z_min", "com_z_max")
    if not sel:
        return [_missing(q, "no sets", **kw) for q in names]
    k = min(c.com_z.shape[0] for _, c in sel)
    z = np.stack([c.com_z[:k] for _, c in sel])  # (sets, k, 2)
    resampled = k == ev.size
    kw.update(
        sets=tuple(s.pset for s, _ in sel),
        mc="resampled" if resampled else "unavailable",
        note="" if resampled else "not resampled: bands.parquet keeps no per-trial CoM extremes",
    )
    return [Measure(names[0], z[:, :, 0].min(axis=0), **kw), Measure(names[1], z[:, :, 1].max(axis=0), **kw)]


def human_asymptote(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """2: the human 3-8 Hz asymptote (the published curve: no Monte Carlo; body-independent)."""
    e = claim_values(ctx.paper, 2)["human_asymptote"]
    v = np.asarray(ev.human)[window_mask(ev.centers, *ctx.high_window)]
    m, half = mean_ci(v, ctx.ci_method, ctx.confidence)
    variants = {
        "t_(N-1)·SD/√N": mean_ci(v, "t", ctx.confidence)[1],
        "z·SD/√N": mean_ci(v, "normal", ctx.confidence)[1],
        "z·SD/√(N-1)": _st.norm.ppf(0.5 + ctx.confidence / 2) * v.std(ddof=1) / math.sqrt(v.size - 1),
    }
    nd = int(e.get("decimals", 3))
    same = [k for k, h in variants.items() if round(h, nd) == round(e["pm"], nd)]
    note = (
        f"the paper's ± {e['pm']:.{nd}f}: "
        + ", ".join(f"{k} = {h:.4f}" for k, h in variants.items())
        + (f"; only {', '.join(same)} rounds to it" if same else "; none rounds to it")
    )
    return [
        Measure(
            "asymptote",
            np.array([m]),
            paper=float(e["value"]),
            rule="rounding",
            decimals=nd,
            paper_pm=float(e["pm"]),
            ours_pm=half,
            mc="none",
            note=note,
            where=e["where"],
            scale="printed",
        )
    ]


def best_fit_asymptote(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """3: the best-fit set's simulated 3-8 Hz asymptote."""
    e = claim_values(ctx.paper, 3)["sim_asymptote"]
    kw = dict(paper=float(e["value"]), paper_pm=float(e["pm"]), paper_se=_se(e), where=e["where"])
    hit = ev.find(body, *ctx.best)
    if hit is None:
        return [_missing("asymptote", f"set not run ({_pset_label(*ctx.best)})", **kw)]
    s, c = hit
    sel = window_mask(ev.centers, *ctx.high_window)
    hm = float(np.mean(np.asarray(ev.human)[sel]))
    d = signed(claim_values(ctx.paper, 4)["diff_high"]["value"], "sim_minus_human", ctx.paper)
    note = (
        f"the paper's {e['value']:.3f} = human asymptote {hm:.3f} + ({d:+.3f}, its best-fit "
        f"{ctx.labels()['high']} difference), to rounding"
        if round(hm + d, 3) == round(e["value"], 3)
        else ""
    )
    return [
        Measure(
            "asymptote",
            window_mean(c.mean, ev.centers, ctx.high_window),
            sets=(s.pset,),
            ours_pm=_across(c.mean[0][sel], ctx),
            note=note,
            **kw,
        )
    ]


def best_fit_differences(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """4: the best-fit set's average differences from the human curve over both windows."""
    entries = claim_values(ctx.paper, 4)
    hit = ev.find(body, *ctx.best)
    out = []
    for key, window in (("diff_low", ctx.low_window), ("diff_high", ctx.high_window)):
        e = entries[key]
        kw = dict(
            paper=signed(e["value"], ctx.sign, ctx.paper),
            paper_pm=float(e["pm"]),
            paper_se=_se(e),
            sign=e["sign"],
            where=e["where"],
        )
        if hit is None:
            out.append(_missing(key, f"set not run ({_pset_label(*ctx.best)})", **kw))
            continue
        s, c = hit
        d = _banded(c.mean[0], ev.human, ctx.sign)[window_mask(ev.centers, *window)]
        out.append(
            Measure(
                key,
                window_difference(c.mean, ev.human, ev.centers, window, ctx.sign),
                sets=(s.pset,),
                ours_pm=_across(d, ctx),
                **kw,
            )
        )
    return out


def significant_bands(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """5: every band of the best-fit set differs significantly from the CoM height (one-sample t-test)."""
    e = claim_values(ctx.paper, 5)["significant_bands"]
    nb = len(ev.centers)
    kw = dict(
        paper=float(nb if e["value"] == "all" else e["value"]),
        where=e["where"],
        note=f"the paper: all {e['of']} bands; the human half of the claim cannot be checked from a "
        "median curve (no per-subject data)",
    )
    hit = ev.find(body, *ctx.best)
    if hit is None:
        return [
            _missing("significant_bands", f"set not run ({_pset_label(*ctx.best)})", kind="category", decimals=0, **kw)
        ]
    s, c = hit
    p = c.p_value(1.0)
    sig = p < float(e["level"])
    return [
        _count(
            "significant_bands",
            sig,
            tuple(f"{f:g} Hz" for f in ev.centers),
            "significant",
            sets=(s.pset,),
            item_detail=tuple(f"p {v:.2g}" for v in p[0]),
            statement=f"all {nb} bands significant at p < {e['level']:g}",
            **kw,
        )
    ]


def _crossings(ev: Evidence, body: str, cases: Sequence, where: str) -> list[Measure]:
    """Crossing of each ``(quantity, alpha, beta, sigma_r, paper value or NaN[, note])``: the interpolated
    crossing (continuous), the paper's band centre read as the middle of the band below it."""
    out = []
    width = float(ev.centers[1] - ev.centers[0])
    for q, a, b, s_r, pv, *extra in cases:
        rule = "report" if math.isnan(pv) else "z"
        legacy_rule = "report" if extra else ""  # a reading of ours: the previous rule judged no paper value
        reading, _ = band_reading(pv, width)
        hit = ev.find(body, a, b, s_r)
        if hit is None:
            out.append(
                _missing(
                    q,
                    f"set not run ({_pset_label(a, b, s_r)})",
                    paper=pv,
                    rule=rule,
                    unit="Hz",
                    decimals=2,
                    where=where,
                    scale="crossing_hz",
                )
            )
            continue
        s, c = hit
        band, interpolated = crossing_frequency(c.mean, ev.centers)
        out.append(
            Measure(
                q,
                interpolated,
                paper=pv,
                rule=rule,
                sets=(s.pset,),
                unit="Hz",
                decimals=2,
                where=where,
                scale="crossing_hz",
                reading=reading,
                resolution=width,
                legacy=band,
                legacy_rule=legacy_rule,
                note="; ".join(
                    [f"first band below 1: {band[0]:g} Hz (as the paper reports crossings; the previous rule's value)"]
                    + extra
                ),
            )
        )
    return out


def alpha_crossing(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """6: the crossing frequency moves down as alpha grows (alpha 1e-4 reported beside the paper's two)."""
    e = claim_values(ctx.paper, 6)["crossing_hz"]
    _, b, s = ctx.best
    cases = [(f"crossing_hz alpha={a:g}", a, b, s, pv) for a, pv in points(e, "alpha")]
    printed = dict(points(e, "alpha"))
    for a in e.get("also_report_alpha", []):
        src = next((p for p, r in MISPRINT_ALPHA.items() if np.isclose(r, a) and p in printed), None)
        if src is None:
            cases.append((f"crossing_hz alpha={a:g}", a, b, s, NAN))
        else:
            why = f"the paper's 'α = {src:g} → {printed[src]:g} Hz' read as α = {a:g} (likely misprint)"
            cases.append((f"crossing_hz alpha={a:g}", a, b, s, printed[src], why))
    return _crossings(ev, body, cases, e["where"])


def beta_crossing(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """7: the crossing frequency moves up as beta falls."""
    e = claim_values(ctx.paper, 7)["crossing_hz"]
    a, _, s = ctx.best
    return _crossings(ev, body, [(f"crossing_hz beta={b:g}", a, b, s, pv) for b, pv in points(e, "beta")], e["where"])


def _best_beta(sweep, absdiff, e, ctx: Context) -> Measure:
    """8a: the beta of the smallest low-window |difference| among the betas run."""
    if len(sweep) < 2:
        return _missing(
            "best_beta_low",
            "fewer than two β at the best fit's α and σr",
            paper=float(e["value"]),
            rule="category",
            kind="category",
            where=e["where"],
        )
    lows = np.stack([absdiff(s.beta, ctx.low_window)[1] for s, _ in sweep], axis=-1)
    betas = np.array([s.beta for s, _ in sweep])
    return Measure(
        "best_beta_low",
        betas[np.argmin(lows, axis=-1)],
        paper=float(e["value"]),
        rule="category",
        sets=tuple(s.pset for s, _ in sweep),
        decimals=2,
        discrete=True,
        kind="category",
        statement=f"β {e['value']:g} gives the smallest |difference|",
        where=e["where"],
        note="β with the smallest |difference| over "
        + ctx.labels()["low"]
        + " among "
        + ", ".join(f"{b:g}" for b in betas),
    )


def beta_differences(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """8: beta 0.2 has the smallest low-window |difference|; beta 0.2, 0.1 and 1 worsen the fit against 0.3."""
    E = claim_values(ctx.paper, 8)
    a, _, s_r = ctx.best
    sweep = sorted(ev.select(body, alpha=a, sigma_r=s_r), key=lambda sc: sc[0].beta)

    def absdiff(b, window):
        hit = next(((s, c) for s, c in sweep if np.isclose(s.beta, b, rtol=1e-6, atol=0)), None)
        if hit is None:
            return None, None
        return hit[0].pset, np.abs(window_difference(hit[1].mean, ev.human, ev.centers, window, ctx.sign))

    out = [_best_beta(sweep, absdiff, E["best_beta_low"], ctx)]
    e = E["abs_diff_low_best_beta"]
    p, v = absdiff(float(e["beta"]), ctx.low_window)
    q = f"abs_diff_low beta={e['beta']:g}"
    out.append(
        _missing(q, f"β {e['beta']:g} not run", paper=float(e["value"]), where=e["where"])
        if p is None
        else Measure(q, v, paper=float(e["value"]), sets=(p,), sign=e["sign"], where=e["where"])
    )
    for key, window in (("worsen_high", ctx.high_window), ("worsen_low", ctx.low_window)):
        e = E[key]
        p0, v0 = absdiff(float(e["reference_beta"]), window)
        for b, pv in points(e, "beta"):
            q = f"{key} beta={b:g}"
            p1, v1 = absdiff(b, window)
            out.append(
                _missing(q, f"β {b:g} or {e['reference_beta']:g} not run", paper=pv, where=e["where"])
                if p0 is None or p1 is None
                else Measure(
                    q,
                    v1 - v0,
                    paper=pv,
                    sets=(p1, p0),
                    sign=e["sign"],
                    where=e["where"],
                    note=f"|difference(β {b:g})| − |difference(β {e['reference_beta']:g})|",
                )
            )
    return out


def sigma_asymptote_change(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """9: relative change of the 3-8 Hz asymptote against the best fit, for sigma_r 2 and 0.5."""
    e = claim_values(ctx.paper, 9)["asymptote_change"]
    a, b, s0 = ctx.best
    ref = ev.find(body, a, b, s0)
    out = []
    for s_r, pv in points(e, "sigma_r"):
        q, hit = f"asymptote_change sigma_r={s_r:g}", ev.find(body, a, b, s_r)
        if hit is None or ref is None:
            out.append(_missing(q, f"set not run (σr {s_r:g} or the best fit)", paper=pv, where=e["where"]))
            continue
        v = (
            window_mean(hit[1].mean, ev.centers, ctx.high_window)
            / window_mean(ref[1].mean, ev.centers, ctx.high_window)
            - 1.0
        )
        out.append(
            Measure(
                q,
                v,
                paper=pv,
                sets=(hit[0].pset, ref[0].pset),
                sign=e["sign"],
                where=e["where"],
                note="asymptote(σr) / asymptote(best fit) − 1",
                scale="relative",
                margin_ref=float(claim_values(ctx.paper, 3)["sim_asymptote"]["value"]),
                resolution=0.01,  # printed as whole percent
            )
        )
    return out


def sigma_differences(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """10: the 3-8 Hz difference from the human curve for sigma_r 2, 0.5 and 0.9."""
    e = claim_values(ctx.paper, 10)["diff_high"]
    a, b, _ = ctx.best
    out = []
    for s_r, pv in points(e, "sigma_r"):
        q, hit = f"diff_high sigma_r={s_r:g}", ev.find(body, a, b, s_r)
        kw = dict(paper=signed(pv, ctx.sign, ctx.paper), sign=e["sign"], where=e["where"])
        if hit is None:
            out.append(_missing(q, f"set not run ({_pset_label(a, b, s_r)})", **kw))
            continue
        s, c = hit
        d = _banded(c.mean[0], ev.human, ctx.sign)[window_mask(ev.centers, *ctx.high_window)]
        out.append(
            Measure(
                q,
                window_difference(c.mean, ev.human, ev.centers, ctx.high_window, ctx.sign),
                sets=(s.pset,),
                ours_pm=_across(d, ctx),
                **kw,
            )
        )
    return out


def single_pendulum(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """11: the single inverted pendulum's IP stays above its CoM at high frequency, for every controller."""
    e = claim_values(ctx.paper, 11)["ip_above_com"]
    q = "min_ip_minus_c_m"
    kw = dict(
        rule="above",
        threshold=0.0,
        unit="m",
        where=e["where"],
        kind="category",
        statement=f"IP above c for every controller at every band ≥ {HIGH_FREQUENCY_HZ:g} Hz",
    )
    sp = ev.study.single
    if ev.single_ip is None or sp is None:
        return [_missing(q, "Appendix 1 not available", **kw)]
    f, ip = ev.single_ip
    top = ip[..., np.asarray(f) >= HIGH_FREQUENCY_HZ - 1e-9] - sp.c  # (R, k, bands >= 5 Hz)
    if top.shape[-1] == 0:
        return [_missing(q, f"no band at or above {HIGH_FREQUENCY_HZ:g} Hz", **kw)]
    per_alpha = top.min(axis=-1)
    items = tuple(f"α {a:g}" for a in sp.alphas) if per_alpha.shape[-1] == len(sp.alphas) else ("closed form",)
    note = (
        f"App. 1 body (independent of the body model): c = {sp.c:.3f} m, c + j/(mc) = "
        f"{sp.ip_high_frequency:.3f} m; minimum over controllers and bands ≥ {HIGH_FREQUENCY_HZ:g} Hz; "
        "replicates drawn from each band's mean and SE (no per-trial rows), so the minimum of noisy values "
        "puts the bootstrap below ours"
    )
    return [
        Measure(q, per_alpha.min(axis=-1), items=items, item_values=per_alpha > 0, item_what="above c", note=note, **kw)
    ]


def dip_bounds(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """12: the DIP's high-frequency IP lies between its sigma_r = 0 and sigma_r = inf curves, both below the CoM."""
    e = claim_values(ctx.paper, 12)["between_bounds"]
    a, b, _ = ctx.best
    bd = ev.study.bounds_for(body, a, b)
    if bd is None:
        return [
            _missing(q, "bounds not computed", where=e["where"], rule=r, kind="category")
            for q, r in (("max_bound_ratio", "below"), ("curves_inside_bounds", "z"))
        ]
    lo_w, hi_w = ctx.high_window
    keep = (bd.f_hz > lo_w) & (bd.f_hz < hi_w)
    f, b0, binf = bd.f_hz[keep], bd.sigma_r_0[keep], bd.sigma_r_inf[keep]
    top = float(np.max(np.maximum(b0, binf)))
    out = [
        Measure(
            "max_bound_ratio",
            np.array([top]),
            rule="below",
            threshold=1.0,
            mc="none",
            where=e["where"],
            kind="category",
            statement="both bounds below the CoM (IP/CoM < 1)",
            note=f"largest of both bounds over {ctx.labels()['high']} (IP/CoM, closed form)",
        )
    ]
    sel = window_mask(ev.centers, *ctx.high_window)
    fc = np.asarray(ev.centers)[sel]
    lo_i, hi_i = np.interp(fc, f, np.minimum(b0, binf)), np.interp(fc, f, np.maximum(b0, binf))
    tested = ev.select(body, alpha=a, beta=b)
    if not tested:
        return out + [
            _missing("curves_inside_bounds", "no σr sets at the best fit's α and β", where=e["where"], kind="category")
        ]
    inside = []
    for _, c in tested:
        half = c.ci_half(ctx.confidence)[:, sel]
        m = c.mean[:, sel]
        inside.append(np.all((m + half >= lo_i) & (m - half <= hi_i), axis=-1))
    inside = np.stack(inside, axis=-1)
    out.append(
        _count(
            "curves_inside_bounds",
            inside,
            tuple(f"σr {s.sigma_r:g}" for s, _ in tested),
            "inside",
            paper=float(len(tested)),
            sets=tuple(s.pset for s, _ in tested),
            statement=f"every σr curve ({len(tested)}) between the bounds",
            where=e["where"],
            note="a curve is inside if its per-band CI meets the bounds at every band of the window",
        )
    )
    return out


def decreasing(ev: Evidence, body: str, ctx: Context) -> list[Measure]:
    """13: the IP height decreases with frequency for every tested set."""
    e = claim_values(ctx.paper, 13)["decreasing"]
    sets = ev.select(body)
    if not sets:
        return [_missing("decreasing_sets", "no sets", where=e["where"], kind="category")]
    f = np.asarray(ev.centers, dtype=float)
    dec = np.stack(
        [
            (linear_slope(c.mean, f) < 0)
            & (c.mean[:, :TREND_BANDS].mean(axis=-1) > c.mean[:, -TREND_BANDS:].mean(axis=-1))
            for _, c in sets
        ],
        axis=-1,
    )
    return [
        _count(
            "decreasing_sets",
            dec,
            tuple(s.pset for s, _ in sets),
            "decreasing",
            paper=float(len(sets)),
            sets=tuple(s.pset for s, _ in sets),
            statement=f"every tested set ({len(sets)}) decreasing",
            where=e["where"],
            note=f"decreasing: linear trend < 0 and the first {TREND_BANDS} bands above the last {TREND_BANDS}",
        )
    ]


CLAIMS: tuple[Claim, ...] = (
    Claim(1, "Results", "the simulated CoM height does not deviate far from its upright value", com_height),
    Claim(2, "Fig. 4 caption", "human {high} asymptote of IP/CoM", human_asymptote),
    Claim(
        3,
        "Fig. 4 caption",
        "best-fit set (α {alpha}, β {beta}, σr {sigma_r}): simulated {high} asymptote",
        best_fit_asymptote,
    ),
    Claim(
        4,
        "Results",
        "best-fit set: average difference from the human curve over {low} and {high}",
        best_fit_differences,
    ),
    Claim(
        5,
        "Fig. 4 caption",
        "every band of the best-fit set differs significantly from the CoM height (one-sample t-test)",
        significant_bands,
    ),
    Claim(
        6,
        "Effect of α",
        "the crossing frequency (where the IP height falls below the CoM; the paper reports the centre of the "
        "first band below, we interpolate) falls as α grows (β {beta}, σr {sigma_r}); the paper's α 1e4 → 3.9 Hz "
        "is also judged as α 1e-4 (likely misprint)",
        alpha_crossing,
    ),
    Claim(
        7,
        "Effect of β",
        "the crossing frequency (interpolated; the paper: first band below the CoM) rises as β falls "
        "(α {alpha}, σr {sigma_r})",
        beta_crossing,
    ),
    Claim(
        8,
        "Effect of β",
        "which β gives the smallest {low} |difference|, and how much smaller and larger β worsen "
        "the |difference| against the best fit's β (α {alpha}, σr {sigma_r})",
        beta_differences,
    ),
    Claim(
        9,
        "Effect of σr",
        "more ankle noise raises, more hip noise lowers the {high} asymptote, relative to the best fit",
        sigma_asymptote_change,
    ),
    Claim(
        10,
        "Effect of σr, Fig. 5e",
        "{high} difference from the human curve as σr varies (α {alpha}, β {beta})",
        sigma_differences,
    ),
    Claim(
        11,
        "App. 1",
        "single inverted pendulum: the IP tends to c + j/(mc) > c at high frequency for any controller",
        single_pendulum,
    ),
    Claim(
        12,
        "App. 4",
        "the DIP's high-frequency IP lies between the σr = 0 and σr = ∞ curves, both below the CoM",
        dip_bounds,
    ),
    Claim(13, "Introduction, Discussion", "the IP height decreases with frequency for every tested set", decreasing),
)
