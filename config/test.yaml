# Tiny configuration driving the whole DAG end to end in the tests (few frames, small images).
seed: 0
levels: [0.0, 0.5, 1.0]
sequences:
  tiny_train:
    source: sim
    scenario: darklab
    role: train
    frames: 48             # (monocular ORB-SLAM3 initialises only after ~26 frames here)
    seed: 1
  tiny_eval:
    source: sim
    scenario: office_loop
    role: eval
    frames: 24
    seed: 2
# 160x120: the smallest size at which the tiny sequences track (measured 2026-12-16, see
# tests/test_e2e.py); at 96x72 no ORB-SLAM3 setting tried initialised within 24-100 frames.
sim: {width: 160, height: 120, focal_px: 120.0}
recording: {stereo: true}  # the default's stereo SLAM path, end to end
static: {scenes: 6, width: 32, height: 24}
mit: {scenes: 4, mip: 5}
scores:
  chunks: 2
  matcher: {name: orb, nfeatures: 100, patch_size: 15}
oracle:
  weights: tuned
slam:
  backend: orbslam3
  mode: stereo
  repeats: 1
  sweep_repeats: 1
  timeout_s: 60
  # Small frames: 4 pyramid levels (8 crashes ORB-SLAM3 at 96x72), more and weaker FAST
  # corners; with the defaults (1000 features, FAST 8/4) nothing initialised at 160x120.
  orb: {n_levels: 4, n_features: 2000, ini_th_fast: 4, min_th_fast: 2}
  # stereo tracks the reference keyframe by BoW matching: 16 words (4x2) lost it every other
  # frame; 512 words (8x3) track all 48 frames of ref100 (measured 2026-12-16)
  vocabulary: {branching: 8, depth: 3, frame_stride: 2}
tuning: {trials: 2, workers: 1, startup_trials: 2}
clid:
  model: {depth: 2, base_channels: 4}
  pretrain: {steps: 3, batch_size: 2, crop: [24, 32]}
  finetune: {steps: 3, batch_size: 2, crop: [24, 32], heldout_fraction: 0.34}
policy:
  enabled: true
  strides: [2, 3]
  epochs: 1
  input_width: 32
  input_height: 24
  online:
    frame_rate_hz: 10
    control_hz: 5
    runs:
      tiny_online: {scenario: kitchen_loop, seed: 3, frames: 20}
