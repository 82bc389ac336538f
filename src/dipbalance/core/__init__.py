"""The science of the study: pure functions and small frozen dataclasses, numpy/scipy only, no files.

Modules are imported on demand (``from dipbalance.core.ip import estimate_ip``):

- :mod:`~dipbalance.core.model` -- the double and single inverted pendulum (Table 1, App. 1-3)
- :mod:`~dipbalance.core.lqr` -- LQR design (eqs. 5-7), python-control
- :mod:`~dipbalance.core.noise` -- seeded noise (eq. 3), numpy ``Generator(PCG64)``
- :mod:`~dipbalance.core.simulate` -- semi-implicit Euler simulation (eqs. 2-3, 6, 8)
- :mod:`~dipbalance.core.single` -- the single inverted pendulum of Appendix 1, simulated (eq. 11)
- :mod:`~dipbalance.core.bands` -- band layout and comparison windows
- :mod:`~dipbalance.core.ip` -- band-wise intersection-point estimator (eqs. 9-10)
- :mod:`~dipbalance.core.closed_form` -- frequency-domain IP (App. 1 and 4)
- :mod:`~dipbalance.core.stats` -- band statistics and comparison with human data
- :mod:`~dipbalance.core.spectral` -- co-spectral intersection-point estimator
- :mod:`~dipbalance.core.definitions` -- the field's six IP definitions (``cpsd_*``, ``bpf_*``), their goodness of fit
- :mod:`~dipbalance.core.recordings` -- intersection point of force-plate recordings (the post-stroke estimator)
- :mod:`~dipbalance.core.anthropometry` -- lumped bodies from a person's mass and height (de Leva 1996)
- :mod:`~dipbalance.core.delay` -- feedback delay and sensory noise (beyond the paper)
- :mod:`~dipbalance.core.stability` -- stability of the delayed feedback loop
- :mod:`~dipbalance.core.inference` -- equivalence, multiplicity, effect sizes and power
- :mod:`~dipbalance.core.reliability` -- test-retest reliability: ICC(A,1), ICC(C,1), their bootstrap intervals,
  Spearman-Brown, SEM, MDC
- :mod:`~dipbalance.core.sway` -- centre-of-pressure sway measures (mean CoP velocity)
- :mod:`~dipbalance.core.study` -- parameter sets and their ids
- :mod:`~dipbalance.core.errors` -- the exceptions

``dipbalance.core._kernel`` (C) holds the step loop and the band filter loop;
each is reached through one function here (:func:`~dipbalance.core.simulate.step_loop`,
:func:`~dipbalance.core.ip.band_covariances`).
"""
