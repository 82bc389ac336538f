"""Figures 4, 5, 6 and A1, the fit heat map and the tornado chart on small synthetic tables.

The plotting functions (:mod:`dipbalance.plots`) get in-memory DataFrames; the
rule adapters (:mod:`dipbalance.pipeline.figures`) get files written here with
the columns of the workflow artifacts (see :mod:`dipbalance.pipeline`), not
read from a workflow run.
"""

from __future__ import annotations

import ast
import builtins
import io
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from fit_helpers import sensitivity_table  # noqa: E402
from human_reference import COMPARISON as COMP  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import dipbalance.plots  # noqa: E402
from dipbalance.io import write_json, write_table  # noqa: E402
from dipbalance.pipeline import figures as R  # noqa: E402
from dipbalance.pipeline.job import Job
from dipbalance.plots import fit as FP  # noqa: E402
from dipbalance.plots import paper as F  # noqa: E402
from dipbalance.plots.style import figure_texts, save_figure  # noqa: E402

PLOTS = Path(dipbalance.plots.__file__).parent
CENTERS = np.round(np.arange(0.5, 7.9 + 1e-9, 0.2), 9)
GRID = np.round(np.arange(0.2, 8.0 + 1e-9, 0.1), 9)
BEST = {"alpha": 1.0e6, "beta": 0.3, "sigma_r": 0.9}
# low resolution keeps the tests fast (and exercises the style override)
FIGCFG = {"body_model": "table1", "best_fit": BEST, "formats": ["png", "pdf"], "style": {"dpi": 50}}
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
    comp.append(
        {
            "pset": "human",
            "body_model": np.nan,
            "alpha": np.nan,
            "beta": np.nan,
            "sigma_r": np.nan,
            "diff_low_mean": np.nan,
            "diff_low_ci95": np.nan,
            "diff_high_mean": np.nan,
            "diff_high_ci95": np.nan,
            "asymptote_mean": 0.479,
            "asymptote_ci95": 0.029,
            "crossing_hz": 1.7,
            "crossing_interp_hz": 1.62,
            "status": "ok",
        }
    )
    for body, a, b, s in sets:
        p = pset_id(body, a, b, s)
        base = {"pset": p, "body_model": body, "alpha": a, "beta": b, "sigma_r": s}
        ok = p not in failed
        m = shape(CENTERS, a, b, s) if ok else np.full(CENTERS.size, np.nan)
        summ.append(
            pd.DataFrame(
                {
                    **base,
                    "f_center_hz": CENTERS,
                    "n_trials": 4 if ok else 0,
                    "ip_ratio_mean": m,
                    "ip_ratio_sd": 0.1,
                    "ip_ratio_ci95_low": m - 0.05,
                    "ip_ratio_ci95_high": m + 0.05,
                    "t_stat": 1.0,
                    "p_value": 0.5,
                    "ip_m_mean": m * 0.97,
                    "com_z_mean": 0.967,
                    "com_z_min": 0.966,
                    "com_z_max": 0.968,
                    "status": "ok" if ok else "failed (4 of 4 trials): diverged",
                }
            )
        )
        d = m - human if ok else np.zeros(CENTERS.size)
        comp.append(
            {
                **base,
                "diff_low_mean": np.nanmean(d[:8]),
                "diff_low_ci95": 0.04,
                "diff_high_mean": np.nanmean(d[13:]),
                "diff_high_ci95": 0.02,
                "asymptote_mean": np.mean(m[13:]) if ok else np.nan,
                "asymptote_ci95": 0.02,
                "crossing_hz": 1.5,
                "crossing_interp_hz": 1.45,
                "status": "ok" if ok else "failed (4 of 4 trials): diverged",
            }
        )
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
                curves.append(
                    pd.DataFrame({**cb, "kind": "band_weighted", "f_hz": CENTERS, "ip_m": vb, "ip_ratio": vb})
                )
    return (
        pd.concat(summ, ignore_index=True),
        pd.DataFrame(comp),
        pd.concat(curves, ignore_index=True),
        pd.DataFrame({"f_center_hz": CENTERS, "ip_ratio": human}),
    )


def full_sets():
    sets = [("table1", a, b, 0.9) for a in (1e-4, 1e6) for b in (0.1, 0.3, 1.0)]
    sets += [("table1", a, 0.3, s) for a in (1e-4, 1e6) for s in (0.5, 2.0)]
    sets += [("authors_code", 1e6, 0.3, 0.9)]
    return sets


