"""Reproduction library for Shiozawa, Lee, Russo, Sternad & Hogan (2021),
"Frequency-Dependent Force Direction Elucidates Neural Control of Balance",
J NeuroEngineering Rehabil.

Submodules (imported on demand; the trial job, :mod:`dipbalance.trial`, imports
only the standard library and the compiled kernel):

- :mod:`dipbalance.model` -- the double and single inverted pendulum (Table 1, App. 1-3)
- :mod:`dipbalance.lqr` -- LQR design (eqs. 5-7)
- :mod:`dipbalance.noise` -- seeded actuation noise (eq. 3)
- :mod:`dipbalance.simulate` -- semi-implicit Euler simulation (eqs. 2-3, 8)
- :mod:`dipbalance.trial` -- one trial job: gains JSON in, parquet time series out
- :mod:`dipbalance.ip` -- band-wise intersection-point estimator (eqs. 9-10)
- :mod:`dipbalance.closed_form` -- frequency-domain IP (App. 1 and 4)
- :mod:`dipbalance.stats` -- band statistics and comparison with human data
"""

__version__ = "0.1.0"
