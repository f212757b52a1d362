$schema: "https://json-schema.org/draft/2020-12/schema"
# The one source of truth of lightning-pipe's configuration: every key, its type and its
# default. The workflow validates config.yaml against this file (filling the defaults), and
# every stage command checks its --params block against its sub-schema here
# (lightning_pipe.params), so no default is written twice and every typo fails at load,
# naming the key. Every object is closed (additionalProperties: false).
description: lightning-pipe configuration (config.yaml)
type: object
additionalProperties: false
required: [sequences]
properties:
  seed:
    type: integer
    minimum: 0
    default: 0
    description: master seed; every stage derives its seeds from it
  levels: {$ref: "#/$defs/levels"}
  power: {$ref: "#/$defs/power"}
  sequences:
    type: object
    minProperties: 1
    description: offline sequences by name (the name becomes a path component)
    propertyNames: {$ref: "#/$defs/name"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [source, role]
      properties:
        source: {enum: [sim, recorded]}
        scenario: {$ref: "#/$defs/name"}
        role: {enum: [train, eval]}
        frames: {type: integer, minimum: 2}
        seed: {type: integer, minimum: 0}
        path: {type: string, minLength: 1, description: MCAP bag of a recorded sequence}
        reference_paths:
          type: object
          propertyNames: {pattern: "^ref[0-9]{3}$"}
          additionalProperties: {type: string, minLength: 1}
          description: "recorded reference bags by name, e.g. {ref000: data/.../dark.mcap}"
        capture_level: {type: number, exclusiveMinimum: 0, maximum: 1}
        references: {type: array, items: {type: number, minimum: 0, maximum: 1}}
        stereo: {type: boolean}
        association_tolerance_ms: {type: number, exclusiveMinimum: 0}
        topics: {$ref: "#/$defs/topics"}
        sensor: {$ref: "#/$defs/sensor"}
        intrinsics: {$ref: "#/$defs/intrinsics"}
  recording:
    type: object
    additionalProperties: false
    default: {}
    description: recording defaults of every sequence (a sequence entry may override any)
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
    description: the virtual robot's camera (simulated sequences)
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
    description: static scenes (CLID fine-tuning and the fidelity table)
    properties:
      source: {type: string, minLength: 1, default: sim, description: "sim, or a directory in the data/static layout"}
      scenes: {type: integer, minimum: 4, default: 200}
      levels:
        type: array
        items: {type: number, minimum: 0, maximum: 1}
        minItems: 2
        default: [0.0, 0.25, 0.5, 0.75, 1.0]
      width: {type: integer, minimum: 16, multipleOf: 2, default: 160}
      height: {type: integer, minimum: 16, multipleOf: 2, default: 120}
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
        description: "median luminance of the 50 % capture: relative photometry draws it log-uniformly; calibrated redraws the share until the capture falls in this range (the fixed exposure's), and drops views where none does"
      photometry:
        enum: [relative, calibrated]
        default: relative
        description: "relative: A and S both rescaled to a drawn brightness (the LED's strength and the exposure vary per still); calibrated: S stays at the robot's LED and fixed exposure, only A is scaled to the drawn share (measured worse on the sequences: README, CLID)"
      distance_m:
        type: array
        items: {type: number, minimum: 0.3}
        minItems: 2
        maxItems: 2
        default: [0.3, 5.0]
        description: "camera-to-surface distance of a surface viewpoint (viewpoints: surface only)"
      viewpoints:
        enum: [surface, robot]
        default: surface
        description: "surface: a photographer's view of a chosen surface from distance_m; robot: the robot camera's poses (its height and pitch, looking along the room; in a building, that building's own path, jittered), for photometry: calibrated (measured worse on the sequences: README, CLID)"
  mit:
    type: object
    additionalProperties: false
    default: {}
    description: MIT-layout pre-training pairs
    properties:
      source: {type: string, minLength: 1, default: sim, description: "sim, or the root of the MIT Multi-Illumination dataset"}
      scenes: {type: integer, minimum: 1, default: 400}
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
        description: "median luminance of the 50 % capture: relative photometry draws it log-uniformly; calibrated redraws the share until the capture falls in this range (the fixed exposure's), and drops views where none does"
      photometry:
        enum: [relative, calibrated]
        default: relative
        description: "relative: A and S both rescaled to a drawn brightness (the LED's strength and the exposure vary per still); calibrated: S stays at the robot's LED and fixed exposure, only A is scaled to the drawn share (measured worse on the sequences: README, CLID)"
      distance_m:
        type: array
        items: {type: number, minimum: 0.3}
        minItems: 2
        maxItems: 2
        default: [0.3, 5.0]
        description: "camera-to-surface distance of a surface viewpoint (viewpoints: surface only)"
      viewpoints:
        enum: [surface, robot]
        default: surface
        description: "surface: a photographer's view of a chosen surface from distance_m; robot: the robot camera's poses (its height and pitch, looking along the room; in a building, that building's own path, jittered), for photometry: calibrated (measured worse on the sequences: README, CLID)"
  scores:
    type: object
    additionalProperties: false
    default: {}
    description: image utility D[t, k] and matching score M[t, k, l] caches
    properties:
      chunks: {type: integer, minimum: 1, default: 2, description: jobs per sequence}
      batch_frames: {type: integer, minimum: 1, default: 4}
      scorer:
        default: {name: stability}
        oneOf:
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name: {const: stability}
              cell: {type: integer, minimum: 4, default: 16}
              border: {type: integer, minimum: 16, default: 16}
              fast_threshold: {type: integer, minimum: 1, maximum: 254, default: 12}
              per_cell: {type: integer, minimum: 1, default: 2}
              radius: {type: number, exclusiveMinimum: 0, default: 1.5}
              ratio: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.8}
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name: {const: maps}
              entry_point: {type: [string, "null"], default: null}
              options: {type: object, default: {}, description: passed to the entry point as is}
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name: {const: r2d2}
              repo: {type: [string, "null"], default: null}
              weights: {type: [string, "null"], default: null}
              device: {type: string, default: cpu}
      matcher:
        default: {name: orb}
        oneOf:
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name: {const: orb}
              nfeatures: {type: integer, minimum: 8, default: 500}
              nlevels: {type: integer, minimum: 1, maximum: 16, default: 8}
              scale_factor: {type: number, exclusiveMinimum: 1, default: 1.2}
              fast_threshold: {type: integer, minimum: 1, maximum: 254, default: 12}
              patch_size: {type: integer, minimum: 7, maximum: 63, default: 31}
              max_distance: {type: number, minimum: 0, maximum: 256, default: 64}
              ratio: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.9}
              geometry: {enum: [fundamental, essential], default: fundamental}
              ransac_threshold: {type: number, exclusiveMinimum: 0, default: 1.0}
              confidence: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.99}
              max_matches: {type: integer, minimum: 1, description: "default: nfeatures"}
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name: {const: mast3r}
              model: {type: string, default: naver/MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric}
              size: {type: integer, minimum: 64, default: 512}
              subsample: {type: integer, minimum: 1, default: 8}
              device: {type: string, default: cuda}
  oracle:
    type: object
    additionalProperties: false
    default: {}
    properties:
      weights:
        default: tuned
        description: '"tuned" (Optuna) or {lambda_D, lambda_P, lambda_M, lambda_S}'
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
        description: the brightness-feedback baseline (a PI controller on mean brightness)
        properties:
          target: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.45}
          kp: {type: number, minimum: 0, default: 0.5}
          ki: {type: number, minimum: 0, default: 1.0}
          period_frames: {type: integer, minimum: 1, default: 10}
          initial_level: {type: number, minimum: 0, maximum: 1, default: 0.5}
          deadband: {type: number, minimum: 0, maximum: 1, default: 0.02}
      figure:
        type: object
        default: {}
        additionalProperties: false
        properties: {insets: {type: integer, minimum: 1, maximum: 12, default: 5}}
      calibration:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          Energy-term calibration: D and M are mapped to [0, 1] by the [lo, hi] percentiles
          of their values pooled over the training sequences' score caches
        properties:
          percentiles:
            type: array
            items: {type: number, minimum: 0, maximum: 100}
            minItems: 2
            maxItems: 2
            default: [5.0, 95.0]
          tracking_risk:
            type: object
            default: {}
            additionalProperties: false
            description: >-
              The tracking risk beside the linear matching term (oracle/risk.py): the
              calibrated M is lowered by weight * (1 - p(M)/p_max), p the tracked share of the
              training sequences' constant-level relit SLAM runs per M bin. Fixed, not tuned:
              at the paper config's tuned weights its training grid (0, 1, 3, 10) tracked
              every frame and chose 3; the term acts at power-heavy weights (docs/oracle.md)
            properties:
              weight:
                type: number
                minimum: 0
                default: 3.0
                description: w relative to the linear M term (lambda_M = 1); 0 turns the term off
              bins:
                type: array
                items: {type: number, minimum: 0, maximum: 1}
                minItems: 2
                default: [0.0, 0.01, 0.02, 0.03, 0.04, 0.06, 0.08, 0.12, 0.2, 1.0]
                description: >-
                  M bin edges (verified matches / 500) of the tracked share; fine below the
                  knee (15-30 matches), where the share changes fastest
          relit_trust:
            type: object
            default: {}
            additionalProperties: false
            description: >-
              Levels whose relit frames the training sequences' real reference recordings
              contradict are left out of every schedule (oracle/trust.py): at each reference
              level other than the capture's, a frame is optimistic when the relit constant
              runs track it in at least relit_tracked of their runs and the recorded runs in
              at most recorded_tracked; a share of optimistic frames above tolerance on any
              training sequence makes that level, and every level beyond it away from the
              capture level, untrusted (docs/oracle.md, "Trusted levels")
            properties:
              enabled: {type: boolean, default: true}
              tolerance:
                type: number
                minimum: 0
                maximum: 1
                default: 0.05
                description: largest share of optimistic frames a trusted level may have
              relit_tracked:
                type: number
                minimum: 0
                maximum: 1
                default: 0.6
                description: share of relit runs that must track a frame (3 of 5)
              recorded_tracked:
                type: number
                minimum: 0
                maximum: 1
                default: 0.2
                description: share of recorded runs that may track it at most (1 of 5)
  slam:
    type: object
    default: {}
    additionalProperties: false
    properties:
      backend: {enum: [orbslam3, external], default: orbslam3}
      mode: {enum: [mono, stereo], default: mono, description: stereo needs recording.stereo}
      repeats: {type: integer, minimum: 1, maximum: 100, default: 3, description: runs of each headline condition}
      sweep_repeats: {type: integer, minimum: 1, default: 1, description: runs of each other constant level}
      threads:
        type: integer
        minimum: 1
        maximum: 256
        default: 2
        description: >-
          cores a SLAM job claims from the scheduler (runs, tuning workers, the tuning recheck).
          One stereo ORB-SLAM3 run keeps about 2.3 cores busy (tracking, local mapping, loop
          closing, the two extractors) and is paced in real time: a run beside a heavy job
          lost tracking it kept alone, while two runs at a time agreed with runs alone on 24
          of 25 conditions (docs/performance.md, "SLAM runs alone"). At --cores 2 a SLAM
          job runs with nothing beside it. A scheduling claim only: no output depends on it, and changing it reruns
          nothing.
      seed: {type: integer, minimum: 0, maximum: 2147483647, default: 0, description: "set by the workflow from the master seed (the capture noise of relit frames, as in the score caches)"}
      pace_ms:
        type: [number, "null"]
        minimum: 0
        maximum: 10000
        default: null
        description: "wall-clock time per frame fed to the tracker; null: 30 ms mono, 0 stereo"
      timeout_s:
        type: [number, "null"]
        minimum: 0.1
        maximum: 86400
        default: null
        description: "null: 60 s + 0.5 s per frame (catches hangs, not slow runs)"
      sensor_noise: {type: boolean, default: true, description: "relit frames through the one capture model (false: the noise-free expectation, an ablation)"}
      orb:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          FAST thresholds below ORB-SLAM3's usual 20/7: on the simulator's 320x240 rooms 20/7
          never initialised monocular tracking, 8/4 did. At 96x72 n_levels 8 crashes
          ORB-SLAM3 on the first frame: use 3 or 4 there.
        properties:
          n_features: {type: integer, minimum: 50, maximum: 20000, default: 1000}
          scale_factor: {type: number, minimum: 1.01, maximum: 4.0, default: 1.2}
          n_levels: {type: integer, minimum: 1, maximum: 16, default: 8}
          ini_th_fast: {type: integer, minimum: 1, maximum: 255, default: 8}
          min_th_fast: {type: integer, minimum: 1, maximum: 255, default: 4}
      stereo_th_depth: {type: number, minimum: 1, maximum: 1000, default: 40.0}
      fps: {type: [integer, "null"], minimum: 1, maximum: 1000, default: null, description: "null: from the median frame interval"}
      external:
        type: object
        default: {}
        additionalProperties: false
        description: a MASt3R-SLAM-style external tracker (image folder + calib -> TUM)
        properties:
          command: {type: [string, "null"], default: null}
          cwd: {type: [string, "null"], default: null}
          trajectory: {type: [string, "null"], default: null}
          timestamps: {enum: [index_fps, seconds], default: index_fps}
          fps: {type: number, minimum: 0.001, maximum: 10000, default: 30.0}
          env: {type: object, additionalProperties: {type: string}, default: {}}
      vocabulary:
        type: object
        default: {}
        additionalProperties: false
        description: DBoW2 vocabulary trained from the training sequences' frames
        properties:
          branching: {type: integer, minimum: 2, maximum: 20, default: 10}
          depth: {type: integer, minimum: 1, maximum: 10, default: 4, description: "levels of the tree (at most branching^depth words); 4 loads in 0.07 s against 0.5-0.7 s at 5, at the same WRMSE"}
          iterations: {type: integer, minimum: 1, maximum: 1000, default: 10}
          seed: {type: integer, minimum: 0, maximum: 2147483647, default: 0}
          features_per_frame: {type: integer, minimum: 50, maximum: 20000, default: 1000}
          frame_stride: {type: integer, minimum: 1, maximum: 100000, default: 2}
          max_frames: {type: [integer, "null"], minimum: 1, maximum: 10000000, default: null}
      vocabulary_path: {type: string, minLength: 1, description: official ORBvoc.txt instead of training one}
  evaluation:
    type: object
    default: {}
    additionalProperties: false
    properties:
      min_run: {type: integer, minimum: 1, maximum: 10000, default: 10, description: OK frames in a row that count as sustained tracking}
      max_time_diff_s: {type: number, exclusiveMinimum: 0, maximum: 10, default: 0.01}
  tuning:
    type: object
    default: {}
    additionalProperties: false
    description: Optuna (TPE) tuning of the oracle weights on the training sequences
    properties:
      trials: {type: integer, minimum: 1, default: 12, description: trials in all (shared by the workers)}
      workers: {type: integer, minimum: 1, default: 2}
      seed: {type: integer, minimum: 0, default: 0}
      startup_trials: {type: integer, minimum: 0, default: 4, description: random trials before TPE}
      wrmse_cap: {type: number, minimum: 0, default: 5.0, description: cost of a failed run (metres)}
      cost_scale: {type: string, enum: [log, linear], default: linear, description: "log: a run costs ln(capped WRMSE), so every training sequence counts by the relative change of its WRMSE; linear: the capped WRMSE in metres"}
      power_weight: {type: number, minimum: 0, default: 0.1, description: "cost per unit of P/P(100 %), in the units of the run cost"}
      lost_weight: {type: number, minimum: 0, default: 2.0, description: "cost of a run that tracks no frame, times (1 - tracked fraction)"}
      storage: {type: string, default: "", description: "'' = the SQLite file; journal:PATH or a *.journal path = Optuna journal file (works across nodes on a shared FS); or an RDB URL (${VAR} expanded from the environment)"}
      slam_repeats: {type: integer, minimum: 1, default: 3, description: SLAM runs per training sequence and trial}
      run_aggregate: {type: string, enum: [mean, median], default: mean, description: "a training sequence's cost in a trial from its runs' costs. mean: the expected cost, so a schedule that loses the map in one run of three pays for it (the cap bounds that run); median: that run is ignored (the 80caa01 study's best trial hid such a loss; docs/oracle.md, 'The median hid a lost map')"}
      slam_one_process: {type: boolean, default: true, description: "a trial's SLAM repeats of one schedule run in one ORB-SLAM3 process, reset between them (bench/slam_one_process.py: 0.78-0.83x the seconds per repeat, C and ATE within the repeat spread); false: one process per repeat"}
      recheck:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          After the study, its best `trials` run `repeats` more SLAM runs per training
          sequence each, and the best objective over all their runs wins (0 trials: the
          study's minimum wins, luck included).
        properties:
          trials: {type: integer, minimum: 0, default: 0}
          repeats: {type: integer, minimum: 1, default: 3}
      stability_seeds:
        type: array
        items: {type: integer, minimum: 0}
        default: []
        description: further tuning seeds whose weights and schedules are reported beside the primary seed's
      space:
        type: object
        default: {}
        additionalProperties: false
        description: log-uniform bounds of the searched weights (lambda_M = 1; the calibrated terms all live in [0, 1])
        properties:
          lambda_D: {$ref: "#/$defs/bounds", default: [0.01, 10.0]}
          lambda_P: {$ref: "#/$defs/bounds", default: [0.01, 10.0]}
          lambda_S: {$ref: "#/$defs/bounds", default: [0.01, 5.0]}
  clid:
    type: object
    default: {}
    additionalProperties: false
    description: CLID relighting network (U-Net; A and S_F heads, learnable light colour C_F)
    properties:
      seed: {type: integer, minimum: 0, default: 0, description: "set by the workflow from the master seed"}
      device: {type: string, pattern: "^(cpu|cuda(:[0-9]+)?)$", default: cpu}
      model:
        type: object
        default: {}
        additionalProperties: false
        properties:
          depth: {type: integer, minimum: 1, maximum: 6, default: 3, description: 2x downsamplings}
          base_channels: {type: integer, minimum: 1, default: 16}
          max_channels: {type: integer, minimum: 1, default: 256}
          head: {enum: [ambient_ratio, ratio, direct], default: ambient_ratio}
          scale: {enum: [1, 2, 4], default: 2, description: the U-Net runs at 1/scale resolution}
          global_context: {type: boolean, default: true}
          light_channels: {enum: [1, 3], default: 3}
          norm: {enum: [none, batch], default: batch}
          saturation_ramp: {type: integer, minimum: 0, maximum: 16, default: 4}
      loss:
        type: object
        default: {}
        additionalProperties: false
        properties:
          linear: {type: number, minimum: 0, default: 1.0}
          gamma: {type: number, minimum: 0, default: 1.0}
      pretrain:
        type: object
        default: {}
        additionalProperties: false
        properties:
          steps: {type: integer, minimum: 0, default: 800}
          batch_size: {type: integer, minimum: 1, default: 8}
          lr: {type: number, exclusiveMinimum: 0, default: 2.0e-3}
          crop: {$ref: "#/$defs/crop", default: [120, 160]}
          targets: {type: integer, minimum: 2, default: 4}
          sensor_noise: {type: boolean, default: true}
          ambient_gain: {$ref: "#/$defs/gain", default: [0.25, 2.0]}
          light_gain: {$ref: "#/$defs/gain", default: [0.5, 2.0]}
          weights: {$ref: "#/$defs/clid_weights", default: {zero: 0.0}}
      finetune:
        type: object
        default: {}
        additionalProperties: false
        properties:
          steps: {type: integer, minimum: 0, default: 1200}
          batch_size: {type: integer, minimum: 1, default: 8}
          lr: {type: number, exclusiveMinimum: 0, default: 2.0e-3}
          crop: {$ref: "#/$defs/crop", default: [120, 160]}
          heldout_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.25}
          split_seed: {type: integer, minimum: 0, default: 0}
          curve_every: {type: integer, minimum: 0, default: 200, description: "every N steps (and the last) log held-out PSNR/SSIM, the learning curve (0: off)"}
          curve_scenes: {type: integer, minimum: 1, default: 12, description: held-out scenes of the learning curve}
          calibrate: {type: boolean, default: false, description: fit the image-level rho calibration on the training scenes}
          ambient_gain: {$ref: "#/$defs/gain", default: [0.5, 2.0]}
          light_gain: {$ref: "#/$defs/gain", default: [0.7, 1.4]}
          weights: {$ref: "#/$defs/clid_weights", default: {}}
      denoise:
        type: object
        default: {}
        additionalProperties: false
        description: Lee-filter the capture before it is split (sensor-noise-aware), for relight and relight-eval
        properties:
          enabled: {type: boolean, default: false}
          window: {type: integer, minimum: 3, default: 5}
      relight:
        type: object
        default: {}
        additionalProperties: false
        properties:
          batch_size: {type: integer, minimum: 1, default: 8}
          right: {type: boolean, default: true, description: also decompose the right camera}
          stereo_consistent:
            type: object
            default: {}
            additionalProperties: false
            description: >-
              Re-split each right frame with the left frame's flash share, carried over by
              block matching (clid/stereo.py): both views then relight alike, as real cameras
              record alike.
            properties:
              enabled: {type: boolean, default: true}
              max_disparity: {type: integer, minimum: 16, maximum: 512, multipleOf: 16, default: 64, description: "pixels (f * baseline / nearest depth; the matcher leaves this many columns at the right edge of the right view unmatched)"}
              block: {type: integer, minimum: 1, maximum: 15, default: 5, description: odd block size of the matcher}
      eval:
        type: object
        default: {}
        additionalProperties: false
        properties:
          transitions:
            type: array
            minItems: 1
            items:
              type: array
              minItems: 2
              maxItems: 2
              items: {type: number, minimum: 0, maximum: 1}
            default: [[0.25, 0.5], [0.5, 1.0], [1.0, 0.5], [0.75, 0.25], [0.5, 0.0], [1.0, 0.0]]
          orb_features: {type: integer, minimum: 1, default: 2000}
          batch_size: {type: integer, minimum: 1, default: 8}
          figure_steps: {type: integer, minimum: 2, default: 11}
  clid_variants:
    type: object
    default: {}
    description: >-
      Other CLID configurations for Table I's comparison, each trained and scored on the same
      stills as the default (`snakemake --cores 2 clid_variants`, not part of the main job):
      name -> keys of the clid block that differ (merged over it; checked as a clid block)
    additionalProperties: {type: object}
  policy:
    type: object
    default: {}
    additionalProperties: false
    description: ILC policy (behaviour cloning of the oracle) and its online runs
    properties:
      enabled: {type: boolean, default: true}
      strides: {type: array, minItems: 1, uniqueItems: true, items: {type: integer, minimum: 1}, default: [8, 9, 10, 11, 12]}
      observations: {enum: [schedule, every_level], default: every_level, description: "tuples show each frame under the oracle's level Δ frames earlier (schedule: the paper), or under every candidate level, labelled with the oracle's level (every_level: the states a straying policy visits)"}
      input_width: {type: integer, minimum: 8, maximum: 1024, default: 80}
      input_height: {type: integer, minimum: 8, maximum: 1024, default: 60}
      sensor_noise: {type: boolean, default: true}
      hidden: {type: array, uniqueItems: true, items: {type: integer, minimum: 1}, default: [128]}
      dropout: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.1}
      finetune_encoder: {type: boolean, default: false}
      epochs: {type: integer, minimum: 1, default: 60}
      batch_size: {type: integer, minimum: 1, default: 64}
      learning_rate: {type: number, exclusiveMinimum: 0, maximum: 10, default: 1.0e-3}
      encoder_learning_rate: {type: number, exclusiveMinimum: 0, maximum: 10, default: 1.0e-4}
      weight_decay: {type: number, minimum: 0, maximum: 1, default: 1.0e-4}
      class_weighting: {enum: [inverse_frequency, none], default: inverse_frequency}
      label_smoothing: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.0}
      targets: {enum: [oracle_level, held_regret], default: held_regret, description: "what the loss imitates: the oracle's level at t (oracle_level: the paper's cross-entropy), or a soft target over every level by its regret under the oracle's energy when held for one decision interval from the light in force (held_regret)"}
      regret_target_mass: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5, description: "held_regret only: the temperature is set on the training tuples so that the soft target's largest probability averages this mass"}
      validation_fraction: {type: number, minimum: 0, maximum: 0.9, default: 0.0}
      decision_interval: {type: integer, minimum: 1, default: 10, description: "frames per decision; set by the workflow from online.frame_rate_hz / control_hz"}
      actuation_delay: {type: integer, minimum: 1, default: 1}
      initial_level: {type: number, minimum: 0, maximum: 1, default: 0.5}
      online:
        type: object
        default: {}
        additionalProperties: false
        properties:
          frame_rate_hz: {type: number, exclusiveMinimum: 0, default: 10}
          control_hz: {type: number, exclusiveMinimum: 0, default: 1}
          runs:
            type: object
            default: {}
            description: online runs in the virtual robot by name (the name becomes a path component)
            propertyNames: {$ref: "#/$defs/name"}
            additionalProperties:
              type: object
              additionalProperties: false
              required: [scenario]
              properties:
                scenario: {$ref: "#/$defs/name"}
                seed: {type: integer, minimum: 0, default: 0}
                frames: {type: integer, minimum: 2}
