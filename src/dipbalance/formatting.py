"""The number formatter of every report text and figure label: :func:`format_number` (and
:func:`format_window`, a frequency window's two ends with it).

One function, styled by a small frozen :class:`NumberStyle` (a style called with a value and a
spec is that function in the style: ``NOT_AVAILABLE(v, ".3g")``): what a missing (None or NaN) or
infinite value reads as, which character a minus sign is, and whether exact powers of ten are
written as such. The styles the package uses are named here, so that a table of the report and
a figure label that show the same value show it the same way. Imports nothing of the package
(the lowest layer: :mod:`dipbalance.report` and :mod:`dipbalance.plots` both use it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "NumberStyle",
    "format_number",
    "format_window",
    "PLAIN",
    "NOT_AVAILABLE",
    "TYPESET",
    "PARAMETER",
    "EXPONENT",
]


@dataclass(frozen=True)
class NumberStyle:
    """How :func:`format_number` writes a value beyond its format spec.

    Attributes
    ----------
    missing : str or None
        The text of None and NaN; None: Python's own (``nan``).
    infinite : str or None
        The text of +-inf; None: as ``missing``.
    minus : str
        The minus sign (``"−"``, U+2212, for typeset text); every ``-`` of the formatted number.
    powers : {None, "latex", "e"}
        Exact powers of ten ``10**k`` with ``|k| >= 3`` as ``$10^{k}$`` (``latex``) or ``1ek`` (``e``).
    """

    missing: str | None = None
    infinite: str | None = None
    minus: str = "-"
    powers: str | None = None

    def __call__(self, value, spec: str = "g") -> str:
        """:func:`format_number` of ``value`` in this style: ``TYPESET(v, ".3f")``."""
        return format_number(value, spec, self)


#: Python's own formatting (``f"{float(v):spec}"``).
PLAIN = NumberStyle()
#: The section tables: ``n/a`` for a value that is not there.
NOT_AVAILABLE = NumberStyle(missing="n/a")
#: The reproduction report: an en dash for a value that is not there, a typographic minus.
TYPESET = NumberStyle(missing="–", minus="−")
#: Parameter values in figure labels: ``$10^{6}$``, ``$\infty$``.
PARAMETER = NumberStyle(infinite=r"$\infty$", powers="latex")
#: Parameter values in text: ``1e6``, ``1e-4``.
EXPONENT = NumberStyle(powers="e")


def _power_of_ten(v: float, powers: str | None) -> str | None:
    if powers is None or not v > 0:
        return None
    k = math.log10(v)
    if abs(k - round(k)) >= 1e-9 or abs(k) < 3:
        return None
    k = int(round(k))
    return rf"$10^{{{k}}}$" if powers == "latex" else f"1e{k}"


def format_number(value, spec: str = "g", style: NumberStyle = PLAIN) -> str:
    """``value`` (a number, None or NaN) formatted with the format ``spec`` (``".3f"``, ``"+.2f"``, ``".3g"``,
    ``",.0f"``) in ``style``; the value is a float, so an integer spec (``"d"``) does not apply.

    Examples
    --------
    >>> format_number(-0.1234, ".3f", TYPESET)
    '−0.123'
    >>> format_number(float("nan"), ".3g", NOT_AVAILABLE)
    'n/a'
    >>> format_number(1e6, style=PARAMETER), format_number(1e-4, style=EXPONENT)
    ('$10^{6}$', '1e-4')
    """
    v = math.nan if value is None else float(value)
    if math.isinf(v):
        text = style.missing if style.infinite is None else style.infinite
    elif math.isnan(v):
        text = style.missing
    else:
        text = _power_of_ten(v, style.powers)
    if text is None:
        text = format(v, spec)
    return text.replace("-", style.minus) if style.minus != "-" else text


def format_window(window, unit: str = "Hz", style: NumberStyle = PLAIN) -> str:
    """``lo–hi unit`` of a window ``(lo, hi)`` (en dash, :func:`format_number` ``g`` of each end):
    ``format_window((1.2, 2.6))`` is ``"1.2–2.6 Hz"``; ``unit=""`` leaves the unit out."""
    lo, hi = window
    return f"{style(lo)}–{style(hi)}" + (f" {unit}" if unit else "")
