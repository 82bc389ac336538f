"""The sections that other stages write for the reproduction report, by name: their titles and levels.

Rules ``groups_report``, ``delay_report``, ``poststroke_report`` and ``reliability_report`` each write one
section on its own (``results/report/<name>.md``, :meth:`~dipbalance.report.markdown.Section.markdown`); rule
``reproduction`` composes them into its report. The title and heading level of each are defined here
once, used by the module that renders the section and by :func:`section_from_markdown`, which takes a
written section back by its name (no title is read from the text).
"""

from __future__ import annotations

from .markdown import Section

__all__ = ["GROUPS", "DELAY", "POSTSTROKE", "RECORDINGS", "RELIABILITY", "STAGE_SECTIONS", "section_from_markdown"]

#: (title, heading level of the section's own file) of each section.
GROUPS = ("Younger and older adults", 1)
DELAY = ("Beyond the paper: neural transmission delay and sensory noise", 2)
POSTSTROKE = ("Post-stroke balance from force-plate recordings", 1)
#: the same section's title for recording groups of one's own (config recordings.poststroke false)
RECORDINGS = ("Balance from force-plate recordings", 1)
RELIABILITY = ("Test-retest reliability of the intersection point", 1)
#: ``{name: (title, level)}``; a section's name is its file's (``results/report/<name>.md``).
STAGE_SECTIONS = {"groups": GROUPS, "delay": DELAY, "poststroke": POSTSTROKE, "reliability": RELIABILITY}


def section_from_markdown(name: str, text: str) -> Section:
    """The section ``name`` of :data:`STAGE_SECTIONS` from the text its stage wrote with
    :meth:`~dipbalance.report.markdown.Section.markdown`; its body without the blank lines around it.

    Raises
    ------
    ValueError
        If ``name`` is not a known section, or ``text`` does not start with that section's heading.
    """
    if name not in STAGE_SECTIONS:
        raise ValueError(f"report section {name!r}: not one of {sorted(STAGE_SECTIONS)}")
    title, level = STAGE_SECTIONS[name]
    if name == "poststroke" and text.startswith(Section(RECORDINGS[0], "", level).heading() + "\n"):
        title = RECORDINGS[0]
    head = Section(title, "", level).heading() + "\n"
    if not text.startswith(head):
        raise ValueError(f"report section {name!r}: the text does not start with {head.strip()!r}")
    return Section(title, text[len(head) :].strip(), level)
