# lightning-pipe at the paper's scale: 10 offline sequences (5 train, 5 eval), 3 online runs,
# 5 SLAM repeats of the headline conditions, 2 of the level sweep, 40 tuning trials with the
# mean of 3 SLAM runs each and a second tuning seed. Run it with
#   .venv/bin/snakemake --cores 2 results/tables --configfile config/paper.yaml
# (the target first: --configfile takes every word after it as a config file)
# It stands alone (config.yaml is not merged in). Expect well over an hour on 2 cores: see
# the README's time budget. Evaluation sequences and online runs come from buildings no
# training sequence, CLID scene or policy tuple comes from.

seed: 0

# Candidate light levels K (the paper: 0 %, 10 %, ..., 100 %).
levels: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]

# Power model P(k) = slope * k + intercept watts (the paper's LED).
power:
  slope: 21.3636
  intercept: 9.5455

# Offline sequences. role: train (oracle tuning and policy training) or eval (held out).
sequences:
  darklab:          {source: sim, scenario: darklab, role: train, frames: 265, seed: 11}
  corridor_window:  {source: sim, scenario: corridor_window, role: train, frames: 225, seed: 12}
  metal_door_entry: {source: sim, scenario: metal_door_entry, role: train, frames: 200, seed: 13}
  darklab_b:        {source: sim, scenario: darklab, role: train, frames: 265, seed: 16}
  corridor_b:       {source: sim, scenario: corridor_window, role: train, frames: 225, seed: 17}
  office_loop:      {source: sim, scenario: office_loop, role: eval, frames: 295, seed: 14}
  tunnel_in:        {source: sim, scenario: tunnel_in, role: eval, frames: 218, seed: 15}
  kitchen_eval:     {source: sim, scenario: kitchen_loop, role: eval, seed: 18}
  dark_hall_eval:   {source: sim, scenario: dark_hall, role: eval, seed: 19}
  office_loop_b:    {source: sim, scenario: office_loop, role: eval, frames: 295, seed: 20}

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
  sweep_repeats: 2           # runs of each other constant level (the level sweep)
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
  trials: 40
  stability_seeds: [1]
  workers: 2
  seed: 0
  startup_trials: 10
  wrmse_cap: 5.0
  cost_scale: linear         # config.yaml says why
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

# ILC policy (behaviour cloning of the oracle) and its online runs in the virtual robot.
policy:
  enabled: true
  strides: [8, 9, 10, 11, 12]
  epochs: 60
  online:
    frame_rate_hz: 10
    control_hz: 1
    runs:                      # scenarios kept out of the offline sequences
      kitchen_loop: {scenario: kitchen_loop, seed: 21}
      dark_hall: {scenario: dark_hall, seed: 22}
      tunnel_online: {scenario: tunnel_in, seed: 23}
