# Default study: reproduces Shiozawa et al. (2021), Table 2 and Figs. 4-6, Appendices 1 and 4.
# Every key is documented in config/README.md and validated by workflow/schemas/config.schema.yaml.

body_models:
  # Table 1 of the paper (masses kg, lengths m, CoM distances m, centroidal inertias kg m^2).
  table1:
    {m1: 26.30, m2: 42.88, l1: 0.867, l2: 0.851, c1: 0.589, c2: 0.332, j1: 1.400, j2: 2.227, g: 9.81}
  # Same masses and lengths, but the upright mass matrix M(0) that the authors' public MATLAB code
  # used (Table 1 implies [[74.395, 19.296], [19.296, 6.953]]).
  authors_code:
    {m1: 26.30, m2: 42.88, l1: 0.867, l2: 0.851, c1: 0.589, c2: 0.332, j1: 1.400, j2: 2.227, g: 9.81,
     mass_matrix_upright: [[75.225, 19.197], [19.197, 6.982]]}
  # Lumped parameters of the dos Santos et al. (2017) groups as Shiozawa et al. (2024) derived them
  # (same meaning as Table 1; g as in Table 1).
  dossantos2017_young:
    {m1: 23.14948, m2: 37.73528, l1: 0.8322802986789202, l2: 0.81655140723722, c1: 0.5653803172380929,
     c2: 0.31892990873011906, j1: 1.1357737422414915, j2: 1.8063066021383443, g: 9.81}
  dossantos2017_old:
    {m1: 23.33438, m2: 38.03668, l1: 0.7777857553130385, l2: 0.7630867317633543, c1: 0.5283613678951227,
     c2: 0.29804759327755176, j1: 0.9998332871291504, j2: 1.5901102485560625, g: 9.81}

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
  spectral:             # the co-spectral estimator (Sugimoto-Dimitrova et al. 2024), beside the filter method
    enabled: true       # compute results/ip/{set}/spectral.parquet for every set
    fs: 100.0           # Hz, records resampled to the rate of the human data's source
    window_s: 5.12      # s, Hann window of each Welch segment (512 samples at 100 Hz)
    overlap: 0.5
    nfft_factor: 2      # nfft = 2 x window
    estimator: cpsd_pca # principal eigenvector of Re G_yy (the source's) | cpsd_geom (Re G_thetaP / G_thetatheta) | cpsd_sdratio
    f_min: 0.45         # Hz: the 77 bins 0.488 ... 7.910 Hz of the human data
    f_max: 7.95

comparison:
  low_window: [1.2, 2.6]    # Hz, bands strictly inside: 1.3 ... 2.5 (N = 7)
  high_window: [3.0, 8.0]   # Hz, bands strictly inside: 3.1 ... 7.9 (N = 25)
  human_group: boehm2019_young   # the human_data group of the paper's comparisons (a bpf_pca curve)
  sign: sim_minus_human     # sim_minus_human (authors' code; the signs the paper reports) | human_minus_sim (paper's formula)
  ci_method: t              # t: t_{N-1} SD / sqrt(N) | normal: 1.96 SD / sqrt(N) (authors' code)
  confidence: 0.95

# Human IP/CoM curves, one group each; comparisons and fits use the estimator (IP definition) that made the curve:
# bpf_pca (the filter method of eqs. 9-10) or analysis.spectral.estimator.
human_data:
  boehm2019_young:          # the curve of the paper's Fig. 4 (its comparisons and claims)
    file: config/human/boehm2019_young.csv
    estimator: bpf_pca
    body_model: table1
    source: "Boehm WL, Nichols KM, Gruben KG (2019), J Biomech 83:305-309; as shown in Shiozawa et al. (2021) Fig. 4a"
  dossantos2017_young:      # 65 younger adults x 3 trials
    file: config/human/dossantos2017_young.csv
    subjects: config/human/dossantos2017_young_trials.csv
    estimator: cpsd_pca
    body_model: dossantos2017_young
    com_height: 0.9408      # m, 0.56 x mean body height, as the source normalised
    source: "dos Santos et al. (2017) PeerJ 5:e3626; curves as published by Shiozawa et al. (2024) J Neurophysiol, doi 10.1152/jn.00161.2024"
  dossantos2017_old:        # 38 older adults x 3 trials
    file: config/human/dossantos2017_old.csv
    subjects: config/human/dossantos2017_old_trials.csv
    estimator: cpsd_pca
    body_model: dossantos2017_old
    com_height: 0.8792      # m, 0.56 x mean body height
    source: "dos Santos et al. (2017) PeerJ 5:e3626; curves as published by Shiozawa et al. (2024) J Neurophysiol, doi 10.1152/jn.00161.2024"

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
  scoring: from_f_min    # objective of every (beta, sigma_r) fit: from_f_min (RMSE from rmse_f_min) | all_bins
  beta_ref: 1.0          # the paper's procedure fits sigma_r at this beta first
  refine: true           # also locate the optima off the grid
  sensitivity_rel: 0.02  # relative change of each body parameter in the tornado figure
  refit_beta: [0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.7, 1.0, 1.5, 2.0]
  refit_sigma_r: [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5, 2.0, 3.0]
  confirm: [paper_procedure, rmse]
  groups:                # grid of the per-group and per-subject fits (rules group_fit, subject_fits): wider, since
                         # single subjects and the older group reach beta > 2 and sigma_r < 0.3
    beta: {min: 0.05, max: 10.0, n: 61, include: [0.3, 1.0]}
    sigma_r: {min: 0.02, max: 20.0, n: 61, include: [0.9]}   # grid optima that the workflow simulates with simulation.trials trials

