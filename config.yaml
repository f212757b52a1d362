# lightning-pipe default configuration: the virtual robot's default scenario set.
# Validated against src/lightning_pipe/schemas/config.schema.yaml (which holds every default).
# Add a recorded sequence: put data/sequences/<name>.mcap in place and add an entry
# under `sequences` with `source: recorded` (see README).

seed: 0

# Candidate light levels K (the paper: 0 %, 10 %, ..., 100 %).
levels: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]

# Power model P(k) = slope * k + intercept watts (the paper's LED).
power:
  slope: 21.3636
  intercept: 9.5455

# Offline sequences. role: train (oracle tuning and policy training) or eval (held out).
sequences:
  # Training sequences (oracle-weight tuning, the energy calibration, policy tuples) come from
  # three buildings; the evaluation sequences and the online runs from buildings that no
  # training sequence, CLID scene or policy tuple comes from. `frames` covers each path up
  # to its glass-fronted display (the glare stretch), where the sequence has one; darklab and
  # office_loop stop 3 s in front of theirs mid-path (an inspection stop: 65 more frames).
  darklab:
    source: sim
    scenario: darklab
    role: train
    frames: 265
    seed: 11
  corridor_window:
    source: sim
    scenario: corridor_window
    role: train
    frames: 225
    seed: 12
  metal_door_entry:
    source: sim
    scenario: metal_door_entry
    role: train
    frames: 200
    seed: 13
  office_loop:
    source: sim
    scenario: office_loop
    role: eval
    frames: 295
    seed: 14
  tunnel_in:
    source: sim
    scenario: tunnel_in
    role: eval
    frames: 218
    seed: 15

# Recording defaults for every sequence (a sequence entry may override any of them).
recording:
  capture_level: 0.5
  references: [0.0, 1.0]
  stereo: true               # the robot's hardware-synced stereo pair (the SLAM's metric scale)
  association_tolerance_ms: 5.0
  topics:
    image: /cam0/image_raw
    image_right: /cam1/image_raw
    camera_info: /cam0/camera_info
    camera_info_right: /cam1/camera_info
    pose: /ground_truth/pose
    level: /light/level

# The virtual robot's camera (simulated sequences).
sim:
  width: 320
  height: 240
  focal_px: 240.0
  baseline_m: 0.12
  noise: true

# Static scenes (CLID fine-tuning and the fidelity table) and MIT-layout pre-training pairs.
static:
  source: sim
  scenes: 200
  # Stills: procedural rooms, plus 25 % viewpoints in the training sequences' buildings only
  # (never an eval sequence's or an online run's: the workflow refuses such a config).
  buildings: [darklab, corridor_window, metal_door_entry]
  building_fraction: 0.25
  share: [0.003, 0.985]      # ambient share of the 50 % capture (log-uniform in the odds)
  levels: [0.0, 0.25, 0.5, 0.75, 1.0]
  width: 160
  height: 120
mit:
  source: sim          # sim: generate the layout; or a path to the real dataset root
  scenes: 400
  buildings: [darklab, corridor_window, metal_door_entry]
  building_fraction: 0.25
  share: [0.003, 0.985]
  mip: 5
  width: 160
  height: 120

# Image utility D[t, k] and matching score M[t, k, l] caches.
scores:
  chunks: 2            # jobs per sequence (frames split with one shared boundary frame)
  batch_frames: 4
  scorer: {name: stability}
  matcher: {name: orb, nfeatures: 500, geometry: fundamental}

# The oracle and the baseline schedules.
oracle:
  weights: tuned       # "tuned" (Optuna, results/tuning/seed{s}/weights.yaml) or {lambda_D, lambda_P, lambda_M, lambda_S}
  feedback: {target: 0.45, kp: 0.5, ki: 1.0, period_frames: 10, initial_level: 0.5}
  figure: {insets: 5}