def write_inputs(tmp_path, sets, failed=()):
    summ, comp, curves, human = make_tables(sets, failed)
    paths = {
        k: tmp_path / n
        for k, n in (
            ("summary", "ip_summary.parquet"),
            ("comparison", "human_comparison.csv"),
            ("curves", "ip_curves.parquet"),
            ("human", "human.csv"),
        )
    }
    write_table(summ, paths["summary"])
    write_table(comp, paths["comparison"])
    write_table(curves, paths["curves"])
    (tmp_path / "human.csv").write_text("# synthetic human curve\n" + human.to_csv(index=False))
    return paths


def check_outputs(outputs):
    for p in outputs:
        ext = p.suffix[1:]
        assert p.stat().st_size > 1000, p
        assert p.read_bytes()[: len(MAGIC[ext])] == MAGIC[ext], p
    leftovers = [q.name for q in outputs[0].parent.iterdir() if ".tmp." in q.name]
    assert not leftovers, leftovers


def outs(tmp_path, name, formats=("png",)):
    return [tmp_path / "figures" / f"{name}.{e}" for e in formats]


def _job(p, o):
    """The job of rule fig4 or fig5 on the tables ``p`` (:func:`write_inputs`), to the files ``o``."""
    return Job(p, {"figures": o}, {"figures": FIGCFG, "comparison": COMP})


def has_note(fig, pset):
    return any(f"failed: {pset}" in t for t in figure_texts(fig))


# ----------------------------------------------------------------------------- files and formats
def test_fig4_writes_every_format(tmp_path):
    p = write_inputs(tmp_path, full_sets())
    o = outs(tmp_path, "fig4", ("png", "pdf", "svg"))
    fig = R.render_fig4(_job(p, o))
    check_outputs(o)
    texts = " ".join(figure_texts(fig))
    assert "0.479 ± 0.029" in texts  # human asymptote annotated
    assert "table1" in texts and "authors_code" in texts  # both body models with the best-fit set
    assert "failed:" not in texts


def test_fig5_writes_every_format(tmp_path):
    p = write_inputs(tmp_path, full_sets())
    o = outs(tmp_path, "fig5", ("png", "pdf"))
    fig = R.render_fig5(_job(p, o))
    check_outputs(o)
    assert len(fig.axes) == 5
    assert "failed:" not in " ".join(figure_texts(fig))


def test_fig6_writes_every_format_one_panel_per_body(tmp_path):
    p = write_inputs(tmp_path, full_sets())
    o = outs(tmp_path, "fig6", ("svg", "png"))
    fig = R.render_fig6(Job({"curves": p["curves"]}, {"figures": o}, {"figures": FIGCFG}))
    check_outputs(o)
    assert len(fig.axes) == 2  # table1 and authors_code both have alpha = 1e6, beta = 0.3
    labels = " ".join(figure_texts(fig))
    assert "hip noise only" in labels and "ankle noise only" in labels


def test_figA1_writes_every_format(tmp_path):
    c, m, j = 0.967, 69.18, 9.69
    sim = [
        pd.DataFrame(
            {
                "kind": "simulated",
                "alpha": a,
                "f_hz": CENTERS,
                "ip_m": c * (1.15 + 1 / CENTERS**2),
                "ip_m_se": 0.01,
                "ip_ratio": 1.15 + 1 / CENTERS**2,
                "n_trials": 3,
            }
        )
        for a in (1.0, 1e6)
    ]
    cf = pd.DataFrame(
        {
            "kind": "closed_form",
            "alpha": np.nan,
            "f_hz": GRID,
            "ip_m": c * (1.15 + 1 / GRID**2),
            "ip_m_se": 0.0,
            "ip_ratio": 1.15 + 1 / GRID**2,
            "n_trials": 0,
        }
    )
    path = tmp_path / "single_pendulum_ip.parquet"
    write_table(
        pd.concat(sim + [cf], ignore_index=True),
        path,
        metadata={"m": m, "c": c, "j": j, "g": 9.81, "ip_high_frequency": c + j / (m * c)},
    )
    o = outs(tmp_path, "figA1", ("pdf", "png"))
    fig = R.render_figA1(Job({"table": path}, {"figures": o}, {"figures": FIGCFG}))
    check_outputs(o)
    expected = (c + j / (m * c)) / c
    assert any(
        np.isclose(line.get_ydata()[0], expected)
        for line in fig.axes[0].lines
        if len(line.get_ydata()) == 2 and line.get_ydata()[0] == line.get_ydata()[1]
    )


