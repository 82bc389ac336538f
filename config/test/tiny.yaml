# Tiny study for the workflow tests: 5 sets, 3 trials of 10 s each, and every stage of the default study
# (co-spectral estimator, human groups with per-subject fits, delay study, a replicate seed, recordings): the same
# keys as config/config.yaml, so that every rule's rerun behaviour is tested on it (tests/test_stages.py).
body_models:
  table1:
    {m1: 26.30, m2: 42.88, l1: 0.867, l2: 0.851, c1: 0.589, c2: 0.332, j1: 1.400, j2: 2.227, g: 9.81}
  authors_code:
    {m1: 26.30, m2: 42.88, l1: 0.867, l2: 0.851, c1: 0.589, c2: 0.332, j1: 1.400, j2: 2.227, g: 9.81,
     mass_matrix_upright: [[75.225, 19.197], [19.197, 6.982]]}
simulation: {fs: 1000, duration: 10.0, trials: 3, base_seed: 7, sigma2: 10.0, angle_bound: 1.0, on_failure: record}
controller: {Q: [1.0, 1.0, 1.0, 1.0]}
analysis: {f_min: 0.5, f_max: 7.9, f_step: 0.2, bandwidth: 0.2, filter_order: 2, window: hamming,
           com_height: upright, outlier_sd: null, confidence: 0.95,
           spectral: {enabled: true, fs: 100.0, window_s: 5.12, overlap: 0.5, nfft_factor: 2, estimator: cpsd_pca,
                      f_min: 0.45, f_max: 7.95}}
comparison: {low_window: [1.2, 2.6], high_window: [3.0, 8.0], human_group: boehm2019_young, sign: sim_minus_human,
             ci_method: t, confidence: 0.95}
human_data:
  boehm2019_young:
    file: config/human/boehm2019_young.csv
    estimator: bpf_pca
    body_model: table1
    source: "Boehm WL, Nichols KM, Gruben KG (2019), J Biomech 83:305-309; as shown in Shiozawa et al. (2021) Fig. 4a"
  dossantos2017_old:
    file: config/human/dossantos2017_old.csv
    subjects: config/human/dossantos2017_old_trials.csv
    estimator: cpsd_pca
    body_model: table1
    com_height: 0.8792
    source: "dos Santos et al. (2017) PeerJ 5:e3626; curves as published by Shiozawa et al. (2024) J Neurophysiol"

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
  groups:
    beta: {min: 0.05, max: 10.0, n: 9, include: [0.3]}
    sigma_r: {min: 0.02, max: 20.0, n: 9, include: [0.9]}
report: {bootstrap: 200, bootstrap_seed: 20211201, stability: 0.9, replicate_seeds: [11]}
delay_study:
  body_models: [table1]
  set: {alpha: 1.0e+6, beta: 0.3, sigma_r: 0.9}
  delay: [0.0, 0.05, 0.1]
  sensory:
    - {sd: [0.005, 0.005, 0.02, 0.02], kind: white}
  simulate: margins
  refit: {beta: [0.2, 0.3, 1.0], sigma_r: [0.5, 0.9, 1.5]}
recordings:
  poststroke: true
  on_bad_record: error
  estimator:
    estimator: bpf_geom
    bands: {f_min: 1.0, f_max: 6.0, f_step: 0.5, bandwidth: 0.5, filter_order: 2, window: none}
    padlen: matlab
    detrend: mean
    demean_fx: true
    trim_fraction: 0.06
    com_height_factor: 0.56
    legs: each
    min_cycles: 5.0
    min_gof: null
    spectral: {fs: 100.0, window_s: 5.12, overlap: 0.5, nfft_factor: 2, f_min: 0.45, f_max: 7.95}
  fit:
    alpha: 1.0e+6
    beta: [0.1, 0.3, 0.7, 1.6, 3.0]
    sigma_r: [0.1, 0.5, 0.9, 2.0]
    omega: [-0.9, -0.5, 0.0, 0.5, 0.9]
    n_boot: 20
    seed: 22
  comparison: {n_boot: 200, seed: 22, confidence: 0.95, paired: [paretic, nonparetic], reference: controls}
  reliability: {enabled: true, group: controls, trial_lengths: [10, 60], definitions: [bpf_geom, cpsd_gain],
                n_boot: 200, seed: 2021, confidence: 0.95, targets: [0.7, 0.8, 0.9]}
  groups:
    paretic:
      files: {manifest: config/test/recordings_poststroke.csv}
      format: parquet
      time: "time (s)"
      columns:
        paretic: {fap: "paretic Fap (N)", fvert: "paretic Fvert (N)", cop: "paretic CPap (m)"}
      body: {mass_kg: 86.0, height_m: 1.69}
      source: "Bartloff et al. (2024) J Biomech 164:111953 (3 records)"
    nonparetic:
      files: {manifest: config/test/recordings_poststroke.csv}
      format: parquet
      time: "time (s)"
      columns:
        non-paretic: {fap: "non-paretic Fap (N)", fvert: "non-paretic Fvert (N)", cop: "non-paretic CPap (m)"}
      body: {mass_kg: 86.0, height_m: 1.69}
      source: "Bartloff et al. (2024) J Biomech 164:111953 (3 records)"
    controls:
      files: {manifest: config/test/recordings_controls.csv}
      format: parquet
      time: "time (s)"
      columns:
        dominant: {fap: "dominant Fap (N)", fvert: "dominant Fvert (N)", cop: "dominant CPap (m)"}
        non-dominant: {fap: "non-dominant Fap (N)", fvert: "non-dominant Fvert (N)", cop: "non-dominant CPap (m)"}
      body: table1       # a body model name: its lumped parameters and upright CoM height
      source: "dos Santos et al. (2017) PeerJ 5:e3626 (3 subjects x 2 trials)"