# SLAM: real ORB-SLAM3 (pyorbslam3) on the stereo pair. Monocular ORB-SLAM3 at 320x240 lets the
# map scale drift up to 30x within a 20 s sequence, which swamps the effect of light on WRMSE.
slam:
  backend: orbslam3          # or external (MASt3R-SLAM-style: image folder + calib -> TUM)
  mode: stereo               # mono: the paper's monocular setting (scale drifts; see docs/oracle.md)
  repeats: 5                 # runs of each headline condition (ORB-SLAM3 is not deterministic)
  sweep_repeats: 2           # runs of each other constant level (the level sweep; rendered once for both)
  threads: 3                 # cores a SLAM job claims (~2.3 busy, rounded up; capped at --cores): alone at --cores 2 (docs/performance.md)
  vocabulary:                # trained from the training sequences' frames (DBoW2 text format)
    branching: 10
    depth: 4                 # <= 10^4 words: 0.07 s to load against 0.5-0.7 s at 5, same WRMSE (docs/oracle.md)
    frame_stride: 2
    seed: 0

# Trajectory metrics.
evaluation:
  min_run: 10                # OK frames in a row that count as sustained tracking
  max_time_diff_s: 0.01

# Optuna (TPE) tuning of the oracle weights on the training sequences.
tuning:
  trials: 16
  workers: 2
  seed: 0
  startup_trials: 6
  wrmse_cap: 5.0
  # linear: a run costs its capped WRMSE in metres. `log` (ln WRMSE) was measured to make the
  # winner less stable on the training sequences (docs/oracle.md, "The log cost").
  cost_scale: linear
  power_weight: 0.1          # per unit of P/P(100 %): stereo WRMSE moves ~0.05-0.1 between 20 % and 100 %
  lost_weight: 2.0           # cost of a run that tracks no frame, beyond the WRMSE cap
  slam_repeats: 3            # SLAM runs per training sequence and trial; their mean counts
  # The calibrated terms all live in [0, 1], so the weights' ranges can be alike (λ_M = 1).
  space: {lambda_D: [0.01, 10.0], lambda_P: [0.01, 10.0], lambda_S: [0.01, 5.0]}

# CLID relighting network (U-Net; A and S_F heads, learnable light colour C_F).
clid:
  device: cpu
  model: {depth: 3, base_channels: 16, head: ambient_ratio, norm: batch}
  pretrain: {steps: 800, batch_size: 8, lr: 2.0e-3}
  finetune: {steps: 1200, batch_size: 8, lr: 2.0e-3, heldout_fraction: 0.25, split_seed: 0,
             curve_every: 200, calibrate: true}
  # Sensor-noise-aware Lee filter of the split capture (clid/denoise.py): +0.5 dB / +0.009
  # SSIM for the exact split, +0.07 dB / +0.008 SSIM for the trained model (training scenes).
  denoise: {enabled: true, window: 5}

# Other CLID configurations for Table I's comparison, trained and scored on the same stills
# (`snakemake --cores 2 clid_variants` writes results/eval/relighting_variants/relighting_models.*;
# not part of the main job: each costs a CLID training). The paper's literal model: softplus
# A and S_F heads with a one-channel light map.
clid_variants:
  paper_literal: {model: {head: direct, light_channels: 1}}

# ILC policy (behaviour cloning of the oracle) and its online runs in the virtual robot.
policy:
  enabled: true
  strides: [8, 9, 10, 11, 12]
  epochs: 60
  online:
    frame_rate_hz: 10
    control_hz: 1
    # Buildings no training sequence, still or policy tuple comes from. Each run walks its whole
    # path; kitchen_loop and dark_hall stop 3 s in front of their mid-path glass displays, as
    # darklab and office_loop do (the same inspection_stop, 1.0 m).
    runs:
      kitchen_loop: {scenario: kitchen_loop, seed: 21}
      dark_hall: {scenario: dark_hall, seed: 22}
      tunnel_online: {scenario: tunnel_in, seed: 23}