# ----------------------------------------------------------------------------- failed sets
def test_failed_best_fit_set_is_named_in_fig4(tmp_path):
    bad = pset_id("authors_code", 1e6, 0.3, 0.9)
    summ, comp, curves, human = make_tables(full_sets(), failed={bad})
    fig = F.plot_fig4(summ, comp, curves, human, FIGCFG, COMP)
    assert has_note(fig, bad)
    assert not has_note(fig, pset_id("table1", 1e6, 0.3, 0.9))
    save_figure(fig, outs(tmp_path, "fig4"))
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
    fig = R.render_fig5(_job(p, o))
    check_outputs(o)
    for ax in fig.axes[:3]:  # the one set appears in each of a-c
        assert any("best fit" in t.get_text() for t in ax.get_legend().get_texts())
    fig6 = R.render_fig6(Job({"curves": p["curves"]}, {"figures": outs(tmp_path, "fig6")}, {"figures": FIGCFG}))
    assert len(fig6.axes) == 1


def test_fig5_and_fig4_with_no_matching_set(tmp_path):
    sets = [("authors_code", 1e4, 1.0, 0.5)]  # nothing of table1, no best-fit set
    summ, comp, curves, human = make_tables(sets)
    fig5 = F.plot_fig5(summ, comp, curves, FIGCFG, COMP)
    assert sum("no set" in t for t in figure_texts(fig5)) == 5
    fig4 = F.plot_fig4(summ, comp, curves, human, FIGCFG, COMP)
    assert any("no best-fit set" in t for t in figure_texts(fig4))
    fig6 = F.plot_fig6(curves, FIGCFG)
    assert any("no closed-form curves" in t for t in figure_texts(fig6))
    save_figure(fig5, outs(tmp_path, "fig5"))
    check_outputs(outs(tmp_path, "fig5"))


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_save_figure_is_atomic_and_reproducible(tmp_path, fmt):
    summ, comp, curves, human = make_tables([("table1", 1e6, 0.3, 0.9)])
    a, b = tmp_path / "a" / f"f.{fmt}", tmp_path / "b" / f"f.{fmt}"
    save_figure(F.plot_fig6(curves, FIGCFG), [a])
    save_figure(F.plot_fig6(curves, FIGCFG), [b])  # a rerun of the rule
    check_outputs([a])
    assert a.read_bytes() == b.read_bytes()  # no creation date, stable ids


def test_save_figure_replaces_an_existing_file_only_on_success(tmp_path):
    target = tmp_path / "f.png"
    target.write_bytes(b"old figure")
    fig = Figure(figsize=(2, 2), dpi=40)
    fig.subplots().plot([0, 1], [1, 0])

    def broken(path, **_kw):  # writes part of the file, then fails as a full disk or a bad artist would
        Path(path).write_bytes(b"\x89PNG partial")
        raise RuntimeError("drawing failed")

    fig.savefig, good = broken, fig.savefig
    with pytest.raises(RuntimeError, match="drawing failed"):
        save_figure(fig, [target])
    assert target.read_bytes() == b"old figure"  # untouched
    assert sorted(q.name for q in tmp_path.iterdir()) == ["f.png"]  # no temporary file left

    fig.savefig = good
    save_figure(fig, [target])
    check_outputs([target])
    assert sorted(q.name for q in tmp_path.iterdir()) == ["f.png"]


def test_save_figure_checks_every_suffix_before_writing(tmp_path):
    fig = Figure(figsize=(2, 2), dpi=40)
    good, bad = tmp_path / "f.png", tmp_path / "f.docx"
    with pytest.raises(ValueError, match="docx"):
        save_figure(fig, [good, bad])
    assert not list(tmp_path.iterdir())


# ----------------------------------------------------------------------------- fit figures
FIT_BETAS, FIT_SIGMAS = (0.1, 0.3, 1.0), (0.5, 0.9, 2.0)


def fit_inputs(body):
    """A (beta, sigma_r) grid table and an optimum JSON of rule fit_grid for ``body``."""
    rows = [
        {
            "body_model": body,
            "alpha": 1e6,
            "beta": b,
            "sigma_r": s,
            "rmse": 0.05 + abs(np.log(b / 0.3 * s / 0.9)),
            "diff_low_mean": np.log(b / 0.3),
            "diff_high_mean": np.log(s / 0.9),
        }
        for b in FIT_BETAS
        for s in FIT_SIGMAS
    ]
    human = shape(CENTERS, 1e6, 0.3, 0.9)
    opt = {"body_model": body, "alpha": 1e6}
    curves = {"f_center_hz": list(CENTERS), "human": list(human)}
    for key, (b, s) in (("paper_procedure", (0.3, 0.9)), ("rmse", (0.3, 0.5)), ("paper_best_fit", (0.3, 0.9))):
        opt[key] = {"beta": b, "sigma_r": s, "rmse": 0.05}
        curves[key] = list(shape(CENTERS, 1e6, b, s))
    opt["curves"] = curves
    return pd.DataFrame(rows), opt


