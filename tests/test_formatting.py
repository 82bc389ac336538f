"""The one number formatter (dipbalance.formatting): hand-written expectations, and the formatters it replaced
(copied here from the modules that had them) as independent references on a grid of values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dipbalance.formatting import (
    EXPONENT,
    NOT_AVAILABLE,
    PARAMETER,
    PLAIN,
    TYPESET,
    NumberStyle,
    format_number,
    format_window,
)

VALUES = [
    None,
    math.nan,
    math.inf,
    -math.inf,
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.0005,
    -0.154,
    0.479,
    1e-4,
    1e-3,
    1e3,
    1e4,
    1e6,
    -1e6,
    123456.789,
    2.5e-7,
    3,
    np.float32(0.1),
    np.int64(7),
]
FINITE = [v for v in VALUES if v is not None and math.isfinite(float(v))]


# --- the replaced formatters, as they were -------------------------------------------------------------------
def old_render_f(v, nd=3):  # claims/render._f
    if v is None or (isinstance(v, (float, np.floating)) and not math.isfinite(v)):
        return "–"
    return f"{v:.{nd}f}".replace("-", "−")


def old_groups_g(v, digits=3):  # pipeline/groups._g
    v = float(v)
    return "n/a" if not np.isfinite(v) else f"{v:.{digits}g}"


def old_poststroke_g(x, digits=3):  # pipeline/poststroke._g
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def old_delay_num(v, fmt=".3f"):  # pipeline/delay._num and _signed
    return "n/a" if v is None or not np.isfinite(float(v)) else format(float(v), fmt)


def old_paper_fmt(v):  # plots/paper._fmt
    v = float(v)
    if math.isinf(v):
        return r"$\infty$"
    if v > 0:
        k = math.log10(v)
        if abs(k - round(k)) < 1e-9 and abs(k) >= 3:
            return rf"$10^{{{int(round(k))}}}$"
    return f"{v:g}"


@pytest.mark.parametrize("v", VALUES, ids=repr)
def test_the_replaced_formatters_give_the_same_text(v):
    for nd in (1, 2, 3, 4):
        assert format_number(v, f".{nd}f", TYPESET) == old_render_f(v, nd)
    if v is not None:
        for d in (2, 3, 4):
            assert format_number(v, f".{d}g", NOT_AVAILABLE) == old_groups_g(v, d)
        assert format_number(v, "g", PARAMETER) == old_paper_fmt(v)
    for d in (2, 3):
        assert format_number(v, f".{d}g", NOT_AVAILABLE) == old_poststroke_g(v, d)
    for spec in (".3f", "+.3f", "+.2f", ".2f", ".3g", ".1f", "g"):
        assert format_number(v, spec, NOT_AVAILABLE) == old_delay_num(v, spec)


@pytest.mark.parametrize("v", FINITE, ids=repr)
def test_plain_is_pythons_own_formatting(v):
    # plots/fit._g and _fmt were f"{v:g}" and f"{float(v):.3g}"
    assert format_number(v) == f"{v:g}"
    assert format_number(v, ".3g") == f"{float(v):.3g}"
    assert format_number(v, ".3g", PLAIN) == f"{float(v):.3g}"


def test_hand_written_cases():
    assert format_number(-0.1234, ".3f", TYPESET) == "−0.123"
    assert format_number(None, ".3f", TYPESET) == "–" and format_number(math.inf, ".3f", TYPESET) == "–"
    assert format_number(math.nan, ".3g", NOT_AVAILABLE) == "n/a"
    assert format_number(math.nan) == "nan" and format_number(-math.inf, "+.2f") == "-inf"
    assert format_number(1e6, style=PARAMETER) == "$10^{6}$" and format_number(1e-4, style=PARAMETER) == "$10^{-4}$"
    assert format_number(math.inf, style=PARAMETER) == r"$\infty$"
    assert format_number(100.0, style=PARAMETER) == "100"  # |k| < 3: plain
    assert format_number(2e6, style=PARAMETER) == "2e+06"  # not a power of ten
    assert [format_number(a, style=EXPONENT) for a in (1e4, 1e6, 1e-4, 0.3)] == ["1e4", "1e6", "1e-4", "0.3"]
    assert format_number(0.5e-3, style=TYPESET) == "0.0005"
    assert format_number(20211201, ",.0f") == "20,211,201"  # a float: an int spec such as "d" does not apply
    assert format_number(None, style=NumberStyle(missing="?", infinite="∞")) == "?"
    assert format_number(-math.inf, style=NumberStyle(missing="?", infinite="∞", minus="−")) == "∞"


@pytest.mark.parametrize("v", VALUES, ids=repr)
def test_a_style_called_is_the_formatter_in_that_style(v):
    for style in (PLAIN, NOT_AVAILABLE, TYPESET, PARAMETER, EXPONENT):
        for spec in ("g", ".3f", "+.2f", ".3g"):
            assert style(v, spec) == format_number(v, spec, style)


def test_format_window():
    assert format_window((1.2, 2.6)) == "1.2–2.6 Hz" and format_window([3.0, 8]) == "3–8 Hz"
    assert format_window((0.5, 1.0), unit="") == "0.5–1" and format_window((1e-4, 1e6), "", EXPONENT) == "1e-4–1e6"
    # the labels it replaced: f"{lo:g}–{hi:g} Hz" (claims.Context.labels, plots/paper)
    for lo, hi in ((1.2, 2.6), (3.0, 8.0), (0.45, 7.95), (1, 2)):
        assert format_window((lo, hi)) == f"{lo:g}–{hi:g} Hz"
