$schema: "https://json-schema.org/draft/2020-12/schema"
description: Study definition of the Shiozawa et al. (2021) reproduction (documented in config/README.md)
type: object
additionalProperties: false
required: [body_models, simulation, controller, analysis, comparison, human_data, sweeps, closed_form, figures, appendix1, fit]

$defs:
  posnum: {type: number, exclusiveMinimum: 0}
  fitgrid:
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
  sweep:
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
  human_data: {type: string, minLength: 1}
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
  figures:
    type: object
    additionalProperties: false
    required: [body_model, best_fit, formats]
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
      beta_ref: {$ref: "#/$defs/posnum"}
      refine: {type: boolean}
      sensitivity_rel: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
      refit_beta: {type: array, minItems: 1, items: {$ref: "#/$defs/posnum"}}
      refit_sigma_r: {type: array, minItems: 1, items: {$ref: "#/$defs/posnum"}}
      confirm:
        type: array
        items: {enum: [paper_procedure, paper_procedure_iterated, rmse]}