def test_heat_map_panels_and_markers():
    g1, o1 = fit_inputs("table1")
    g2, o2 = fit_inputs("authors_code")
    fig = FP.heat_map(pd.concat([g1, g2], ignore_index=True), [o1, o2], comparison=COMP)
    assert len(fig.axes) == 5  # two rmse panels, two curve panels, the colour bar
    texts = " ".join(figure_texts(fig))
    assert "paper procedure (grid): 0.3, 0.9 (rmse 0.050)" in texts and "paper best fit" in texts
    assert "3–8 Hz difference = 0" in texts and "1.2–2.6 Hz difference = 0" in texts
    assert "human (median)" in texts
    assert len(FP.heat_map(g1, {"table1": o1}, show_curves=False).axes) == 2


def test_tornado_panels():
    fig = FP.tornado(sensitivity_table(("table1", "authors_code")))
    assert len(fig.axes) == 4  # two bodies x (crossing, asymptote)
    assert "no effect" in figure_texts(fig)
    fig = FP.tornado(sensitivity_table(refit="refit"))
    assert len(fig.axes) == 3 and "coarse grid" in fig.axes[2].get_title("left")
    assert len(FP.tornado(sensitivity_table(refit="refit"), show_refit=False).axes) == 2


def test_fit_figures_write_every_format(tmp_path):
    grids, optima = [], []
    for body in ("table1", "authors_code"):
        g, o = fit_inputs(body)
        grids.append(tmp_path / f"{body}_grid.parquet")
        optima.append(tmp_path / f"{body}_optimum.json")
        write_table(g, grids[-1])
        write_json(optima[-1], o)
    out = outs(tmp_path, "fit_grid", ("png", "pdf", "svg"))
    fig = R.render_heat_map(Job({"grid": grids, "optimum": optima}, {"figures": out}, {"comparison": COMP}))
    check_outputs(out)
    assert len(fig.axes) == 5
    sens = tmp_path / "sensitivity.parquet"
    write_table(sensitivity_table(refit="refined"), sens)
    out = outs(tmp_path, "tornado", ("png", "pdf"))
    fig = R.render_tornado(Job({"sensitivity": [sens]}, {"figures": out}))
    check_outputs(out)
    assert "off grid" in fig.axes[2].get_title("left")


# ----------------------------------------------------------------------------- plots/ reads and writes nothing
def _plots_modules():
    return sorted(PLOTS.glob("*.py"))


IO_CALLS = {
    "open",
    "read_table",
    "read_json",
    "read_metadata",
    "read_csv",
    "read_parquet",
    "read_text",
    "read_bytes",
    "write_text",
    "write_bytes",
    "write_table",
    "write_json",
    "to_csv",
    "to_parquet",
    "to_json",
    "to_pickle",
    "load",
    "loadtxt",
    "save",
    "savez",
    "savetxt",
    "savefig",
    "mkdir",
    "unlink",
    "remove",
    "replace",
    "rename",
}


