$schema: "https://json-schema.org/draft/2020-12/schema"
description: Study definition of the Shiozawa et al. (2021) reproduction (documented in config/README.md)
type: object
additionalProperties: false
# a study of the paper's sets (sweeps, with every section they need), of recordings alone, or both
anyOf:
  - required: [sweeps]
  - required: [recordings]
dependentRequired:
  sweeps: [body_models, simulation, controller, analysis, comparison, human_data, closed_form, figures, appendix1, fit]
  simulation: [controller]
if: {required: [sweeps]}
then: {properties: {figures: {required: [body_model, best_fit]}}}

$defs:
  posnum: {type: number, exclusiveMinimum: 0}
  human_group:
    type: object
    additionalProperties: false
    required: [file, estimator, body_model, source]
    properties:
      file: {type: string, minLength: 1, description: "CSV with f_center_hz (bpf_*) or f_hz (cpsd_*) and ip_ratio"}
      estimator:
        description: >-
          the IP definition that made the curve (dipbalance.core.definitions); comparisons and fits use the same
          one: bpf_pca (the filter method of eqs. 9-10) or analysis.spectral.estimator
        enum: [cpsd_gain, cpsd_sdratio, cpsd_geom, cpsd_pca, bpf_geom, bpf_pca]
      body_model: {type: string, minLength: 1, description: "a key of body_models: the group's lumped parameters"}
      com_height:
        description: CoM height (m) that the source divided IP heights by; default the body model's upright CoM height
        $ref: "#/$defs/posnum"
      subjects:
        description: optional CSV (subject, trial, f_hz or f_center_hz, ip_ratio) for per-subject fits
        type: string
        minLength: 1
      source: {type: string, minLength: 1}
  fitgrid:
    description: "a list of values > 0, or {min, max, n, include}: n (>= 1) log-spaced values from min to max
      (0 < min < max) plus the values in include"
    oneOf:
      - {type: array, minItems: 1, items: {type: number, exclusiveMinimum: 0}}
      - type: object
        additionalProperties: false
        required: [min, max, n]
        properties:
          min: {type: number, exclusiveMinimum: 0}
          max: {type: number, exclusiveMinimum: 0}
          n: {type: integer, minimum: 1}
          include: {type: array, items: {type: number, exclusiveMinimum: 0}}
  sensory:
    description: "beyond the paper: sensory noise on the fed-back state, u = -K (x(t - delay) + n(t - delay)); sd:
      SD per sample of [q1, q2, dq1, dq2] (rad, rad, rad/s, rad/s); kind: white, or random_walk (the angles'
      noise is the cumulative sum of per-sample steps of that SD, the velocities' stays white)"
    type: object
    additionalProperties: false
    required: [sd]
    properties:
      sd: {type: array, minItems: 4, maxItems: 4, items: {type: number, minimum: 0}}
      kind: {enum: [white, random_walk], default: white}
  window2:
    type: array
    items: {type: number, exclusiveMinimum: 0}
    minItems: 2
    maxItems: 2
  body:
    type: object
    additionalProperties: false
    properties:
      m1: {$ref: "#/$defs/posnum"}
      m2: {$ref: "#/$defs/posnum"}
      l1: {$ref: "#/$defs/posnum"}
      l2: {$ref: "#/$defs/posnum"}
      c1: {$ref: "#/$defs/posnum"}
      c2: {$ref: "#/$defs/posnum"}
      j1: {$ref: "#/$defs/posnum"}
      j2: {$ref: "#/$defs/posnum"}
      g: {$ref: "#/$defs/posnum"}
      mass_matrix_upright:
        type: array
        minItems: 2
        maxItems: 2
        items: {type: array, minItems: 2, maxItems: 2, items: {type: number}}
  recording_group:
    description: "a named group of force-plate recordings: files (a manifest CSV, or a glob with a file-name pattern,
      a heights file and the subjects' label in it), their format, a column map per analysed leg, the group's body and the data's source"
    type: object
    additionalProperties: false
    required: [files, format, columns, body, source]
    properties:
      files:
        description: "{manifest: CSV with subject, trial, path, height_m (paths relative to it)} or {glob, pattern,
          heights, subject_label}: files matching glob (a folder and a shell pattern), subject and trial from the regular expression
          pattern (named groups subject, trial) on each file name, heights from a label<TAB>height_m file"
        type: object
        additionalProperties: false
        properties:
          manifest: {type: string, minLength: 1}
          glob: {type: string, minLength: 1}
          pattern: {type: string, minLength: 1}
          heights: {type: string, minLength: 1}
          subject_label: {type: string, minLength: 1, description: "the heights file's label of a subject, e.g. {subject}"}
        oneOf:
          - required: [manifest]
            not: {anyOf: [{required: [glob]}, {required: [pattern]}, {required: [heights]}, {required: [subject_label]}]}
          - required: [glob, pattern, heights, subject_label]
            not: {required: [manifest]}
      format: {enum: [text, parquet, c3d], description: "text (tab or comma, one header line), parquet or c3d (ezc3d)"}
      time: {type: string, minLength: 1, default: "time (s)", description: "time column (s) of text and Parquet files"}
      columns:
        description: "the analysed legs: leg name -> {fap, fvert, cop} column names (text, parquet) or {platform,
          ap_axis, ap_sign} (c3d: 1-based force platform, the lab axis pointing anterior-posterior, +1 or -1)"
        type: object
        minProperties: 1
        additionalProperties:
          type: object
          additionalProperties: false
          properties:
            fap: {type: string, minLength: 1}
            fvert: {type: string, minLength: 1}
            cop: {type: string, minLength: 1}
            platform: {type: integer, minimum: 1}
            ap_axis: {enum: [x, y]}
            ap_sign: {enum: [1, -1]}
          oneOf:
            - required: [fap, fvert, cop]
              not: {required: [platform]}
            - required: [platform, ap_axis, ap_sign]
              not: {anyOf: [{required: [fap]}, {required: [fvert]}, {required: [cop]}]}
      body:
        description: "the group's body: {mass_kg, height_m} (mean mass and height; de Leva 1996 lumped parameters,
          CoM height recordings.estimator.com_height_factor x height_m; without mass_kg, the mass of
          recordings.mass_bmi x height_m^2) or a body_models name (its upright CoM height)"
        oneOf:
          - type: object
            additionalProperties: false
            required: [height_m]
            properties:
              mass_kg: {$ref: "#/$defs/posnum"}
              height_m: {$ref: "#/$defs/posnum"}
          - {type: string, minLength: 1}
      source: {type: string, minLength: 1}
      on_bad_record:
        enum: [error, skip]
        description: "a bad record of this group (recordings.on_bad_record where omitted): error stops the run before
          any job, naming the file, line, time and value; skip leaves it out and lists it in results/tables/recording_skipped.csv"
  ascending:
    type: array
    minItems: 1
    items: {type: number}
  sweep:
    description: "a sweep has body_model and either the lists alpha, beta and sigma_r (all combinations)
      or points, a list of {alpha, beta, sigma_r}; not both"
    type: object
    additionalProperties: false
    required: [body_model]
    properties:
      body_model:
        oneOf:
          - {type: string}
          - {type: array, minItems: 1, items: {type: string}}
      alpha: {type: array, minItems: 1, items: {$ref: "#/$defs/posnum"}}
      beta: {type: array, minItems: 1, items: {$ref: "#/$defs/posnum"}}
      sigma_r: {type: array, minItems: 1, items: {type: number, minimum: 0}}
      points:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [alpha, beta, sigma_r]
          properties:
            alpha: {$ref: "#/$defs/posnum"}
            beta: {$ref: "#/$defs/posnum"}
            sigma_r: {type: number, minimum: 0}
      delay:
        description: "beyond the paper: feedback delay in s (one value, or a list: every set of the sweep once per
          value); default 0, the paper's u = -K x(t)"
        oneOf:
          - {type: number, minimum: 0}
          - {type: array, minItems: 1, uniqueItems: true, items: {type: number, minimum: 0}}
      sensory: {$ref: "#/$defs/sensory"}
    oneOf:
      - required: [points]
        not: {anyOf: [{required: [alpha]}, {required: [beta]}, {required: [sigma_r]}]}
      - required: [alpha, beta, sigma_r]
        not: {required: [points]}

