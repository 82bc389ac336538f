"""Refit of (beta, sigma_r) with a feedback delay and sensory noise (beyond the paper).

The paper's Limitations leave the neural transmission delay and sensory noise
out of the model. :func:`delay_problem` is the body-model fit of :mod:`dipbalance.fit.grid`
(the band-weighted closed form of Appendix 4, the objective of config ``fit.scoring``)
with the controller :class:`~dipbalance.fit.controller.DelayedLQR`,
``u = -K (x(t - tau_d) + n(t - tau_d))``: per beta one LQR design (eqs. 5-7),
the generalised Nyquist test of the delayed loop
(:func:`dipbalance.core.stability.delay_stability`) and one frequency response
with the exact delay (:func:`dipbalance.core.closed_form.loop_components`).
A beta whose gain the delay destabilises has NaN curves, so no optimum lands
on it. :func:`refit` returns the grid optima (the engine's grid search and
:func:`~dipbalance.fit.grid.paper_steps`, vectorised over the grid).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..core.delay import Feedback
from ..core.stats import window_difference
from .controller import DelayedLQR, LoopCache
from .engine import FitProblem, grid_search
from .grid import paper_steps
from .model import CurveModel, FitGrid, Layout
from .scoring import Scoring

__all__ = ["delay_problem", "refit", "REFIT_KEYS"]

#: Keys of :func:`refit` per optimum: (beta, sigma_r, rmse) of the rmse and paper-procedure optima.
REFIT_KEYS = ("beta_fit", "sigma_r_fit", "rmse_fit", "beta_fit_paper", "sigma_r_fit_paper")


def delay_problem(loops: LoopCache, feedback: Feedback, human, grid: FitGrid, scoring: Scoring) -> FitProblem:
    """The (beta, sigma_r) fit of the loop with ``feedback`` (delay, sensory noise) to ``human`` (IP / CoM per
    band of ``loops.weights``): the gains and loop components of ``loops`` (shared between the feedbacks of
    one body), IP / the body's upright CoM height, NaN where the delayed loop is unstable."""
    model = CurveModel(loops.body, DelayedLQR(loops, feedback), Layout(loops.weights, "tls"), strict=False)
    return FitProblem(model, grid, human, scoring)


def refit(problem: FitProblem, comparison: Mapping, beta_ref: float = 1.0) -> dict:
    """Grid refit of (beta, sigma_r) against the human curve, as :mod:`dipbalance.fit.grid` does.

    The grid point of least rmse (:meth:`~dipbalance.fit.engine.GridSearch.best`) and the paper's
    two-step procedure (:func:`~dipbalance.fit.grid.paper_steps`: at the grid beta nearest ``beta_ref``
    the sigma_r of least ``|diff_high|`` (3-8 Hz), then at that sigma_r the beta of least ``|diff_low|``
    (1.2-2.6 Hz), ``comparison``'s windows and sign), on the same grid and with the same tie-breaking
    (first in beta-major order), vectorised over the grid.

    Returns
    -------
    dict
        ``beta_fit``, ``sigma_r_fit``, ``rmse_fit`` (least rmse), ``beta_fit_paper``,
        ``sigma_r_fit_paper`` (the paper's procedure) and ``n_stable`` (grid betas
        whose delayed loop is stable); NaN where no grid point is stable.
    """
    R, g = problem.grid_curves().ratio, problem.grid
    out = dict.fromkeys(REFIT_KEYS, float("nan"))
    out["n_stable"] = int(np.isfinite(R).all(axis=(1, 2)).sum())
    best = grid_search(problem).best()
    if best is not None:
        out.update(beta_fit=float(best["beta"]), sigma_r_fit=float(best["sigma_r"]), rmse_fit=best["rmse"])
    dh, dl = (
        window_difference(R, problem.curves, problem.f, comparison[f"{w}_window"], comparison["sign"])
        for w in ("high", "low")
    )
    steps = paper_steps(dh, dl, g.values("beta"), beta_ref)
    if steps is not None:
        i, j = steps["index"]
        out.update(beta_fit_paper=float(g.beta[i]), sigma_r_fit_paper=float(g.sigma_r[j]))
    return out