$defs:
  name:
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
    not: {pattern: "\\.\\."}
    maxLength: 64
    description: a name that becomes a file or directory name (no spaces, no shell characters, no '..')
  levels:
    type: array
    items: {type: number, minimum: 0, maximum: 1}
    minItems: 2
    default: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    description: candidate light levels K (strictly increasing, whole percents)
  power:
    type: object
    additionalProperties: false
    default: {}
    description: "power model P(k) = slope * k + intercept watts (the paper's LED)"
    properties:
      slope: {type: number, minimum: 0, default: 21.3636}
      intercept: {type: number, minimum: 0, default: 9.5455}
  bounds:
    type: array
    minItems: 2
    maxItems: 2
    items: {type: number, exclusiveMinimum: 0}
  crop:
    type: array
    minItems: 2
    maxItems: 2
    items: {type: integer, minimum: 8}
    description: training crop height, width
  gain:
    type: array
    minItems: 2
    maxItems: 2
    items: {type: number, exclusiveMinimum: 0}
    description: log-uniform random gain [low, high]
  clid_weights:
    type: object
    additionalProperties: false
    description: "loss = rec·L_rec + amb·L_amb + amb_log·L_amb_log + aux·(zero·L_zero + cons·L_cons)"
    properties:
      rec: {type: number, minimum: 0, default: 1.0}
      amb: {type: number, minimum: 0, default: 1.0}
      amb_log: {type: number, minimum: 0, default: 1.0}
      aux: {type: number, minimum: 0, default: 1.0}
      zero: {type: number, minimum: 0, default: 0.5}
      cons: {type: number, minimum: 0, default: 0.1}
  topics:
    type: object
    additionalProperties: false
    properties:
      image: {type: string, default: /cam0/image_raw}
      image_right: {type: string, default: /cam1/image_raw}
      camera_info: {type: string, default: /cam0/camera_info}
      camera_info_right: {type: string, default: /cam1/camera_info}
      pose: {type: string, default: /ground_truth/pose}
      level: {type: string, default: /light/level}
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
  intrinsics:
    type: object
    additionalProperties: false
    required: [fx, fy, cx, cy]
    description: pinhole intrinsics of a camera, used when the bag has no CameraInfo
    properties:
      fx: {type: number, exclusiveMinimum: 0}
      fy: {type: number, exclusiveMinimum: 0}
      cx: {type: number, exclusiveMinimum: 0}
      cy: {type: number, exclusiveMinimum: 0}
      distortion_model: {enum: [plumb_bob, rational_polynomial, equidistant], default: plumb_bob}
      distortion: {type: array, items: {type: number}, maxItems: 14, default: []}
      baseline_m: {type: number, exclusiveMinimum: 0, description: "stereo without a right CameraInfo: the baseline"}