def _io_calls(tree, where: str) -> list[str]:
    """File-reading and -writing calls in ``tree`` (by name; ``str.replace`` would count too, none is used)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            if name in IO_CALLS or name.startswith("read_"):
                out.append(f"{where}:{node.lineno} {name}()")
    return out


def _bad_imports(tree, where: str) -> list[str]:
    """Imports other than dipbalance.core, dipbalance.formatting, sibling plots modules and third-party
    libraries; any pyplot."""
    out = []
    below = ("dipbalance.core", "dipbalance.formatting")
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            mod = "." * node.level + (node.module or "")
            ok = (
                node.level == 1
                or mod.startswith(("..core", "..formatting", *below))
                or (node.level == 0 and not mod.startswith("dipbalance"))
            )
            if not ok or "pyplot" in mod or any(a.name == "pyplot" for a in node.names):
                out.append(f"{where}:{node.lineno} from {mod} import ...")
        elif isinstance(node, ast.Import):
            out += [
                f"{where}:{node.lineno} import {a.name}"
                for a in node.names
                if "pyplot" in a.name or (a.name.startswith("dipbalance") and not a.name.startswith(below))
            ]
    return out


def test_plots_modules_do_no_file_io_and_import_only_core():
    """No file is read in plots/ and only ``style.save_figure`` writes; imports: dipbalance.core,
    dipbalance.formatting, the sibling plots modules and third-party libraries, never pyplot."""
    bad = []
    for path in _plots_modules():
        tree = ast.parse(path.read_text())
        bad += _bad_imports(tree, path.name)
        for node in tree.body:
            if not (path.name == "style.py" and isinstance(node, ast.FunctionDef) and node.name == "save_figure"):
                bad += _io_calls(node, path.name)
    assert not bad, bad
    writer = next(
        n
        for n in ast.parse((PLOTS / "style.py").read_text()).body
        if isinstance(n, ast.FunctionDef) and n.name == "save_figure"
    )
    assert {c.split()[-1] for c in _io_calls(writer, "style.py")} == {"mkdir()", "savefig()", "replace()", "unlink()"}


def test_plot_functions_open_no_file_but_matplotlib_fonts(tmp_path, monkeypatch):
    """Drawing every figure from in-memory tables opens no file outside matplotlib's own data and cache."""
    allowed = tuple(os.path.realpath(d) for d in (matplotlib.get_data_path(), matplotlib.get_cachedir()))
    opened = []
    real_open = builtins.open

    def spy(file, mode="r", *args, **kwargs):
        opened.append((os.path.realpath(file) if isinstance(file, (str, os.PathLike)) else repr(file), mode))
        return real_open(file, mode, *args, **kwargs)

    summ, comp, curves, human = make_tables(full_sets())
    g, o = fit_inputs("table1")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(builtins, "open", spy)
    monkeypatch.setattr(io, "open", spy)
    figs = [
        F.plot_fig4(summ, comp, curves, human, FIGCFG, COMP),
        F.plot_fig5(summ, comp, curves, FIGCFG, COMP),
        F.plot_fig6(curves, FIGCFG, summary=summ),
        FP.heat_map(g, [o], comparison=COMP),
        FP.tornado(sensitivity_table(refit="refined")),
    ]
    for fig in figs:
        fig.savefig(io.BytesIO(), format="png")  # draw everything, in memory
    monkeypatch.undo()
    outside = [(f, m) for f, m in opened if not f.startswith(allowed) or any(c in m for c in "wax+")]
    assert not outside, outside
    assert not list(tmp_path.iterdir())


# ----------------------------------------------------------------------------- the human curve's uncertainty
def test_fig4_shows_the_human_spread_only_where_the_file_has_it():
    """Boehm's curve (the default) has no per-band spread: panel a says so and shades nothing; a curve with an
    ``ip_ratio_sd`` column gets its ± SD band, exactly mean ± SD."""
    summ, comp, curves, human = make_tables(full_sets())
    assert "ip_ratio_sd" not in human
    fig = F.plot_fig4(summ, comp, curves, human, FIGCFG, COMP)
    assert "no per-band spread in the source" in " ".join(t.get_text() for t in fig.axes[0].texts)
    before = list(fig.axes[0].collections)
    sd = np.linspace(0.05, 0.1, len(human))
    fig = F.plot_fig4(summ, comp, curves, human.assign(ip_ratio_sd=sd), FIGCFG, COMP)
    assert "± SD across subjects" in " ".join(t.get_text() for t in fig.axes[0].texts)
    assert len(fig.axes[0].collections) == len(before) + 1
    band = fig.axes[0].collections[0]  # drawn first, beneath the curve
    ys = band.get_paths()[0].vertices[:, 1]
    h = human.sort_values("f_center_hz")["ip_ratio"].to_numpy()
    assert ys.max() == pytest.approx((h + sd).max()) and ys.min() == pytest.approx((h - sd).min())


def test_an_interval_that_misses_its_estimate_is_drawn_from_its_ends():
    """A percentile interval need not contain its estimate: the bar spans [low, high] and the marker is at the
    estimate; an interval that contains it is one errorbar as before."""
    from dipbalance.plots.style import interval_errorbar, style

    st = style({})
    fig = Figure()
    ax = fig.subplots()
    interval_errorbar(ax, [1.0, 2.0], [0.5, 0.9], [0.4, 0.2], [0.6, 0.7], "k", st, marker="o")
    (bars,) = [c for c in ax.containers]
    segments = bars.lines[2][0].get_segments()
    np.testing.assert_allclose([s[:, 1] for s in segments], [[0.4, 0.6], [0.2, 0.7]])
    (markers,) = [ln for ln in ax.lines if ln.get_marker() == "o"]
    np.testing.assert_allclose(markers.get_ydata(), [0.5, 0.9])
    ax2 = fig.add_subplot(2, 1, 2)
    interval_errorbar(ax2, [1.0], [0.5], [0.4], [0.6], "k", st, marker="o")
    assert len(ax2.containers) == 1 and ax2.containers[0].lines[0].get_marker() == "o"
