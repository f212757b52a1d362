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
  levels:
    $ref: "#/$defs/levels"
    description: the candidate light levels K every schedule, baseline and the policy choose from
  power:
    $ref: "#/$defs/power"
    description: >-
      the light's power model, for the oracle's energy term, the evaluation tables and the policy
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
        source:
          enum: [sim, recorded]
          description: >-
            sim: rendered by the virtual robot from `scenario`; recorded: read from the MCAP bag at
            `path`
        scenario:
          $ref: "#/$defs/name"
          description: >-
            simulator scenario (a building and its path) a sim sequence renders; required for
            source: sim
        role:
          enum: [train, eval]
          description: >-
            train: oracle-weight tuning, the energy calibration, the SLAM vocabulary and the
            policy's tuples; eval: held out, only evaluated
        frames:
          type: integer
          minimum: 2
          description: >-
            sim only: frames recorded from the start of the scenario's path (absent: the whole
            path; a shorter path ends sooner)
        seed:
          type: integer
          minimum: 0
          description: >-
            sim only: scenario variant (scene and path) passed to the simulator; absent: the master
            seed
        path: {type: string, minLength: 1, description: MCAP bag of a recorded sequence}
        reference_paths:
          type: object
          propertyNames: {pattern: "^ref[0-9]{3}$"}
          additionalProperties: {type: string, minLength: 1}
          description: "recorded reference bags by name, e.g. {ref000: data/.../dark.mcap}"
        capture_level:
          type: number
          exclusiveMinimum: 0
          maximum: 1
          description: this sequence's recording.capture_level (light level 0-1 of its capture)
        references:
          type: array
          items: {type: number, minimum: 0, maximum: 1}
          description: >-
            this sequence's recording.references (levels 0-1 of its fixed-level reference
            recordings)
        stereo:
          type: boolean
          description: this sequence's recording.stereo (record and ingest the right camera too)
        association_tolerance_ms:
          type: number
          exclusiveMinimum: 0
          description: this sequence's recording.association_tolerance_ms (milliseconds)
        topics:
          $ref: "#/$defs/topics"
          description: this sequence's ROS 2 topic names; names left out keep recording.topics'
        sensor:
          $ref: "#/$defs/sensor"
          description: this sequence's RAW sensor values (see recording.sensor)
        intrinsics:
          $ref: "#/$defs/intrinsics"
          description: >-
            the camera's pinhole intrinsics, for a recorded bag without CameraInfo (README, 'Bring
            your own recording')
  recording:
    type: object
    additionalProperties: false
    default: {}
    description: recording defaults of every sequence (a sequence entry may override any)
    properties:
      capture_level:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.5
        description: >-
          light level (fraction 0-1 of full light, > 0) of each sequence's capture: the simulator
          records it at this level, ingest gives it to every frame of a bag without a level topic;
          CLID decomposes this capture
      references:
        type: array
        items: {type: number, minimum: 0, maximum: 1}
        default: [0.0, 1.0]
        description: >-
          levels (0-1, whole percents) of the fixed-level reference recordings of the same path,
          ref000 for 0 and ref100 for 1 (simulated for sim sequences; for recorded ones from
          reference_paths, else data/references/<seq>/refNNN.mcap); [] for none. The relighting
          sequence check needs 0 and 1
      stereo:
        type: boolean
        default: false
        description: >-
          record (simulator) and ingest the right camera of the stereo pair too; slam.mode: stereo
          needs it. A bag without the right image topic is ingested left camera only (logged)
      association_tolerance_ms:
        type: number
        exclusiveMinimum: 0
        default: 5.0
        description: >-
          largest time difference (milliseconds) between a frame and the ground-truth pose it
          takes; frames without a pose that close are dropped, with a warning
      topics:
        $ref: "#/$defs/topics"
        default: {}
        description: >-
          ROS 2 topic names of the MCAP bags: what the simulator writes and ingest reads
      sensor:
        $ref: "#/$defs/sensor"
        default: {}
        description: >-
          RAW sensor values (SensorModel fields): the simulator's sensor (over its 12-bit
          defaults), and at ingest they override what the bag records
  sim:
    type: object
    additionalProperties: false
    default: {}
    description: the virtual robot's camera (simulated sequences)
    properties:
      width:
        type: integer
        minimum: 32
        multipleOf: 2
        default: 320
        description: "rendered image width (pixels, even: 2x2 Bayer mosaic); also the online runs'"
      height:
        type: integer
        minimum: 32
        multipleOf: 2
        default: 240
        description: >-
          rendered image height (pixels, even: 2x2 Bayer mosaic); also the online runs'
      focal_px:
        type: number
        exclusiveMinimum: 0
        default: 240.0
        description: >-
          focal length of both simulated cameras (pixels, fx = fy). The workflow passes this value
          at any width (240 = 0.75 x the default 320 px), so set it with width to keep the field of
          view; a command run by hand without it uses 0.75 x width
      baseline_m:
        type: number
        exclusiveMinimum: 0
        default: 0.12
        description: stereo baseline of the simulated camera pair (metres)
      noise:
        type: boolean
        default: true
        description: >-
          record frames with sensor noise (shot and read noise); false: noise-free, still quantised
          and clipped
  static:
    type: object
    additionalProperties: false
    default: {}
    description: static scenes (CLID fine-tuning and the fidelity table)
    properties:
      source: {type: string, minLength: 1, default: sim, description: "sim, or a directory in the data/static layout"}
      scenes:
        type: integer
        minimum: 4
        default: 200
        description: >-
          static scenes the simulator renders (source: sim); clid.finetune.heldout_fraction of them
          are held out for Table I
      levels:
        type: array
        items: {type: number, minimum: 0, maximum: 1}
        minItems: 2
        default: [0.0, 0.25, 0.5, 0.75, 1.0]
        description: >-
          light levels (0-1, whole percents) each simulated still is captured at, one DNG per level
          (source: sim). Fine-tuning takes the level-0 capture as the ambient A, and Table I scores
          the clid.eval.transitions between these levels
      width:
        type: integer
        minimum: 22
        multipleOf: 2
        default: 160
        description: >-
          width of the simulated stills (pixels, even, at least 22: LibRaw refuses smaller RAW
          images; source: sim)
      height:
        type: integer
        minimum: 22
        multipleOf: 2
        default: 120
        description: >-
          height of the simulated stills (pixels, even, at least 22: LibRaw refuses smaller RAW
          images; source: sim)
      buildings:
        type: array
        items: {type: string}
        default: []
        description: "scenario buildings stills may come from (never an eval sequence's or an online run's); the rest are procedural rooms"
      building_fraction:
        type: number
        minimum: 0
        maximum: 1
        default: 0.0
        description: >-
          fraction (0-1) of stills taken from viewpoints in `buildings`; > 0 needs a building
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
      scenes:
        type: integer
        minimum: 1
        default: 400
        description: >-
          MIT-layout pairs the simulator renders (source: sim), and the most ingest reads (in name
          order)
      mip:
        type: integer
        minimum: 0
        maximum: 5
        default: 5
        description: >-
          mip level of the EXR files read (dir_0_mip{m}.exr, dir_2_mip{m}.exr); the simulator
          renders its pairs at the dataset's size for that mip, (4000 / 2^mip) x (6000 / 2^mip)
          pixels
      width:
        type: integer
        minimum: 16
        default: 160
        description: >-
          width (pixels) ingest centre-crops and area-resizes each pair to: the pre-training image
          size
      height:
        type: integer
        minimum: 16
        default: 120
        description: >-
          height (pixels) ingest centre-crops and area-resizes each pair to: the pre-training image
          size
      buildings:
        type: array
        items: {type: string}
        default: []
        description: "scenario buildings stills may come from (never an eval sequence's or an online run's); the rest are procedural rooms"
      building_fraction:
        type: number
        minimum: 0
        maximum: 1
        default: 0.0
        description: >-
          fraction (0-1) of stills taken from viewpoints in `buildings`; > 0 needs a building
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
      batch_frames:
        type: integer
        minimum: 1
        default: 4
        description: frames of the decomposition a score job reads per batch
      scorer:
        default: {name: stability}
        description: >-
          the image-utility scorer behind D = 1 - utility, chosen by `name`: stability
          (weight-free, the default), maps (a learned map function) or r2d2
        oneOf:
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name:
                const: stability
                description: >-
                  weight-free feature stability: mean(R) * mean(Q)^2 on a grid of cells, R (Q) the
                  share of a cell's FAST corners that are repeatable (reliable) in a re-recording
                  of the same frame
              cell:
                type: integer
                minimum: 4
                default: 16
                description: side of the grid's square cells (pixels)
              border:
                type: integer
                minimum: 16
                default: 16
                description: >-
                  margin left out of the grid on every side (pixels); also ORB's edge threshold
              fast_threshold:
                type: integer
                minimum: 1
                maximum: 254
                default: 12
                description: FAST corner threshold (8-bit intensity difference)
              per_cell:
                type: integer
                minimum: 1
                default: 2
                description: strongest FAST corners kept per cell
              radius:
                type: number
                exclusiveMinimum: 0
                default: 1.5
                description: >-
                  a corner is repeatable when the re-recording has a FAST corner within this
                  distance (pixels); its ORB match must land as close to be reliable
              ratio:
                type: number
                exclusiveMinimum: 0
                maximum: 1
                default: 0.8
                description: >-
                  reliability's ratio test: nearest Hamming distance < ratio x the second nearest
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name:
                const: maps
                description: >-
                  a learned scorer: a function rgb8 image -> (R, Q) maps in [0, 1], then mean(R) *
                  mean(Q)^2
              entry_point:
                type: [string, "null"]
                default: null
                description: >-
                  required: 'package.module:factory'; factory(**options) returns the maps function
              options: {type: object, default: {}, description: passed to the entry point as is}
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name:
                const: r2d2
                description: >-
                  NightHawk's R2D2 scorer (repeatability and reliability maps); needs a user's
                  naver/r2d2 checkout and weights, not shipped
              repo:
                type: [string, "null"]
                default: null
                description: >-
                  directory of a naver/r2d2 checkout (holding extract.py), put on sys.path
              weights:
                type: [string, "null"]
                default: null
                description: "required: path of the R2D2 checkpoint"
              device:
                type: string
                default: cpu
                description: torch device R2D2 runs on (cpu, cuda, ...)
      matcher:
        default: {name: orb}
        description: >-
          the matching scorer behind M, chosen by `name`: orb (CPU, weight-free, the default) or
          mast3r (the paper's)
        oneOf:
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name:
                const: orb
                description: >-
                  ORB features, mutual nearest neighbours, distance cap and ratio test, RANSAC
                  epipolar check; M = unique verified matches / max_matches, at most 1
              nfeatures:
                type: integer
                minimum: 8
                default: 500
                description: >-
                  ORB features per image (OpenCV nfeatures); also the default max_matches
              nlevels:
                type: integer
                minimum: 1
                maximum: 16
                default: 8
                description: ORB pyramid levels
              scale_factor:
                type: number
                exclusiveMinimum: 1
                default: 1.2
                description: ORB pyramid scale ratio between levels
              fast_threshold:
                type: integer
                minimum: 1
                maximum: 254
                default: 12
                description: ORB's FAST corner threshold (8-bit intensity difference)
              patch_size:
                type: integer
                minimum: 7
                maximum: 63
                default: 31
                description: ORB descriptor patch size (pixels), also its edge threshold
              max_distance:
                type: number
                minimum: 0
                maximum: 256
                default: 64
                description: >-
                  largest Hamming distance (bits of the 256-bit descriptor) of a kept match
              ratio:
                type: number
                exclusiveMinimum: 0
                maximum: 1
                default: 0.9
                description: "ratio test: a match's distance < ratio x the second nearest (1: off)"
              geometry:
                enum: [fundamental, essential]
                default: fundamental
                description: >-
                  RANSAC model of the epipolar check: fundamental, or essential (needs the camera
                  intrinsics in the input metadata)
              ransac_threshold:
                type: number
                exclusiveMinimum: 0
                default: 1.0
                description: >-
                  RANSAC inlier threshold (pixels, distance to the epipolar line; OpenCV's
                  threshold)
              confidence:
                type: number
                exclusiveMinimum: 0
                maximum: 1
                default: 0.99
                description: RANSAC confidence (0-1)
              max_matches: {type: integer, minimum: 1, description: "default: nfeatures"}
          - type: object
            additionalProperties: false
            required: [name]
            properties:
              name:
                const: mast3r
                description: >-
                  the paper's matcher: MASt3R dense descriptors, unique reciprocal matches over the
                  subsample grid; needs naver/mast3r, its weights and, in practice, a GPU
              model:
                type: string
                default: naver/MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric
                description: MASt3R checkpoint, passed to AsymmetricMASt3R.from_pretrained
              size:
                type: integer
                minimum: 64
                default: 512
                description: >-
                  longest image side (pixels) MASt3R sees; both sides are then rounded down to
                  multiples of 16
              subsample:
                type: integer
                minimum: 1
                default: 8
                description: >-
                  step s (pixels) of the reciprocal-match grid; M = unique matches over 2 x (H/s) x
                  (W/s)
              device: {type: string, default: cuda, description: torch device MASt3R runs on}
  oracle:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      the oracle (the exact DP over the candidate levels on the calibrated energy) and the baseline
      schedules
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
              lambda_D:
                type: number
                minimum: 0
                description: weight of the image-utility penalty D (calibrated to [0, 1])
              lambda_P:
                type: number
                minimum: 0
                description: weight of the power term P(k) / P(1)
              lambda_M:
                type: number
                minimum: 0
                description: >-
                  weight of the matching penalty 1 - M between consecutive frames (M calibrated)
              lambda_S:
                type: number
                minimum: 0
                description: >-
                  weight of the smoothness term |k - l|, the level change between consecutive
                  frames
      feedback:
        type: object
        default: {}
        additionalProperties: false
        description: the brightness-feedback baseline (a PI controller on mean brightness)
        properties:
          target:
            type: number
            exclusiveMinimum: 0
            maximum: 1
            default: 0.45
            description: >-
              mean brightness the controller aims for: the captured 8-bit image's mean / 255 (0-1)
          kp:
            type: number
            minimum: 0
            default: 0.5
            description: >-
              proportional gain: level change per unit change of the brightness error, per update
          ki:
            type: number
            minimum: 0
            default: 1.0
            description: "integral gain: level change per unit brightness error, per update"
          period_frames:
            type: integer
            minimum: 1
            default: 10
            description: >-
              frames between controller updates; the level decided applies from the next frame
          initial_level:
            type: number
            minimum: 0
            maximum: 1
            default: 0.5
            description: >-
              level (0-1) in force before the first update, clamped to the levels and snapped to
              the nearest one
          deadband:
            type: number
            minimum: 0
            maximum: 1
            default: 0.02
            description: brightness errors smaller than this (0-1) count as 0
      figure:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          each sequence's oracle schedule figure (Fig. 1a: the level over time with relit frames as
          insets)
        properties:
          insets:
            type: integer
            minimum: 1
            maximum: 12
            default: 5
            description: >-
              representative frames shown above the level curve, relit at the level chosen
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
            description: >-
              [lo, hi] percentiles (0-100) of the pooled training values that map to the ends of
              [0, 1]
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
              enabled:
                type: boolean
                default: true
                description: >-
                  run the check (more SLAM runs: relit and recorded at each training sequence's
                  other reference levels); false trusts every level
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
    description: >-
      SLAM runs on the relit schedules, the real recordings, the online runs and the tuning trials
    properties:
      backend:
        enum: [orbslam3, external]
        default: orbslam3
        description: >-
          orbslam3: ORB-SLAM3 (pyorbslam3) in a child process; external: another engine, see
          slam.external
      mode: {enum: [mono, stereo], default: mono, description: stereo needs recording.stereo}
      repeats: {type: integer, minimum: 1, maximum: 100, default: 3, description: runs of each headline condition}
      sweep_repeats: {type: integer, minimum: 1, default: 1, description: runs of each other constant level}
      threads:
        type: integer
        minimum: 1
        maximum: 256
        default: 3
        description: >-
          cores a SLAM job claims from the scheduler (runs, tuning workers, the tuning recheck).
          One stereo ORB-SLAM3 run keeps about 2.3 cores busy (tracking, local mapping, loop
          closing, the two extractors) and is paced in real time: a run beside a heavy job
          lost tracking it kept alone, while two runs at a time agreed with runs alone on 24
          of 25 conditions (docs/performance.md, "SLAM runs alone"). The default, 3, is the
          busy cores rounded up, so no core count oversubscribes them; Snakemake caps a claim
          at --cores, so at --cores 2 or 3 a SLAM job runs with nothing beside it. A
          scheduling claim only: no output depends on it, and changing it reruns nothing.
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
      stall_s:
        type: [number, "null"]
        minimum: 1
        maximum: 86400
        default: 120
        description: >-
          an ORB-SLAM3 process that writes no frame for this long is killed as hung (a frame
          takes under 0.1 s, loading the vocabulary seconds), and the run it was on is run
          once more in a fresh process: a hang is the engine's failure, not lost tracking
          (null: only timeout_s)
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
          n_features:
            type: integer
            minimum: 50
            maximum: 20000
            default: 1000
            description: ORB features per image (ORB-SLAM3 ORBextractor.nFeatures)
          scale_factor:
            type: number
            minimum: 1.01
            maximum: 4.0
            default: 1.2
            description: ORB pyramid scale between levels (ORBextractor.scaleFactor)
          n_levels:
            type: integer
            minimum: 1
            maximum: 16
            default: 8
            description: ORB pyramid levels (ORBextractor.nLevels)
          ini_th_fast:
            type: integer
            minimum: 1
            maximum: 255
            default: 8
            description: >-
              FAST threshold first tried in each grid cell (ORBextractor.iniThFAST, 8-bit
              intensity)
          min_th_fast:
            type: integer
            minimum: 1
            maximum: 255
            default: 4
            description: >-
              lower FAST threshold used where the first finds no corner (ORBextractor.minThFAST)
      stereo_th_depth:
        type: number
        minimum: 1
        maximum: 1000
        default: 40.0
        description: >-
          ORB-SLAM3's Stereo.ThDepth (stereo only): its close/far point threshold, in stereo
          baselines
      fps: {type: [integer, "null"], minimum: 1, maximum: 1000, default: null, description: "null: from the median frame interval"}
      external:
        type: object
        default: {}
        additionalProperties: false
        description: a MASt3R-SLAM-style external tracker (image folder + calib -> TUM)
        properties:
          command:
            type: [string, "null"]
            default: null
            description: >-
              required for backend external: the engine's command line (shell words; placeholders
              {images}, {calib}, {name}, {out}, {work})
          cwd:
            type: [string, "null"]
            default: null
            description: >-
              working directory of the command (null: the run's temporary work directory)
          trajectory:
            type: [string, "null"]
            default: null
            description: >-
              required for backend external: the TUM file the engine writes (placeholders as in
              command; relative to cwd)
          timestamps:
            enum: [index_fps, seconds]
            default: index_fps
            description: >-
              the engine's clock: index_fps (time = frame index / fps) or seconds (the frames' own
              timestamps)
          fps:
            type: number
            minimum: 0.001
            maximum: 10000
            default: 30.0
            description: frames per second of index_fps timestamps
          env:
            type: object
            additionalProperties: {type: string}
            default: {}
            description: environment variables set for the engine, over the job's own
      vocabulary:
        type: object
        default: {}
        additionalProperties: false
        description: DBoW2 vocabulary trained from the training sequences' frames
        properties:
          branching:
            type: integer
            minimum: 2
            maximum: 20
            default: 10
            description: children per tree node (DBoW2 k)
          depth: {type: integer, minimum: 1, maximum: 10, default: 4, description: "levels of the tree (at most branching^depth words); 4 loads in 0.07 s against 0.5-0.7 s at 5, at the same WRMSE"}
          iterations:
            type: integer
            minimum: 1
            maximum: 1000
            default: 10
            description: k-majority clustering iterations per tree level
          seed:
            type: integer
            minimum: 0
            maximum: 2147483647
            default: 0
            description: >-
              seed of the clustering's k-means++ seeding (not derived from the master seed)
          features_per_frame:
            type: integer
            minimum: 50
            maximum: 20000
            default: 1000
            description: ORB features extracted per training frame
          frame_stride:
            type: integer
            minimum: 1
            maximum: 100000
            default: 2
            description: every n-th capture frame of each training sequence is used
          max_frames:
            type: [integer, "null"]
            minimum: 1
            maximum: 10000000
            default: null
            description: >-
              at most this many of those frames per sequence, evenly spaced (null: no cap)
      vocabulary_path: {type: string, minLength: 1, description: official ORBvoc.txt instead of training one}
  evaluation:
    type: object
    default: {}
    additionalProperties: false
    description: >-
      trajectory metrics of every SLAM run (C, ATE, WRMSE, tracked fraction, per-map scores)
    properties:
      min_run: {type: integer, minimum: 1, maximum: 10000, default: 10, description: OK frames in a row that count as sustained tracking}
      max_time_diff_s:
        type: number
        exclusiveMinimum: 0
        maximum: 10
        default: 0.01
        description: >-
          largest timestamp difference (seconds) at which an estimated pose is paired with a
          ground-truth pose
  tuning:
    type: object
    default: {}
    additionalProperties: false
    description: Optuna (TPE) tuning of the oracle weights on the training sequences
    properties:
      trials: {type: integer, minimum: 1, default: 12, description: trials in all (shared by the workers)}
      workers:
        type: integer
        minimum: 1
        default: 2
        description: >-
          tune-worker jobs per study: they share its trials (an even split) and run as parallel
          jobs, each claiming slam.threads cores
      seed:
        type: integer
        minimum: 0
        default: 0
        description: >-
          the primary study's seed: its TPE samplers (worker w: seed * 1000 + w) and
          results/tuning/seed{seed}/; not derived from the master seed
      startup_trials: {type: integer, minimum: 0, default: 4, description: random trials before TPE}
      wrmse_cap:
        type: number
        minimum: 0
        default: 5.0
        description: >-
          WRMSE (metres) a run's cost is capped at, and the WRMSE a failed run counts with (its
          cost: the cap in metres with cost_scale linear, ln(cap) with log)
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
          trials:
            type: integer
            minimum: 0
            default: 0
            description: "how many of the study's best trials are rechecked (0: none)"
          repeats:
            type: integer
            minimum: 1
            default: 3
            description: SLAM runs per training sequence a rechecked trial adds to its slam_repeats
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
          lambda_D:
            $ref: "#/$defs/bounds"
            default: [0.01, 10.0]
            description: log-uniform search range [low, high] of lambda_D
          lambda_P:
            $ref: "#/$defs/bounds"
            default: [0.01, 10.0]
            description: log-uniform search range [low, high] of lambda_P
          lambda_S:
            $ref: "#/$defs/bounds"
            default: [0.01, 5.0]
            description: log-uniform search range [low, high] of lambda_S
  clid:
    type: object
    default: {}
    additionalProperties: false
    description: CLID relighting network (U-Net; A and S_F heads, learnable light colour C_F)
    properties:
      seed: {type: integer, minimum: 0, default: 0, description: "set by the workflow from the master seed"}
      device:
        type: string
        pattern: "^(cpu|cuda(:[0-9]+)?)$"
        default: cpu
        description: >-
          torch device of CLID's training, relighting and evaluation: cpu, cuda or cuda:N. cuda
          makes a cluster job ask for a GPU; without CUDA a run falls back to the CPU, with a
          warning
      model:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          the network's architecture (docs/clid.md); a checkpoint only loads into the same model
          block
        properties:
          depth: {type: integer, minimum: 1, maximum: 6, default: 3, description: 2x downsamplings}
          base_channels:
            type: integer
            minimum: 1
            default: 16
            description: >-
              channels of the first U-Net level; each deeper level doubles them, up to max_channels
          max_channels:
            type: integer
            minimum: 1
            default: 256
            description: most channels of any U-Net level
          head:
            enum: [ambient_ratio, ratio, direct]
            default: ambient_ratio
            description: >-
              ambient_ratio: predicts rho = A / (S_F * C_F) and splits the capture exactly; ratio:
              predicts the ambient share; direct: the paper's softplus A and S_F maps
          scale: {enum: [1, 2, 4], default: 2, description: the U-Net runs at 1/scale resolution}
          global_context:
            type: boolean
            default: true
            description: >-
              fuse the image-wide mean of the bottleneck features back in (how bright the ambient
              light is overall)
          light_channels:
            enum: [1, 3]
            default: 3
            description: >-
              3: an RGB light map S_F (C_F unused); 1: the paper's one-channel S_F coloured by C_F
          norm:
            enum: [none, batch]
            default: batch
            description: batch normalisation after every convolution of the U-Net's blocks, or none
          saturation_ramp:
            type: integer
            minimum: 0
            maximum: 16
            default: 4
            description: >-
              pixels over which the extra light allowed at clipped pixels ramps in from the clipped
              border (0: no ramp)
      loss:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          the image distance of every loss term: linear * L1 on linear values + gamma * L1 on
          gamma-encoded values
        properties:
          linear:
            type: number
            minimum: 0
            default: 1.0
            description: weight of the L1 distance on linear values
          gamma:
            type: number
            minimum: 0
            default: 1.0
            description: >-
              weight of the L1 distance on gamma-2.2-encoded values (where shadows count as much as
              highlights)
      pretrain:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          pre-training on the MIT-layout pairs (Adam; linear warm-up, then cosine decay to 5 % of
          lr)
        properties:
          steps:
            type: integer
            minimum: 0
            default: 800
            description: "optimiser steps (0: none)"
          batch_size: {type: integer, minimum: 1, default: 8, description: samples per step}
          lr: {type: number, exclusiveMinimum: 0, default: 2.0e-3, description: peak learning rate}
          crop:
            $ref: "#/$defs/crop"
            default: [120, 160]
            description: >-
              random training crop [height, width] (pixels); a crop larger than the images takes
              them whole
          targets:
            type: integer
            minimum: 2
            default: 4
            description: >-
              target levels each sample is relit to: 0, 1 and targets - 2 drawn uniformly in [0, 1]
          sensor_noise:
            type: boolean
            default: true
            description: >-
              record the mixed input images with the sensor model's shot and read noise (targets
              stay noise-free)
          ambient_gain:
            $ref: "#/$defs/gain"
            default: [0.25, 2.0]
            description: log-uniform gain [low, high] on a pair's ambient part, drawn per sample
          light_gain:
            $ref: "#/$defs/gain"
            default: [0.5, 2.0]
            description: >-
              log-uniform gain [low, high] on a pair's onboard-light part, drawn per sample
          weights:
            $ref: "#/$defs/clid_weights"
            default: {zero: 0.0}
            description: "loss weights of pre-training (zero: 0, as the paper)"
      finetune:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          fine-tuning on the static stills, from the pre-trained checkpoint (same optimiser and
          schedule)
        properties:
          steps:
            type: integer
            minimum: 0
            default: 1200
            description: "optimiser steps (0: none)"
          batch_size: {type: integer, minimum: 1, default: 8, description: samples per step}
          lr: {type: number, exclusiveMinimum: 0, default: 2.0e-3, description: peak learning rate}
          crop:
            $ref: "#/$defs/crop"
            default: [120, 160]
            description: >-
              random training crop [height, width] (pixels); a crop larger than the images takes
              them whole
          heldout_fraction:
            type: number
            exclusiveMinimum: 0
            exclusiveMaximum: 1
            default: 0.25
            description: >-
              fraction (0-1) of the static scenes held out of fine-tuning: Table I and the learning
              curve score on them
          split_seed:
            type: integer
            minimum: 0
            default: 0
            description: seed of the held-out split; a clid_variants entry may not change it
          curve_every: {type: integer, minimum: 0, default: 200, description: "every N steps (and the last) log held-out PSNR/SSIM, the learning curve (0: off)"}
          curve_scenes: {type: integer, minimum: 1, default: 12, description: held-out scenes of the learning curve}
          calibrate: {type: boolean, default: false, description: fit the image-level rho calibration on the training scenes}
          ambient_gain:
            $ref: "#/$defs/gain"
            default: [0.5, 2.0]
            description: >-
              log-uniform gain [low, high] on a still's ambient part (its 0 % capture), drawn per
              sample
          light_gain:
            $ref: "#/$defs/gain"
            default: [0.7, 1.4]
            description: >-
              log-uniform gain [low, high] on a still's onboard-light part (capture minus its 0 %
              capture)
          weights:
            $ref: "#/$defs/clid_weights"
            default: {}
            description: loss weights of fine-tuning
      denoise:
        type: object
        default: {}
        additionalProperties: false
        description: Lee-filter the capture before it is split (sensor-noise-aware), for relight and relight-eval
        properties:
          enabled:
            type: boolean
            default: true
            description: >-
              apply the filter (docs/clid.md: +0.07 dB, +0.008 SSIM for the trained model on
              training scenes); the decomposition then counts as noise-free, which the
              stability scorer needs (without it, its two recordings of a level share the
              capture's noise, and the scores refuse to run)
          window:
            type: integer
            minimum: 3
            default: 5
            description: side of the filter's square window (pixels, odd)
      relight:
        type: object
        default: {}
        additionalProperties: false
        description: decomposing each sequence's captured frames into A and S_F (the relight stage)
        properties:
          batch_size:
            type: integer
            minimum: 1
            default: 8
            description: frames per inference batch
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
              enabled:
                type: boolean
                default: true
                description: re-split the right frames this way; false decomposes them on their own
              max_disparity: {type: integer, minimum: 16, maximum: 512, multipleOf: 16, default: 64, description: "pixels (f * baseline / nearest depth; the matcher leaves this many columns at the right edge of the right view unmatched)"}
              block: {type: integer, minimum: 1, maximum: 15, default: 5, description: odd block size of the matcher}
      eval:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          relighting fidelity: Table I on the held-out stills, the sequence check and Fig. 2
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
            description: >-
              [input level, target level] pairs (0-1, input > 0) of Table I, scored where both
              levels were captured; also the fine-tuning learning curve's
          orb_features:
            type: integer
            minimum: 1
            default: 2000
            description: ORB features per frame when counting keypoints in the sequence check
          batch_size:
            type: integer
            minimum: 1
            default: 8
            description: frames per batch in the sequence check
          figure_steps:
            type: integer
            minimum: 2
            default: 11
            description: relit levels from 0 to 1 (evenly spaced, both ends included) in Fig. 2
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
      enabled:
        type: boolean
        default: true
        description: >-
          train the policy and run it: the ilc and captured_ilc conditions and the online runs;
          false leaves all of them out
      strides:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: integer, minimum: 1}
        default: [8, 9, 10, 11, 12]
        description: >-
          offsets (frames) of the training tuples: frame t shown under the oracle's level that many
          frames earlier, labelled with its level at t
      observations: {enum: [schedule, every_level], default: every_level, description: "tuples show each frame under the oracle's level Δ frames earlier (schedule: the paper), or under every candidate level, labelled with the oracle's level (every_level: the states a straying policy visits)"}
      input_width:
        type: integer
        minimum: 8
        maximum: 1024
        default: 80
        description: width (pixels) the policy's input image is area-resized to
      input_height:
        type: integer
        minimum: 8
        maximum: 1024
        default: 60
        description: height (pixels) the policy's input image is area-resized to
      sensor_noise:
        type: boolean
        default: true
        description: >-
          record the relit frames of the tuples and offline rollouts with sensor noise (false:
          noise-free)
      hidden:
        type: array
        uniqueItems: true
        items: {type: integer, minimum: 1}
        default: [128]
        description: "widths of the MLP head's hidden layers ([]: a linear head)"
      dropout:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        default: 0.1
        description: dropout probability after each hidden layer
      finetune_encoder:
        type: boolean
        default: false
        description: >-
          train the CLID encoder too, at encoder_learning_rate; false trains the head on frozen
          pooled features
      epochs:
        type: integer
        minimum: 1
        default: 60
        description: passes over the training tuples
      batch_size: {type: integer, minimum: 1, default: 64, description: tuples per optimiser step}
      learning_rate:
        type: number
        exclusiveMinimum: 0
        maximum: 10
        default: 1.0e-3
        description: AdamW learning rate of the head
      encoder_learning_rate:
        type: number
        exclusiveMinimum: 0
        maximum: 10
        default: 1.0e-4
        description: AdamW learning rate of the encoder (finetune_encoder only)
      weight_decay:
        type: number
        minimum: 0
        maximum: 1
        default: 1.0e-4
        description: AdamW weight decay
      class_weighting:
        enum: [inverse_frequency, none]
        default: none
        description: >-
          inverse_frequency: weight the loss by the clipped inverse frequency of the oracle's
          levels; none (the default: no measurement justified the weights, docs/oracle.md)
      label_smoothing:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        default: 0.0
        description: "cross-entropy label smoothing (0-1); must be 0 with targets: held_regret"
      targets: {enum: [oracle_level, held_regret], default: held_regret, description: "what the loss imitates: the oracle's level at t (oracle_level: the paper's cross-entropy), or a soft target over every level by its regret under the oracle's energy when held for one decision interval from the light in force (held_regret)"}
      regret_target_mass: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5, description: "held_regret only: the temperature is set on the training tuples so that the soft target's largest probability averages this mass"}
      validation_fraction:
        type: number
        minimum: 0
        maximum: 0.9
        default: 0.0
        description: >-
          the last fraction (0-1) of each training sequence's frames held out for validation, a
          time split (0: none)
      decision_interval: {type: integer, minimum: 1, default: 10, description: "frames per decision; set by the workflow from online.frame_rate_hz / control_hz"}
      actuation_delay:
        type: integer
        minimum: 1
        default: 1
        description: >-
          frames from a decision to the light taking the command (1: the next frame); at most
          decision_interval
      initial_level:
        type: number
        minimum: 0
        maximum: 1
        default: 0.5
        description: >-
          level (0-1) in force before the policy's first command, snapped to the nearest candidate
          level
      online:
        type: object
        default: {}
        additionalProperties: false
        description: >-
          closed-loop runs in the virtual robot: the policy, and fixed 0 % and 100 % baselines
        properties:
          frame_rate_hz:
            type: number
            exclusiveMinimum: 0
            default: 10
            description: >-
              frame rate (Hz) of the online runs, from which decision_interval is derived
              (frame_rate_hz / control_hz); must be the virtual robot's 10 Hz (checked at load)
          control_hz:
            type: number
            exclusiveMinimum: 0
            default: 1
            description: >-
              decisions per second (Hz): the policy decides every round(frame_rate_hz / control_hz)
              frames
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
                scenario:
                  $ref: "#/$defs/name"
                  description: the simulator scenario (building and path) of the run
                seed:
                  type: integer
                  minimum: 0
                  default: 0
                  description: >-
                    scenario variant (scene and path) passed to the simulator (not derived from the
                    master seed)
                frames:
                  type: integer
                  minimum: 2
                  description: "frames to run from the start of the path (absent: the whole path)"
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
      slope:
        type: number
        minimum: 0
        default: 21.3636
        description: "watts added per unit of level: P(1) - P(0)"
      intercept:
        type: number
        minimum: 0
        default: 9.5455
        description: >-
          watts at level 0 (the draw with the light off); shifts every schedule's energy alike,
          never the optimum
  bounds:
    type: array
    minItems: 2
    maxItems: 2
    items: {type: number, exclusiveMinimum: 0}
    description: log-uniform search range [low, high] of a tuned weight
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
      rec:
        type: number
        minimum: 0
        default: 1.0
        description: relit images at the target levels against the captures there
      amb:
        type: number
        minimum: 0
        default: 1.0
        description: predicted ambient A against the 0 % capture
      amb_log:
        type: number
        minimum: 0
        default: 1.0
        description: >-
          A against the 0 % capture in log space (4x4-pooled, blocks without clipped pixels)
      aux:
        type: number
        minimum: 0
        default: 1.0
        description: factor of the auxiliary terms zero and cons
      zero:
        type: number
        minimum: 0
        default: 0.5
        description: >-
          the 0 % capture fed at level 0 must come back as A (not with head: ambient_ratio, which
          holds it by construction)
      cons:
        type: number
        minimum: 0
        default: 0.1
        description: A and S_F * C_F of two captures of one scene at different levels must agree
  topics:
    type: object
    additionalProperties: false
    description: ROS 2 topic names of one recording; names left out keep their defaults
    properties:
      image:
        type: string
        default: /cam0/image_raw
        description: left (or only) camera's sensor_msgs/msg/Image topic
      image_right:
        type: string
        default: /cam1/image_raw
        description: right camera's Image topic (stereo)
      camera_info:
        type: string
        default: /cam0/camera_info
        description: "left camera's sensor_msgs/msg/CameraInfo topic (optional: see intrinsics)"
      camera_info_right:
        type: string
        default: /cam1/camera_info
        description: right camera's CameraInfo topic (stereo; its P[3] gives the baseline)
      pose:
        type: string
        default: /ground_truth/pose
        description: ground-truth geometry_msgs/msg/PoseStamped topic
      level:
        type: string
        default: /light/level
        description: >-
          light level topic (std_msgs/msg/Float32 or Float64, 0-1); optional: without it,
          capture_level
  sensor:
    type: object
    additionalProperties: false
    description: >-
      RAW sensor values (SensorModel fields). The simulator's defaults: 12-bit, black 64, white
      4095, 4000 e- full well, 4 e- read noise; ingest takes each value from here, else from the
      bag, and needs black_level and white_level from one of the two
    properties:
      black_level:
        type: integer
        minimum: 0
        description: digital number (DN) of black, subtracted at ingest
      white_level:
        type: integer
        minimum: 1
        description: DN at the clipping point (linear 1.0 = white_level - black_level)
      bit_depth:
        type: integer
        minimum: 8
        maximum: 16
        description: "ADC bits; at ingest, absent: the fewest (>= 8) that hold white_level"
      cfa:
        enum: [RGGB, BGGR, GBRG, GRBG]
        description: >-
          Bayer pattern of the simulated sensor; ingest refuses it (the CFA comes from the data)
      full_well_e:
        type: number
        exclusiveMinimum: 0
        description: photo-electrons at the clipping point (sets the shot noise)
      read_noise_e:
        type: number
        minimum: 0
        description: read noise (electrons, standard deviation)
  intrinsics:
    type: object
    additionalProperties: false
    required: [fx, fy, cx, cy]
    description: pinhole intrinsics of a camera, used when the bag has no CameraInfo
    properties:
      fx: {type: number, exclusiveMinimum: 0, description: focal length along x (pixels)}
      fy: {type: number, exclusiveMinimum: 0, description: focal length along y (pixels)}
      cx: {type: number, exclusiveMinimum: 0, description: principal point x (pixels)}
      cy: {type: number, exclusiveMinimum: 0, description: principal point y (pixels)}
      distortion_model:
        enum: [plumb_bob, rational_polynomial, equidistant]
        default: plumb_bob
        description: >-
          recorded in the frame table's metadata, not applied: images must be rectified
      distortion:
        type: array
        items: {type: number}
        maxItems: 14
        default: []
        description: >-
          distortion coefficients, recorded but not applied (ingest warns when any is not 0)
      baseline_m: {type: number, exclusiveMinimum: 0, description: "stereo without a right CameraInfo: the baseline"}
