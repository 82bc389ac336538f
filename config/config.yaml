# Default study: reproduces Shiozawa et al. (2021), Table 2 and Figs. 4-6, Appendices 1 and 4.
# Every key is documented in config/README.md and validated by workflow/schemas/config.schema.yaml.
# Write exponents with a decimal point (1.0e+6, not 1e6): YAML 1.1 reads "1e6" as text.

body_models:
  # Table 1 of the paper (masses kg, lengths m, CoM distances m, centroidal inertias kg m^2).
  table1:
    {m1: 26.30, m2: 42.88, l1: 0.867, l2: 0.851, c1: 0.589, c2: 0.332, j1: 1.400, j2: 2.227, g: 9.81}
  # Same masses and lengths, but the upright mass matrix M(0) that the authors' public MATLAB code
  # used (Table 1 implies [[74.395, 19.296], [19.296, 6.953]]).
  authors_code:
    {m1: 26.30, m2: 42.88, l1: 0.867, l2: 0.851, c1: 0.589, c2: 0.332, j1: 1.400, j2: 2.227, g: 9.81,
     mass_matrix_upright: [[75.225, 19.197], [19.197, 6.982]]}

simulation:
  fs: 1000              # Hz, sampling and integration rate ("Simulation protocol")
  duration: 50.0        # s per trial
  trials: 40            # trials per parameter set
  base_seed: 20210601   # hashed with the set id and trial index into each trial's noise seed
  sigma2: 10.0          # N m per sample, hip noise SD (not in the paper; the authors' code uses 10)
  angle_bound: 1.0      # rad; a joint angle beyond this marks the trial as diverged
  on_failure: record    # record: a diverged trial is written as failed and reported in the tables; error: the job fails

controller:
  Q: [1.0, 1.0, 1.0, 1.0]   # diagonal of the LQR state weight (eq. 5); Q = I4 in the paper

analysis:
  f_min: 0.5            # Hz, first band centre
  f_max: 7.9            # Hz, last band centre
  f_step: 0.2           # Hz between band centres
  bandwidth: 0.2        # Hz, band width (edges fc -/+ bandwidth/2)
  filter_order: 2       # scipy butter order, applied forward-backward (zero lag)
  window: hamming       # hamming (paper) | hann (authors' code) | none
  com_height: upright   # upright (paper: constant CoM height) | trial_mean (authors' code)
  outlier_sd: null      # null (paper) | drop per-trial values more than this many SD from the band mean (authors' code: 3)
  confidence: 0.95      # per-band CI of the mean (t-based)

comparison:
  low_window: [1.2, 2.6]    # Hz, bands strictly inside: 1.3 ... 2.5 (N = 7)
  high_window: [3.0, 8.0]   # Hz, bands strictly inside: 3.1 ... 7.9 (N = 25)
  sign: sim_minus_human     # sim_minus_human (authors' code; the signs the paper reports) | human_minus_sim (paper's formula)
  ci_method: t              # t: t_{N-1} SD / sqrt(N) | normal: 1.96 SD / sqrt(N) (authors' code)
  confidence: 0.95

human_data: config/human/boehm2019_young.csv

# Parameter sets. Each sweep is a grid (alpha x beta x sigma_r) or a list of points; sets shared by
# several sweeps are simulated once. Set ids come from the values, e.g. table1/alpha=1e+06_beta=0.3_sigma_r=0.9.
sweeps:
  table1_beta:
    body_model: table1
    alpha: [1.0e-4, 1.0e+4, 1.0e+6]
    beta: [0.1, 0.2, 0.3, 0.5, 1.0, 2.0]
    sigma_r: [0.9]
  table1_sigma_r:
    body_model: table1
    alpha: [1.0e-4, 1.0e+4, 1.0e+6]
    beta: [0.3]
    sigma_r: [0.5, 0.7, 0.9, 1.2, 1.5, 2.0]
  authors_code_claims:
    body_model: authors_code
    points:
      - {alpha: 1.0e+6, beta: 0.3, sigma_r: 0.9}
      - {alpha: 1.0e+4, beta: 0.3, sigma_r: 0.9}
      - {alpha: 1.0e-4, beta: 0.3, sigma_r: 0.9}
      - {alpha: 1.0e+6, beta: 1.0, sigma_r: 0.9}
      - {alpha: 1.0e+6, beta: 2.0, sigma_r: 0.9}
      - {alpha: 1.0e+6, beta: 0.2, sigma_r: 0.9}
      - {alpha: 1.0e+6, beta: 0.1, sigma_r: 0.9}
      - {alpha: 1.0e+6, beta: 0.3, sigma_r: 2.0}
      - {alpha: 1.0e+6, beta: 0.3, sigma_r: 0.5}

closed_form:
  f_grid: [0.2, 8.0, 0.02]   # Hz: first, last, step of the pointwise closed-form curves

figures:
  body_model: table1                              # body model of Fig. 5 (the full sweeps)
  best_fit: {alpha: 1.0e+6, beta: 0.3, sigma_r: 0.9}   # the paper's best-fit set (Fig. 4)
  formats: [png, pdf]

appendix1:
  body_model: table1        # lumped into one rigid body
  alpha: [1.0e-4, 1.0, 1.0e+2, 1.0e+4, 1.0e+6]
  trials: 8
  sigma: 10.0               # N m per sample, ankle noise SD

# Beyond the paper: grid fit of beta and sigma_r against the human curve with the band-weighted closed form
# (the authors tuned by hand), body-parameter sensitivity, and a simulated check of each optimum.
fit:
  body_models: [table1, authors_code]
  alpha: 1.0e+6
  beta: {min: 0.1, max: 2.0, n: 41, include: [0.3, 1.0]}     # log-spaced grid plus the paper's values
  sigma_r: {min: 0.3, max: 3.0, n: 41, include: [0.9]}
  rmse_f_min: 1.1        # Hz; RMSE over bands from here up (below it the per-trial estimator is biased)
  beta_ref: 1.0          # the paper's procedure fits sigma_r at this beta first
  refine: true           # also locate the optima off the grid
  sensitivity_rel: 0.02  # relative change of each body parameter in the tornado figure
  refit_beta: [0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.7, 1.0, 1.5, 2.0]
  refit_sigma_r: [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5, 2.0, 3.0]
  confirm: [paper_procedure, rmse]   # grid optima that the workflow simulates with simulation.trials trials