properties:
  body_models:
    type: object
    minProperties: 1
    additionalProperties: {$ref: "#/$defs/body"}
  simulation:
    type: object
    additionalProperties: false
    required: [fs, duration, trials, base_seed, sigma2, angle_bound, on_failure]
    properties:
      fs: {$ref: "#/$defs/posnum"}
      duration: {$ref: "#/$defs/posnum"}
      trials: {type: integer, minimum: 2}
      base_seed: {type: integer, minimum: 0}
      sigma2: {$ref: "#/$defs/posnum"}
      angle_bound: {$ref: "#/$defs/posnum"}
      on_failure: {enum: [record, error]}
  controller:
    type: object
    additionalProperties: false
    required: [Q]
    properties:
      Q:
        type: array
        minItems: 4
        maxItems: 4
        items: {type: number, minimum: 0}
  analysis:
    type: object
    additionalProperties: false
    required: [f_min, f_max, f_step, bandwidth, filter_order, window, com_height, outlier_sd, confidence]
    properties:
      f_min: {$ref: "#/$defs/posnum"}
      f_max: {$ref: "#/$defs/posnum"}
      f_step: {$ref: "#/$defs/posnum"}
      bandwidth: {$ref: "#/$defs/posnum"}
      filter_order: {type: integer, minimum: 1, maximum: 8}
      window: {enum: [hamming, hann, none]}
      com_height: {enum: [upright, trial_mean]}
      outlier_sd:
        oneOf:
          - {type: "null"}
          - {type: number, exclusiveMinimum: 0}
      confidence: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
      spectral:
        description: >-
          Optional. The co-spectral IP estimator (Welch cross-spectra of theta_F and CoP), computed for every set
          when enabled, and for the human groups whose estimator is a cpsd_* definition.
        type: object
        additionalProperties: false
        default: {}
        properties:
          enabled: {type: boolean, default: false, description: "compute results/ip/{set}/spectral.parquet for every set"}
          fs: {type: number, exclusiveMinimum: 0, default: 100.0, description: "Hz; records are resampled to this rate"}
          window_s: {type: number, exclusiveMinimum: 0, default: 5.12, description: "s, Welch segment (Hann)"}
          overlap: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.5}
          nfft_factor: {type: integer, minimum: 1, default: 2, description: "FFT length / segment length"}
          estimator:
            description: "the cross-spectral IP definition (dipbalance.core.definitions) of the simulated sets' tables"
            enum: [cpsd_gain, cpsd_sdratio, cpsd_geom, cpsd_pca]
            default: cpsd_pca
          f_min: {type: number, minimum: 0, default: 0.45, description: "Hz, lowest bin kept"}
          f_max: {type: number, exclusiveMinimum: 0, default: 7.95, description: "Hz, highest bin kept"}
  comparison:
    type: object
    additionalProperties: false
    required: [low_window, high_window, sign, ci_method, confidence]
    properties:
      low_window: {$ref: "#/$defs/window2"}
      high_window: {$ref: "#/$defs/window2"}
      sign: {enum: [sim_minus_human, human_minus_sim]}
      ci_method: {enum: [t, normal]}
      confidence: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
      human_group:
        description: >-
          the human_data group the paper's comparisons, Fig. 4, the (table1, authors_code) fit and the report use;
          its estimator must be bpf_pca. Default: the only group, or boehm2019_young.
        type: string
        minLength: 1
  human_data:
    description: >-
      Human IP/CoM curves: named groups (each with its file, the estimator that made its curve, its body
      model and source), or one CSV path (a single bpf_pca group named after the file's stem).
    oneOf:
      - {type: string, minLength: 1}
      - type: object
        minProperties: 1
        propertyNames: {pattern: "^[A-Za-z0-9_\\-]+$"}
        additionalProperties: {$ref: "#/$defs/human_group"}
  sweeps:
    type: object
    minProperties: 1
    additionalProperties: {$ref: "#/$defs/sweep"}
  closed_form:
    type: object
    additionalProperties: false
    required: [f_grid]
    properties:
      f_grid:
        type: array
        minItems: 3
        maxItems: 3
        items: {type: number, exclusiveMinimum: 0}
  pathvars:
    description: >-
      Snakemake's path variables: the folder of the study's outputs (<results>, Snakemake's default results) and of
      its jobs' logs (<logs>, default logs)
    type: object
    additionalProperties: false
    properties:
      results: {type: string, minLength: 1}
      logs: {type: string, minLength: 1}
  figures:
    description: "the figures (body_model and best_fit: required in a study of the paper's sets)"
    type: object
    additionalProperties: false
    default: {}
    properties:
      body_model: {type: string}
      best_fit:
        type: object
        additionalProperties: false
        required: [alpha, beta, sigma_r]
        properties:
          alpha: {$ref: "#/$defs/posnum"}
          beta: {$ref: "#/$defs/posnum"}
          sigma_r: {type: number, minimum: 0}
      formats:
        type: array
        minItems: 1
        items: {enum: [png, pdf, svg]}
        default: [png, pdf]
  appendix1:
    type: object
    additionalProperties: false
    required: [body_model, alpha, trials, sigma]
    properties:
      body_model: {type: string}
      alpha: {type: array, minItems: 1, items: {$ref: "#/$defs/posnum"}}
      trials: {type: integer, minimum: 2}
      sigma: {$ref: "#/$defs/posnum"}
  fit:
    type: object
    additionalProperties: false
    required: [body_models, alpha, beta, sigma_r, rmse_f_min, beta_ref, refine, sensitivity_rel, refit_beta,
               refit_sigma_r, confirm]
    properties:
      body_models: {type: array, items: {type: string}}
      alpha: {$ref: "#/$defs/posnum"}
      beta: {$ref: "#/$defs/fitgrid"}
      sigma_r: {$ref: "#/$defs/fitgrid"}
      rmse_f_min: {type: number, minimum: 0}
      scoring:
        description: >-
          the objective of every fit of (beta, sigma_r) to a curve (rules fit_grid, sensitivity, group_fit,
          subject_fits, delay_closed_form): RMSE over the bins from rmse_f_min (from_f_min) or over every bin
          (all_bins); one curve gets one optimum, and the group report shows the other scorings beside it
        enum: [from_f_min, all_bins]
        default: from_f_min
      beta_ref: {$ref: "#/$defs/posnum"}
      refine: {type: boolean}
      sensitivity_rel: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
      groups:
        description: (beta, sigma_r) grid of the per-group and per-subject fits; default fit.beta / fit.sigma_r
        type: object
        additionalProperties: false
        properties:
          beta: {$ref: "#/$defs/fitgrid"}
          sigma_r: {$ref: "#/$defs/fitgrid"}
      refit_beta: {type: array, minItems: 1, items: {$ref: "#/$defs/posnum"}}
      refit_sigma_r: {type: array, minItems: 1, items: {$ref: "#/$defs/posnum"}}
      confirm:
        type: array
        items: {enum: [paper_procedure, paper_procedure_iterated, rmse]}
  report:
    description: >-
      Optional. Monte Carlo uncertainty of the claims in results/report/reproduction.md; every key has a
      default, and an omitted section means all defaults.
    type: object
    additionalProperties: false
    default: {}
    properties:
      bootstrap:
        description: bootstrap replicates over trials for the Monte Carlo uncertainty of each claim
        type: integer
        minimum: 100
        default: 2000
      bootstrap_seed:
        description: seed of the bootstrap resampling
        type: integer
        minimum: 0
        default: 20211201
      stability:
        description: a verdict held in fewer than this fraction of the bootstrap replicates is marked seed-dependent
        type: number
        exclusiveMinimum: 0.5
        exclusiveMaximum: 1
        default: 0.9
      replicate_seeds:
        description: >-
          extra base seeds under which the sets the claims use are simulated again, to validate the bootstrap;
          distinct, and none equal to simulation.base_seed (checked by dipbalance.pipeline.config)
        type: array
        uniqueItems: true
        items: {type: integer, minimum: 0}
        default: []
      level:
        description: >-
          level of the three-outcome rule: the TOST equivalence test (reproduced) and the Holm-corrected test of
          no difference (differs)
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 0.5
        default: 0.05
      margins:
        description: equivalence margins of the three-outcome rule (claims.csv column margin)
        type: object
        additionalProperties: false
        default: {}
        properties:
          ip_ratio:
            description: >-
              IP/CoM quantities (asymptotes, differences from the human curve); relative changes use it relative
              to the paper's best-fit asymptote
            type: number
            exclusiveMinimum: 0
            default: 0.02
          crossing_hz:
            description: crossing frequencies (Hz; the default is one analysis band)
            type: number
            exclusiveMinimum: 0
            default: 0.2
  delay_study:
    description: >-
      Optional (beyond the paper's Limitations). Feedback delay and sensory noise at one set: every body model x
      delay x sensory-noise level in the closed form (with the grid refit of beta and sigma_r), the cells chosen by
      simulate also simulated; results/tables/delay_effect.csv, results/figures/delay_effect.*,
      results/report/delay.md. Omitted: no such study.
    type: object
    additionalProperties: false
    required: [body_models, delay]
    properties:
      body_models: {type: array, minItems: 1, uniqueItems: true, items: {type: string}}
      set:
        description: the set studied; default the paper's best fit (1e6, 0.3, 0.9)
        type: object
        additionalProperties: false
        required: [alpha, beta, sigma_r]
        default: {alpha: 1.0e+6, beta: 0.3, sigma_r: 0.9}
        properties:
          alpha: {$ref: "#/$defs/posnum"}
          beta: {$ref: "#/$defs/posnum"}
          sigma_r: {type: number, exclusiveMinimum: 0}
      delay:
        description: feedback delays (s); the first is the delay of the sensory-noise levels' simulations
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: number, minimum: 0}
      sensory:
        description: sensory-noise levels besides none (which is always included)
        type: array
        items: {$ref: "#/$defs/sensory"}
        default: []
      simulate:
        description: >-
          cells also simulated (simulation.trials trials each): margins (every delay without sensory noise, every
          sensory level at the first delay), cross (every cell) or none (closed form only)
        enum: [margins, cross, none]
        default: margins
      refit:
        description: the (beta, sigma_r) grid of the refit; default the grids of fit
        type: object
        additionalProperties: false
        default: {}
        properties:
          beta: {$ref: "#/$defs/fitgrid"}
          sigma_r: {$ref: "#/$defs/fitgrid"}
  recordings:
    description: >-
      Optional. Force-plate recordings in: named groups of records, each leg-record's IP ratio per band
      (recordings.estimator), the three-parameter (beta, sigma_r, omega) fit of each group's and each subject's curve
      (recordings.fit), the comparisons between groups (recordings.comparison) and the test-retest reliability of one
      group (recordings.reliability). Omitted: no such study.
    type: object
    additionalProperties: false
    required: [groups]
    properties:
      poststroke:
        type: boolean
        default: false
        description: "true: the groups are the post-stroke study's (its wording in the report section); false: the
          section names the groups and their sources only"
      mass_bmi:
        type: number
        exclusiveMinimum: 0
        default: 22.0
        description: "the body-mass index (kg/m^2) of a group body given by its height alone: mass_kg = mass_bmi x
          height_m^2 (22: about the middle of the WHO normal range, 18.5-25)"
      on_bad_record:
        enum: [error, skip]
        default: error
        description: "a bad record (any group that does not set its own): error stops the run before any job, naming
          the file, line, time and value; skip leaves it out and lists it in results/tables/recording_skipped.csv"
      estimator:
        description: the recording estimator (dipbalance.core.recordings.RecordingSettings); defaults are the post-stroke analysis'
        type: object
        additionalProperties: false
        default: {}
        properties:
          estimator:
            description: the IP definition (dipbalance.core.definitions); bpf_geom is the post-stroke source's
            enum: [cpsd_gain, cpsd_sdratio, cpsd_geom, cpsd_pca, bpf_geom, bpf_pca]
            default: bpf_geom
          bands:
            type: object
            additionalProperties: false
            default: {}
            properties:
              f_min: {type: number, exclusiveMinimum: 0, default: 1.0}
              f_max: {type: number, exclusiveMinimum: 0, default: 6.0}
              f_step: {type: number, exclusiveMinimum: 0, default: 0.5}
              bandwidth: {type: number, exclusiveMinimum: 0, default: 0.5}
              filter_order: {type: integer, minimum: 1, maximum: 8, default: 2}
              window: {enum: [none, hamming, hann], default: none}
          padlen: {enum: [matlab, scipy], default: matlab}
          detrend: {enum: [mean, none, linear], default: mean}
          demean_fx: {type: boolean, default: true}
          trim_fraction: {type: number, minimum: 0, exclusiveMaximum: 0.5, default: 0.06}
          com_height_factor: {type: number, exclusiveMinimum: 0, default: 0.56}
          legs: {enum: [each, sum], default: each}
          min_cycles: {type: number, exclusiveMinimum: 0, default: 5.0}
          min_gof:
            description: >-
              a leg-record's frequency whose goodness of fit is below this is masked (excluded from the group curve
              and the fits); null: none (0.8 with bpf_pca: the variance-accounted-for rule attributed to the
              post-stroke study)
            oneOf:
              - {type: "null"}
              - {type: number, exclusiveMinimum: 0, maximum: 1}
            default: null
          spectral:
            type: object
            additionalProperties: false
            default: {}
            properties:
              fs: {type: number, exclusiveMinimum: 0, default: 100.0}
              window_s: {type: number, exclusiveMinimum: 0, default: 5.12}
              overlap: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.5}
              nfft_factor: {type: integer, minimum: 1, default: 2}
              f_min: {type: number, minimum: 0, default: 0.45}
              f_max: {type: number, exclusiveMinimum: 0, default: 7.95}
      fit:
        description: the three-parameter grid fit (dipbalance.fit.recordings); defaults are the post-stroke study's grid
        type: object
        additionalProperties: false
        default: {}
        properties:
          alpha: {type: number, exclusiveMinimum: 0, default: 1.0e+6}
          beta:
            allOf: [{$ref: "#/$defs/ascending"}, {items: {exclusiveMinimum: 0}}]
            default: [0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7, 2.8, 2.9, 3.0]
          sigma_r:
            allOf: [{$ref: "#/$defs/ascending"}, {items: {exclusiveMinimum: 0}}]
            default: [0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7, 2.8, 2.9, 3.0, 5.0, 10.0, 15.0, 20.0]
          omega:
            allOf: [{$ref: "#/$defs/ascending"}, {items: {minimum: -1, maximum: 1}}]
            default: [-1.0, -0.9, -0.8, -0.7, -0.6, -0.5, -0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
          n_boot: {type: integer, minimum: 10, default: 200, description: "bootstrap replicates over subjects (records for one subject)"}
          seed: {type: integer, minimum: 0, default: 22}
      comparison:
        description: the comparisons of the per-subject parameters between groups
        type: object
        additionalProperties: false
        default: {}
        properties:
          paired:
            description: two groups of the same subjects compared within people (Wilcoxon signed-rank); null for none
            oneOf:
              - {type: "null"}
              - {type: array, minItems: 2, maxItems: 2, uniqueItems: true, items: {type: string}}
            default: [paretic, nonparetic]
          reference:
            description: the group every other group is compared with (Hedges' g, probability of superiority, power); null for none
            oneOf:
              - {type: "null"}
              - {type: string, minLength: 1}
            default: controls
          n_boot: {type: integer, minimum: 100, default: 2000}
          seed: {type: integer, minimum: 0, default: 22}
          confidence: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.95}
      reliability:
        description: >-
          test-retest reliability of the IP of one group's repeated trials, each leg on its own
          (dipbalance.fit.reliability): ICC(A,1), ICC(C,1) per band and of the whole curve at each trial length, SEM,
          MDC95, trials needed, the mean CoP velocity's and each record's fitted parameters'
        type: object
        additionalProperties: false
        default: {}
        properties:
          enabled: {type: boolean, default: true, description: "false: no reliability study"}
          group: {type: string, minLength: 1, default: controls, description: "a recordings group with 2 or more trials per subject"}
          trial_lengths:
            description: seconds cut from the start of every trial (each at most the shortest record's length)
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, exclusiveMinimum: 0}
            default: [10, 20, 30, 45, 60]
          definitions:
            description: >-
              the IP definitions whose reliability is studied (dipbalance.core.definitions), each on the settings of
              recordings.estimator; the per-record fits use recordings.estimator.estimator alone (added if absent)
            type: array
            minItems: 1
            uniqueItems: true
            items: {enum: [cpsd_gain, cpsd_sdratio, cpsd_geom, cpsd_pca, bpf_geom, bpf_pca]}
            default: [bpf_geom, bpf_pca, cpsd_gain, cpsd_sdratio, cpsd_geom, cpsd_pca]
          n_boot: {type: integer, minimum: 100, default: 2000, description: "bootstrap replicates over subjects"}
          seed: {type: integer, minimum: 0, default: 2021}
          confidence: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.95}
          targets:
            description: reliabilities for which the trials needed (Spearman-Brown) are reported
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
            default: [0.7, 0.8, 0.9]
      groups:
        type: object
        minProperties: 1
        propertyNames: {pattern: "^[A-Za-z0-9_\\-]+$"}
        additionalProperties: {$ref: "#/$defs/recording_group"}
