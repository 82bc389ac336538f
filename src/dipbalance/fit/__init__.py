"""Fitting the model to IP curves (human groups, subjects, force-plate recordings) on the closed form
(Appendix 4), with one engine.

The engine:

- :mod:`dipbalance.fit.scoring` -- the one RMSE and the objective of a fit (:class:`~dipbalance.fit.scoring.Scoring`:
  the bins scored, their weights, linear or log residuals), and the effect sizes of group comparisons;
- :mod:`dipbalance.fit.controller` -- the controllers of the curve model: LQR with
  ``R = alpha [[beta, omega], [omega, 1/beta]]`` (omega = 0: the paper's eq. 7) and the same gain with a
  feedback delay and sensory noise;
- :mod:`dipbalance.fit.model` -- the curve model (body, controller, estimator layout, CoM height), the grid
  and the model's settings from the config;
- :mod:`dipbalance.fit.engine` -- the fit problem, its grid search, the refinement off the grid, the profile
  of the objective and the refits of resampled curves.

The fits on it:

- :mod:`dipbalance.fit.grid` -- the (beta, sigma_r) body-model fit, the paper's two-step procedure and the
  RMSE optimum, on and off the grid;
- :mod:`dipbalance.fit.sensitivity` -- body-parameter sensitivity of the fit;
- :mod:`dipbalance.fit.groups` -- the fits of human groups and subjects with their estimators' closed forms,
  their sensitivity to the scoring and the trials, the two-sample tests between groups;
- :mod:`dipbalance.fit.bias` -- the bias of the IP estimators against their closed forms;
- :mod:`dipbalance.fit.recordings` -- the three-parameter (beta, sigma_r, omega) fits of force-plate
  recordings, within-person and between-group comparisons;
- :mod:`dipbalance.fit.poststroke` -- the post-stroke study's group curves, simulated confirmations and
  comparisons;
- :mod:`dipbalance.fit.delay` -- the feedback-delay and sensory-noise study and its refit;
- :mod:`dipbalance.fit.reliability` -- the test-retest reliability of recorded IP curves (per band, whole curve,
  trial length), of the mean CoP velocity and of each record's fitted parameters.

Pure functions and frozen settings: data in, tables and dicts out; no files.
"""
