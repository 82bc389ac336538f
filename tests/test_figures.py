"""Figures 4, 5, 6 and A1 (dipbalance.figures) on small synthetic tables.

The tables are built here with the columns of the workflow artifacts
(see dipbalance.stages), not read from a workflow run.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from dipbalance import figures as F  # noqa: E402
from dipbalance.io import write_table  # noqa: E402

CENTERS = np.round(np.arange(0.5, 7.9 + 1e-9, 0.2), 9)
GRID = np.round(np.arange(0.2, 8.0 + 1e-9, 0.1), 9)
BEST = {"alpha": 1.0e6, "beta": 0.3, "sigma_r": 0.9}
# low resolution keeps the tests fast (and exercises the style override)
FIGCFG = {"body_model": "table1", "best_fit": BEST, "formats": ["png", "pdf"], "style": {"dpi": 50}}
COMP = {"low_window": [1.2, 2.6], "high_window": [3.0, 8.0], "sign": "sim_minus_human", "ci_method": "t",
        "confidence": 0.95}
MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-", "svg": b"<?xml"}


def pset_id(body, a, b, s):
    return f"{body}/alpha={a:g}_beta={b:g}_sigma_r={s:g}"


def shape(f, a, b, s):
    """A smooth IP/CoM-like curve: high at low frequency, an asymptote below 1."""
    asym = 0.3 + 0.1 * s + 0.05 * np.log10(a + 1) / 6
    return asym + (2.5 - asym) * np.exp(-(np.asarray(f) - 0.5) / (0.8 + b))


def make_tables(sets, failed=()):
    """(summary, comparison, curves) for ``sets`` = [(body, alpha, beta, sigma_r)]; ``failed`` psets fail."""
    summ, comp, curves, bounds = [], [], [], set()
    human = shape(CENTERS, 1e6, 0.3, 0.9) + 0.02
    comp.append({"pset": "human", "body_model": np.nan, "alpha": np.nan, "beta": np.nan, "sigma_r": np.nan,
                 "diff_low_mean": np.nan, "diff_low_ci95": np.nan, "diff_high_mean": np.nan,
                 "diff_high_ci95": np.nan, "asymptote_mean": 0.479, "asymptote_ci95": 0.029, "crossing_hz": 1.7,
                 "crossing_interp_hz": 1.62, "status": "ok"})
    for body, a, b, s in sets:
        p = pset_id(body, a, b, s)
        base = {"pset": p, "body_model": body, "alpha": a, "beta": b, "sigma_r": s}
        ok = p not in failed
        m = shape(CENTERS, a, b, s) if ok else np.full(CENTERS.size, np.nan)
        summ.append(pd.DataFrame({**base, "f_center_hz": CENTERS, "n_trials": 4 if ok else 0, "ip_ratio_mean": m,
                                  "ip_ratio_sd": 0.1, "ip_ratio_ci95_low": m - 0.05, "ip_ratio_ci95_high": m + 0.05,
                                  "t_stat": 1.0, "p_value": 0.5, "ip_m_mean": m * 0.97, "com_z_mean": 0.967,
                                  "com_z_min": 0.966, "com_z_max": 0.968,
                                  "status": "ok" if ok else "failed (4 of 4 trials): diverged"}))
        d = m - human if ok else np.zeros(CENTERS.size)
        comp.append({**base, "diff_low_mean": np.nanmean(d[:8]), "diff_low_ci95": 0.04,
                     "diff_high_mean": np.nanmean(d[13:]), "diff_high_ci95": 0.02,
                     "asymptote_mean": np.mean(m[13:]) if ok else np.nan, "asymptote_ci95": 0.02, "crossing_hz": 1.5,
                     "crossing_interp_hz": 1.45, "status": "ok" if ok else "failed (4 of 4 trials): diverged"})
        roles = [(s, "set")]
        if (body, a, b) not in bounds:
            bounds.add((body, a, b))
            roles += [(0.0, "bound_sigma_r_0"), (np.inf, "bound_sigma_r_inf")]
        for sig, role in roles:
            sv = 0.0 if np.isinf(sig) else (5.0 if sig == 0 else sig)
            cb = {**base, "pset": p if role == "set" else "", "sigma_r": sig, "role": role}
            v = shape(GRID, a, b, sv) * (1 + 2 * np.exp(-GRID * 3))
            curves.append(pd.DataFrame({**cb, "kind": "pointwise", "f_hz": GRID, "ip_m": v, "ip_ratio": v}))
            if role == "set":
                vb = shape(CENTERS, a, b, s) * 1.01
                curves.append(pd.DataFrame({**cb, "kind": "band_weighted", "f_hz": CENTERS, "ip_m": vb,
                                            "ip_ratio": vb}))
    return (pd.concat(summ, ignore_index=True), pd.DataFrame(comp), pd.concat(curves, ignore_index=True),
            pd.DataFrame({"f_center_hz": CENTERS, "ip_ratio": human}))


def full_sets():
    sets = [("table1", a, b, 0.9) for a in (1e-4, 1e6) for b in (0.1, 0.3, 1.0)]
    sets += [("table1", a, 0.3, s) for a in (1e-4, 1e6) for s in (0.5, 2.0)]
    sets += [("authors_code", 1e6, 0.3, 0.9)]
    return sets


def write_inputs(tmp_path, sets, failed=()):
    summ, comp, curves, human = make_tables(sets, failed)
    paths = {k: tmp_path / n for k, n in (("summary", "ip_summary.parquet"), ("comparison", "human_comparison.csv"),
                                          ("curves", "ip_curves.parquet"), ("human", "human.csv"))}
    write_table(summ, paths["summary"])
    write_table(comp, paths["comparison"])
    write_table(curves, paths["curves"])
    (tmp_path / "human.csv").write_text("# synthetic human curve\n" + human.to_csv(index=False))
    return paths


def check_outputs(outputs):
    for p in outputs:
        ext = p.suffix[1:]
        assert p.stat().st_size > 1000, p
        assert p.read_bytes()[:len(MAGIC[ext])] == MAGIC[ext], p
    leftovers = [q.name for q in outputs[0].parent.iterdir() if ".tmp." in q.name]
    assert not leftovers, leftovers


def outs(tmp_path, name, formats=("png",)):
    return [tmp_path / "figures" / f"{name}.{e}" for e in formats]


def has_note(fig, pset):
    return any(f"failed: {pset}" in t for t in F.figure_texts(fig))


# ----------------------------------------------------------------------------- files and formats
def test_fig4_writes_every_format(tmp_path):
    p = write_inputs(tmp_path, full_sets())
    o = outs(tmp_path, "fig4", ("png", "pdf", "svg"))
    fig = F.render_fig4(p["summary"], p["comparison"], p["curves"], p["human"], FIGCFG, COMP, o)
    check_outputs(o)
    texts = " ".join(F.figure_texts(fig))
    assert "0.479 ± 0.029" in texts  # human asymptote annotated
    assert "table1" in texts and "authors_code" in texts  # both body models with the best-fit set
    assert "failed:" not in texts


def test_fig5_writes_every_format(tmp_path):
    p = write_inputs(tmp_path, full_sets())
    o = outs(tmp_path, "fig5", ("png", "pdf"))
    fig = F.render_fig5(p["summary"], p["comparison"], p["curves"], FIGCFG, COMP, o)
    check_outputs(o)
    assert len(fig.axes) == 5
    assert "failed:" not in " ".join(F.figure_texts(fig))


def test_fig6_writes_every_format_one_panel_per_body(tmp_path):
    p = write_inputs(tmp_path, full_sets())
    o = outs(tmp_path, "fig6", ("svg", "png"))
    fig = F.render_fig6(p["curves"], FIGCFG, o)
    check_outputs(o)
    assert len(fig.axes) == 2  # table1 and authors_code both have alpha = 1e6, beta = 0.3
    labels = " ".join(F.figure_texts(fig))
    assert "hip noise only" in labels and "ankle noise only" in labels


def test_figA1_writes_every_format(tmp_path):
    c, m, j = 0.967, 69.18, 9.69
    sim = [pd.DataFrame({"kind": "simulated", "alpha": a, "f_hz": CENTERS, "ip_m": c * (1.15 + 1 / CENTERS ** 2),
                         "ip_m_se": 0.01, "ip_ratio": 1.15 + 1 / CENTERS ** 2, "n_trials": 3}) for a in (1.0, 1e6)]
    cf = pd.DataFrame({"kind": "closed_form", "alpha": np.nan, "f_hz": GRID, "ip_m": c * (1.15 + 1 / GRID ** 2),
                       "ip_m_se": 0.0, "ip_ratio": 1.15 + 1 / GRID ** 2, "n_trials": 0})
    path = tmp_path / "single_pendulum_ip.parquet"
    write_table(pd.concat(sim + [cf], ignore_index=True), path,
                metadata={"m": m, "c": c, "j": j, "g": 9.81, "ip_high_frequency": c + j / (m * c)})
    o = outs(tmp_path, "figA1", ("pdf", "png"))
    fig = F.render_figA1(path, FIGCFG, o)
    check_outputs(o)
    expected = (c + j / (m * c)) / c
    assert any(np.isclose(line.get_ydata()[0], expected) for line in fig.axes[0].lines
               if len(line.get_ydata()) == 2 and line.get_ydata()[0] == line.get_ydata()[1])


# ----------------------------------------------------------------------------- failed sets
def test_failed_best_fit_set_is_named_in_fig4(tmp_path):
    bad = pset_id("authors_code", 1e6, 0.3, 0.9)
    summ, comp, curves, human = make_tables(full_sets(), failed={bad})
    fig = F.plot_fig4(summ, comp, curves, human, FIGCFG, COMP)
    assert has_note(fig, bad)
    assert not has_note(fig, pset_id("table1", 1e6, 0.3, 0.9))
    F.save_figure(fig, outs(tmp_path, "fig4"))
    check_outputs(outs(tmp_path, "fig4"))


def test_failed_sweep_set_is_named_in_fig5_and_fig6(tmp_path):
    bad = pset_id("table1", 1e6, 0.3, 2.0)
    summ, comp, curves, human = make_tables(full_sets(), failed={bad})
    fig = F.plot_fig5(summ, comp, curves, FIGCFG, COMP)
    assert has_note(fig, bad)
    # its sweep line is not drawn: no legend entry for sigma_r = 2 in panel c
    assert not any("2" == t.get_text().split("= ")[-1] for t in fig.axes[2].get_legend().get_texts())
    fig6 = F.plot_fig6(curves, FIGCFG, summary=summ)
    assert has_note(fig6, bad)


# ----------------------------------------------------------------------------- tiny studies
def test_fig5_single_set_per_sweep(tmp_path):
    sets = [("table1", BEST["alpha"], BEST["beta"], BEST["sigma_r"])]
    p = write_inputs(tmp_path, sets)
    o = outs(tmp_path, "fig5")
    fig = F.render_fig5(p["summary"], p["comparison"], p["curves"], FIGCFG, COMP, o)
    check_outputs(o)
    for ax in fig.axes[:3]:  # the one set appears in each of a-c
        assert any("best fit" in t.get_text() for t in ax.get_legend().get_texts())
    fig6 = F.render_fig6(p["curves"], FIGCFG, outs(tmp_path, "fig6"))
    assert len(fig6.axes) == 1


def test_fig5_and_fig4_with_no_matching_set(tmp_path):
    sets = [("authors_code", 1e4, 1.0, 0.5)]  # nothing of table1, no best-fit set
    summ, comp, curves, human = make_tables(sets)
    fig5 = F.plot_fig5(summ, comp, curves, FIGCFG, COMP)
    assert sum("no set" in t for t in F.figure_texts(fig5)) == 5
    fig4 = F.plot_fig4(summ, comp, curves, human, FIGCFG, COMP)
    assert any("no best-fit set" in t for t in F.figure_texts(fig4))
    fig6 = F.plot_fig6(curves, FIGCFG)
    assert any("no closed-form curves" in t for t in F.figure_texts(fig6))
    F.save_figure(fig5, outs(tmp_path, "fig5"))
    check_outputs(outs(tmp_path, "fig5"))


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_save_figure_is_atomic_and_reproducible(tmp_path, fmt):
    summ, comp, curves, human = make_tables([("table1", 1e6, 0.3, 0.9)])
    a, b = tmp_path / "a" / f"f.{fmt}", tmp_path / "b" / f"f.{fmt}"
    F.save_figure(F.plot_fig6(curves, FIGCFG), [a])
    F.save_figure(F.plot_fig6(curves, FIGCFG), [b])  # a rerun of the rule
    check_outputs([a])
    assert a.read_bytes() == b.read_bytes()  # no creation date, stable ids
