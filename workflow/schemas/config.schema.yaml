$schema: "https://json-schema.org/draft/2020-12/schema"
description: lightning-pipe configuration (config.yaml)
type: object
additionalProperties: false
properties:
  seed:
    type: integer
    minimum: 0
    default: 0
    description: master seed; every stage derives its seeds from it
  levels:
    type: array
    items: {type: number, minimum: 0, maximum: 1}
    minItems: 2
    default: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
  power:
    type: object
    additionalProperties: false
    default: {}
    properties:
      slope: {type: number, minimum: 0, default: 21.3636}
      intercept: {type: number, minimum: 0, default: 9.5455}
  sequences:
    type: object
    minProperties: 1
    additionalProperties:
      type: object
      additionalProperties: false
      required: [source, role]
      properties:
        source: {enum: [sim, recorded]}
        scenario: {type: string}
        role: {enum: [train, eval]}
        frames: {type: integer, minimum: 2}
        seed: {type: integer, minimum: 0}
        path: {type: string, description: MCAP bag of a recorded sequence}
        reference_paths:
          type: object
          additionalProperties: {type: string}
          description: "recorded reference bags by name, e.g. {ref000: data/.../dark.mcap}"
        capture_level: {type: number, exclusiveMinimum: 0, maximum: 1}
        references: {type: array, items: {type: number, minimum: 0, maximum: 1}}
        stereo: {type: boolean}
        association_tolerance_ms: {type: number, exclusiveMinimum: 0}
        topics: {$ref: "#/$defs/topics"}
        sensor: {$ref: "#/$defs/sensor"}
  recording:
    type: object
    additionalProperties: false
    default: {}
    properties:
      capture_level: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.5}
      references:
        type: array
        items: {type: number, minimum: 0, maximum: 1}
        default: [0.0, 1.0]
      stereo: {type: boolean, default: false}
      association_tolerance_ms: {type: number, exclusiveMinimum: 0, default: 5.0}
      topics: {$ref: "#/$defs/topics", default: {}}
      sensor: {$ref: "#/$defs/sensor", default: {}}
  sim:
    type: object
    additionalProperties: false
    default: {}
    properties:
      width: {type: integer, minimum: 32, multipleOf: 2, default: 320}
      height: {type: integer, minimum: 32, multipleOf: 2, default: 240}
      focal_px: {type: number, exclusiveMinimum: 0, default: 240.0}
      baseline_m: {type: number, exclusiveMinimum: 0, default: 0.12}
      noise: {type: boolean, default: true}
  static:
    type: object
    additionalProperties: false
    default: {}
    properties:
      source: {type: string, default: sim, description: "sim, or a directory in the data/static layout"}
      scenes: {type: integer, minimum: 4, default: 48}
      levels:
        type: array
        items: {type: number, minimum: 0, maximum: 1}
        default: [0.0, 0.25, 0.5, 0.75, 1.0]
      width: {type: integer, minimum: 16, default: 160}
      height: {type: integer, minimum: 16, default: 120}
      buildings:
        type: array
        items: {type: string}
        default: []
        description: "scenario buildings stills may come from (never an eval sequence's or an online run's); the rest are procedural rooms"
      building_fraction: {type: number, minimum: 0, maximum: 1, default: 0.0}
      share:
        type: array
        items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        minItems: 2
        maxItems: 2
        default: [0.003, 0.985]
        description: "ambient share of the 50 % capture, drawn log-uniformly in the odds"
      brightness:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [0.02, 0.35]
      distance_m:
        type: array
        items: {type: number, minimum: 0.3}
        minItems: 2
        maxItems: 2
        default: [0.3, 5.0]
  mit:
    type: object
    additionalProperties: false
    default: {}
    properties:
      source: {type: string, default: sim, description: "sim, or the root of the MIT Multi-Illumination dataset"}
      scenes: {type: integer, minimum: 1, default: 48}
      mip: {type: integer, minimum: 0, maximum: 5, default: 5}
      width: {type: integer, minimum: 16, default: 160}
      height: {type: integer, minimum: 16, default: 120}
      buildings:
        type: array
        items: {type: string}
        default: []
        description: "scenario buildings stills may come from (never an eval sequence's or an online run's); the rest are procedural rooms"
      building_fraction: {type: number, minimum: 0, maximum: 1, default: 0.0}
      share:
        type: array
        items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        minItems: 2
        maxItems: 2
        default: [0.003, 0.985]
        description: "ambient share of the 50 % capture, drawn log-uniformly in the odds"
      brightness:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [0.02, 0.35]
      distance_m:
        type: array
        items: {type: number, minimum: 0.3}
        minItems: 2
        maxItems: 2
        default: [0.3, 5.0]
  scores:
    type: object
    additionalProperties: false
    default: {}
    properties:
      chunks: {type: integer, minimum: 1, default: 2}
      batch_frames: {type: integer, minimum: 1, default: 4}
      scorer:
        type: object
        required: [name]
        default: {name: stability}
        properties: {name: {enum: [stability, maps, r2d2]}}
      matcher:
        type: object
        required: [name]
        default: {name: orb}
        properties: {name: {enum: [orb, mast3r]}}
  oracle:
    type: object
    additionalProperties: false
    default: {}
    properties:
      weights:
        default: tuned
        oneOf:
          - const: tuned
          - type: object
            additionalProperties: false
            required: [lambda_D, lambda_P, lambda_M, lambda_S]
            properties:
              lambda_D: {type: number, minimum: 0}
              lambda_P: {type: number, minimum: 0}
              lambda_M: {type: number, minimum: 0}
              lambda_S: {type: number, minimum: 0}
      feedback:
        type: object
        default: {}
        additionalProperties: false
        properties:
          target: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
          kp: {type: number, minimum: 0}
          ki: {type: number, minimum: 0}
          period_frames: {type: integer, minimum: 1}
          initial_level: {type: number, minimum: 0, maximum: 1}
          deadband: {type: number, minimum: 0}
      figure:
        type: object
        default: {}
        properties: {insets: {type: integer, minimum: 0, maximum: 12}}
  slam:
    type: object
    default: {}
    required: [backend, mode, repeats]
    properties:
      backend: {enum: [orbslam3, external]}
      mode: {enum: [mono, stereo]}
      repeats: {type: integer, minimum: 1}
      sweep_repeats: {type: integer, minimum: 1, default: 1}
      seed: {type: integer, minimum: 0}
      vocabulary: {type: object, default: {}}
      vocabulary_path: {type: string, description: official ORBvoc.txt instead of training one}
  evaluation:
    type: object
    default: {}
    additionalProperties: false
    properties:
      min_run: {type: integer, minimum: 1, default: 10}
      max_time_diff_s: {type: number, exclusiveMinimum: 0, default: 0.01}
  tuning:
    type: object
    default: {}
    properties:
      trials: {type: integer, minimum: 1, default: 12}
      workers: {type: integer, minimum: 1, default: 2}
      seed: {type: integer, minimum: 0, default: 0}
      startup_trials: {type: integer, minimum: 0, default: 4}
      wrmse_cap: {type: number, minimum: 0, default: 5.0}
      power_weight: {type: number, minimum: 0, default: 0.5}
      space: {type: object}
  clid:
    type: object
    default: {}
    properties:
      device: {type: string, default: cpu}
      model: {type: object, default: {}}
      loss: {type: object}
      pretrain: {type: object, default: {}}
      finetune: {type: object, default: {}}
  policy:
    type: object
    default: {}
    required: [enabled]
    properties:
      enabled: {type: boolean, default: true}
      online:
        type: object
        default: {}
        properties:
          frame_rate_hz: {type: number, exclusiveMinimum: 0, default: 10}
          control_hz: {type: number, exclusiveMinimum: 0, default: 1}
          runs:
            type: object
            default: {}
            additionalProperties:
              type: object
              additionalProperties: false
              required: [scenario]
              properties:
                scenario: {type: string}
                seed: {type: integer, minimum: 0, default: 0}
                frames: {type: integer, minimum: 2}
$defs:
  topics:
    type: object
    additionalProperties: false
    properties:
      image: {type: string}
      image_right: {type: string}
      camera_info: {type: string}
      camera_info_right: {type: string}
      pose: {type: string}
      level: {type: string}
  sensor:
    type: object
    additionalProperties: false
    properties:
      black_level: {type: integer, minimum: 0}
      white_level: {type: integer, minimum: 1}
      bit_depth: {type: integer, minimum: 8, maximum: 16}
      cfa: {enum: [RGGB, BGGR, GBRG, GRBG]}
      full_well_e: {type: number, exclusiveMinimum: 0}
      read_noise_e: {type: number, minimum: 0}
