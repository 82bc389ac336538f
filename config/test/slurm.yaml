# The SLURM test's study (tests/slurm/run.sh): 5 sets, 3 trials of 10 s each, the paper's stages only (31 jobs;
# every SLURM job costs ~10 s on the one-node test cluster); config/test/tiny.yaml has every stage.
body_models:
  table1:
    {m1: 26.30, m2: 42.88, l1: 0.867, l2: 0.851, c1: 0.589, c2: 0.332, j1: 1.400, j2: 2.227, g: 9.81}
  authors_code:
    {m1: 26.30, m2: 42.88, l1: 0.867, l2: 0.851, c1: 0.589, c2: 0.332, j1: 1.400, j2: 2.227, g: 9.81,
     mass_matrix_upright: [[75.225, 19.197], [19.197, 6.982]]}
simulation: {fs: 1000, duration: 10.0, trials: 3, base_seed: 7, sigma2: 10.0, angle_bound: 1.0, on_failure: record}
controller: {Q: [1.0, 1.0, 1.0, 1.0]}
analysis: {f_min: 0.5, f_max: 7.9, f_step: 0.2, bandwidth: 0.2, filter_order: 2, window: hamming,
           com_height: upright, outlier_sd: null, confidence: 0.95}
comparison: {low_window: [1.2, 2.6], high_window: [3.0, 8.0], sign: sim_minus_human, ci_method: t, confidence: 0.95}
human_data: config/human/boehm2019_young.csv
sweeps:
  table1_beta:
    body_model: table1
    alpha: [1.0e-4, 1.0e+6]
    beta: [0.3, 1.0]
    sigma_r: [0.9]
  authors_code_best:
    body_model: authors_code
    points:
      - {alpha: 1.0e+6, beta: 0.3, sigma_r: 0.9}
closed_form: {f_grid: [0.2, 8.0, 0.05]}
figures: {body_model: table1, best_fit: {alpha: 1.0e+6, beta: 0.3, sigma_r: 0.9}, formats: [png]}
appendix1: {body_model: table1, alpha: [1.0, 1.0e+6], trials: 2, sigma: 10.0}
fit:
  body_models: [table1]
  alpha: 1.0e+6
  beta: {min: 0.1, max: 2.0, n: 9, include: [0.3, 1.0]}
  sigma_r: {min: 0.3, max: 3.0, n: 9, include: [0.9]}
  rmse_f_min: 1.1
  beta_ref: 1.0
  refine: false
  sensitivity_rel: 0.02
  refit_beta: [0.2, 0.3, 1.0]
  refit_sigma_r: [0.5, 0.9, 1.5]
  confirm: [rmse]