# Monte Carlo uncertainty of the claims in results/report/reproduction.md.
report:
  bootstrap: 2000          # bootstrap replicates over trials for each claim's uncertainty (integer >= 100)
  bootstrap_seed: 20211201 # seed of the bootstrap resampling (integer >= 0)
  stability: 0.9           # a verdict held in fewer replicates than this fraction is marked seed-dependent (0.5 < x < 1)
  replicate_seeds: []      # extra base seeds to simulate the claim sets again; distinct, >= 0, not simulation.base_seed

# Beyond the paper (its Limitations): neural transmission delay and sensory noise,
# u = -K (x(t - delay) + n(t - delay)). Every body model x delay x sensory level in the closed form (with the exact
# delay) and a refit of (beta, sigma_r); the cells of `simulate` also simulated with simulation.trials trials.
# (Any sweep may also take `delay: <s or list>` and `sensory: {sd: [q1, q2, dq1, dq2], kind: white|random_walk}`.)
delay_study:
  body_models: [table1, authors_code]
  set: {alpha: 1.0e+6, beta: 0.3, sigma_r: 0.9}              # the paper's best fit
  delay: [0.0, 0.025, 0.05, 0.06, 0.07, 0.075, 0.1, 0.15]    # s; rounded to whole samples of simulation.fs
  sensory:                   # levels besides none; SD per sample of [q1, q2 (rad), dq1, dq2 (rad/s)]
    - {sd: [0.002, 0.002, 0.01, 0.01], kind: white}
    - {sd: [0.005, 0.005, 0.02, 0.02], kind: white}
    - {sd: [1.0e-4, 1.0e-4, 0.01, 0.01], kind: random_walk}  # angles: random walk with steps of this SD
  simulate: margins          # margins: every delay without sensory noise, every level at the first delay | cross | none
  refit:                     # (beta, sigma_r) grid of the refit with the delay (as fit.beta / fit.sigma_r); beta
                             # costs one delayed frequency response per cell and value, sigma_r is free
    beta: {min: 0.1, max: 2.0, n: 21, include: [0.3, 1.0]}
    sigma_r: {min: 0.3, max: 3.0, n: 41, include: [0.9]}

