"""The figures: data (DataFrames, mappings) in, :class:`matplotlib.figure.Figure` out.

No module here reads a file; :func:`~dipbalance.plots.style.save_figure` is the
one writer, called by :mod:`dipbalance.pipeline.figures`. Imports only
:mod:`dipbalance.core`, :mod:`dipbalance.formatting` (the labels' numbers) and
third-party libraries (numpy, scipy, matplotlib without pyplot). Modules are imported on demand
(``from dipbalance.plots.paper import plot_fig4``):

:mod:`~dipbalance.plots.paper` -- the paper's figures (Shiozawa et al. 2021)
    - ``plot_fig4(summary, comparison, curves, human, figures, comparison_cfg=None)`` -- Fig. 4,
      human vs. best-fit simulated IP/CoM
    - ``plot_fig5(summary, comparison, curves, figures, comparison_cfg=None)`` -- Fig. 5,
      alpha / beta / sigma_r sweeps and the windowed differences from the human curve
    - ``plot_fig6(curves, figures, summary=None)`` -- Fig. 6, closed-form bounds sigma_r = 0 and inf (App. 4)
    - ``plot_figA1(table, meta, figures, confidence=0.95)`` -- the single inverted pendulum (App. 1)

:mod:`~dipbalance.plots.fit` -- the (beta, sigma_r) fit and the sensitivity
    - ``heat_map(grid_df, optima=None, human=None, *, paper_best_fit, comparison, show_curves)`` --
      rmse over the grid with the optima, and their IP/CoM curves
    - ``tornado(sens_df, *, show_refit=True)`` -- sensitivity of crossing frequency and asymptote
    - ``MARKERS``, ``PAPER_BEST_FIT``

:mod:`~dipbalance.plots.groups` -- the per-group and per-subject fits and the estimators' bias (beyond the paper)

:mod:`~dipbalance.plots.delay` -- the delay and sensory-noise study (beyond the paper)

:mod:`~dipbalance.plots.recordings` -- the post-stroke study (beyond the paper): ``plot_poststroke``; a folder of
    one's own recordings: ``plot_ip_curve``

:mod:`~dipbalance.plots.reliability` -- the test-retest reliability of the IP (beyond the paper): ``plot_reliability``

:mod:`~dipbalance.plots.style` -- shared presentation and output
    - ``save_figure(fig, paths)`` -- atomic write, format from the suffix
    - ``figure_texts(fig)`` -- every text string of a figure (for tests and checks)
    - ``DEFAULT_STYLE``, ``style(figures)``, ``rc_params``, ``new_figure``, ``light_grid``, ``fixed_ticks``,
      ``FREQ_LABEL``, ``IP_LABEL``
"""
