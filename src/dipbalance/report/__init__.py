"""Every text of the reports: data (DataFrames, mappings, claim rows) in, Markdown out; no files.

Modules are imported on demand (``from dipbalance.report.reproduction import render_markdown``):

- :mod:`~dipbalance.report.markdown` -- sections, their composition into a report, table lines
- :mod:`~dipbalance.report.templates` -- the prose: text templates (``report/templates/*.md``, package data)
- :mod:`~dipbalance.report.sections` -- the sections other stages write for the reproduction report, by name
- :mod:`~dipbalance.report.reproduction` -- the reproduction report (claim rows of :mod:`dipbalance.claims`)
- :mod:`~dipbalance.report.fit` -- its sections on the systematic fit and the body-parameter sensitivity
- :mod:`~dipbalance.report.groups` -- section "Younger and older adults" (group and subject fits, estimator bias)
- :mod:`~dipbalance.report.delay` -- section on the feedback delay and sensory noise
- :mod:`~dipbalance.report.poststroke` -- section on the post-stroke recordings
- :mod:`~dipbalance.report.reliability` -- section on the test-retest reliability of the IP

Numbers are written by :func:`dipbalance.formatting.format_number`; the paper's numbers come from
``claims/paper.json`` (:mod:`dipbalance.claims.paper`). Imports :mod:`dipbalance.claims`,
:mod:`dipbalance.fit`, :mod:`dipbalance.plots` (the estimators' labels), :mod:`dipbalance.core`,
:mod:`dipbalance.formatting` and third-party libraries; :mod:`dipbalance.pipeline` reads and writes.
"""