# Beyond the paper: force-plate recordings in, the post-stroke study of Shiozawa, Sugimoto-Dimitrova,
# Gruben & Hogan (under review; code rikasd/zIP_poststroke). Each group's records -> per-leg IP ratio per band
# (results/recordings/{group}/ip_trials.parquet), the three-parameter (beta, sigma_r, omega) fit of the group's and
# each subject's curve, and the comparisons (results/tables/poststroke_*.csv, results/figures/fig_poststroke.*,
# results/report/poststroke.md). The estimator and fit settings below are the source's (also the schema defaults).
recordings:
  poststroke: true            # the post-stroke study's groups: its wording in the report section
  on_bad_record: error        # a bad record stops the run before any job | skip: left out, listed
  estimator:
    estimator: bpf_geom       # the source's cov / var of each band-passed record | bpf_pca | cpsd_geom | cpsd_pca | cpsd_sdratio
    bands: {f_min: 1.0, f_max: 6.0, f_step: 0.5, bandwidth: 0.5, filter_order: 2, window: none}   # 11 bands
    padlen: matlab            # filtfilt pad 3 (max(len a, len b) - 1), as MATLAB | scipy (3 max(len a, len b))
    detrend: mean             # of theta_F and CoP: mean | none | linear
    demean_fx: true           # Fx made zero-mean before theta_F = -Fx / Fz
    trim_fraction: 0.06       # after filtering keep samples i0 ... N - i0 (1-based), i0 = round(0.06 N)
    com_height_factor: 0.56   # IP divided by 0.56 x the subject's height
    legs: each                # each leg on its own (the source) | sum: one whole-body foot force
    min_cycles: 5.0           # a record keeps >= 5 cycles of its lowest band edge after trimming
    min_gof: null             # null: no masking | e.g. 0.8: a frequency whose goodness of fit is below it is excluded
    spectral: {fs: 100.0, window_s: 5.12, overlap: 0.5, nfft_factor: 2, f_min: 0.45, f_max: 7.95}  # the cpsd_* estimators
  fit:                        # the source's grid: 32 x 36 x 21 = 24,192 cells (alpha = 1e6, Q = I4)
    alpha: 1.0e+6
    beta: [0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8,
           1.9, 2.0, 2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7, 2.8, 2.9, 3.0]
    sigma_r: [0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8,
              1.9, 2.0, 2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7, 2.8, 2.9, 3.0, 5.0, 10.0, 15.0, 20.0]
    omega: [-1.0, -0.9, -0.8, -0.7, -0.6, -0.5, -0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8,
            0.9, 1.0]
    n_boot: 200               # bootstrap replicates over subjects
    seed: 22
  comparison:
    paired: [paretic, nonparetic]   # the same people's two legs: Wilcoxon signed-rank of the subject fits
    reference: controls             # every other group against it: Hedges' g, probability of superiority, power
    n_boot: 2000
    seed: 22
    confidence: 0.95
  reliability:                # test-retest reliability of the IP of one group's repeated trials, each leg on its own
    enabled: true
    group: controls           # 22 subjects x 3 trials
    trial_lengths: [10, 20, 30, 45, 60]   # s, the first seconds of each trial
    definitions: [bpf_geom, bpf_pca, cpsd_gain, cpsd_sdratio, cpsd_geom, cpsd_pca]  # IP definitions studied
    n_boot: 2000              # bootstrap replicates over subjects
    seed: 2021
    confidence: 0.95
    targets: [0.7, 0.8, 0.9]  # reliabilities whose trials needed (Spearman-Brown) are reported
  groups:
    paretic:                  # the paretic leg of 12 people after stroke (one trial each)
      files: {manifest: config/recordings/poststroke/poststroke.csv}
      format: parquet
      time: "time (s)"
      columns:
        paretic: {fap: "paretic Fap (N)", fvert: "paretic Fvert (N)", cop: "paretic CPap (m)"}
      body: {mass_kg: 86.0, height_m: 1.69}   # the group's mean mass and height (groups.json)
      source: "Bartloff, Ochs, Nichols & Gruben (2024) J Biomech 164:111953; as published with Shiozawa, Sugimoto-Dimitrova, Gruben & Hogan (under review), repository rikasd/zIP_poststroke"
    nonparetic:               # the same people's non-paretic leg
      files: {manifest: config/recordings/poststroke/poststroke.csv}
      format: parquet
      time: "time (s)"
      columns:
        non-paretic: {fap: "non-paretic Fap (N)", fvert: "non-paretic Fvert (N)", cop: "non-paretic CPap (m)"}
      body: {mass_kg: 86.0, height_m: 1.69}
      source: "Bartloff, Ochs, Nichols & Gruben (2024) J Biomech 164:111953; as published with Shiozawa, Sugimoto-Dimitrova, Gruben & Hogan (under review), repository rikasd/zIP_poststroke"
    controls:                 # 22 age-matched unimpaired older adults x 3 trials, both legs pooled
      files: {manifest: config/recordings/poststroke/controls.csv}
      format: parquet
      time: "time (s)"
      columns:
        dominant: {fap: "dominant Fap (N)", fvert: "dominant Fvert (N)", cop: "dominant CPap (m)"}
        non-dominant: {fap: "non-dominant Fap (N)", fvert: "non-dominant Fvert (N)", cop: "non-dominant CPap (m)"}
      body: {mass_kg: 68.7, height_m: 1.61}
      source: "dos Santos, Fukuchi, Fukuchi & Duarte (2017) PeerJ 5:e3626; as published with Shiozawa, Sugimoto-Dimitrova, Gruben & Hogan (under review), repository rikasd/zIP_poststroke"
