"""Workflow stages: the only layer that reads and writes artifacts.

One module per stage of the workflow (``workflow/rules/<stage>.smk``); each
public function reads its inputs, calls the science in :mod:`dipbalance.core`,
:mod:`dipbalance.fit`, :mod:`dipbalance.claims` or :mod:`dipbalance.plots`, or
the text of :mod:`dipbalance.report`, and writes its outputs through
:mod:`dipbalance.io`; it writes no text of its own. A rule's stage function
takes one :class:`~dipbalance.pipeline.job.Job` (its named inputs, outputs,
params and wildcards); the rule names it (``stage=stage("<module>.<function>")``)
and the script of every rule, ``workflow/scripts/stage.py``, runs it.

- :mod:`~dipbalance.pipeline.config` -- config validation (before any job runs)
- :mod:`~dipbalance.pipeline.job` -- the job a stage function takes
- :mod:`~dipbalance.pipeline.gains` -- rule ``gains``
- :mod:`~dipbalance.pipeline.trials` -- rule ``simulate`` (one seeded trial)
- :mod:`~dipbalance.pipeline.analysis` -- rules ``ip`` and ``tables``
- :mod:`~dipbalance.pipeline.spectral` -- rules ``spectral`` and ``spectral_tables``
- :mod:`~dipbalance.pipeline.closed_form` -- rule ``closed_form``
- :mod:`~dipbalance.pipeline.appendix1` -- rule ``appendix1``
- :mod:`~dipbalance.pipeline.fit` -- rules ``fit_grid`` and ``sensitivity``
- :mod:`~dipbalance.pipeline.figures` -- the figure rules of the paper and of the fit
- :mod:`~dipbalance.pipeline.groups` -- rules ``group_fit``, ``group_fits``, ``subject_fits``, ``estimator_bias``,
  ``groups_report``
- :mod:`~dipbalance.pipeline.delay` -- rules ``delay_closed_form``, ``delay_effect``, ``fig_delay``, ``delay_report``
- :mod:`~dipbalance.pipeline.recordings` -- rules ``recording_ip``, ``recording_fit``, ``recording_sim``
- :mod:`~dipbalance.pipeline.poststroke` -- rules ``poststroke_tables``, ``fig_poststroke``, ``poststroke_report``
- :mod:`~dipbalance.pipeline.reliability` -- rules ``reliability_records``, ``reliability_fits``,
  ``reliability_tables``, ``fig_reliability``, ``reliability_report``
- :mod:`~dipbalance.pipeline.report` -- rule ``reproduction``
"""
