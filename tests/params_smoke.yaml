# Tiny parameters for the stage smoke tests (tests/smoke/): every stage runs end to end in seconds.
# Same schema as params.yaml (ise/params.py).

envs:
  image_size: 64
  frame_stride: 4
  max_steps: 500

calibrate:
  n_seeds: 2
  seed_start: 100000
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  n_offsets: 3
  max_error:
    push_bar: 0.05
    pick_bar: 0.125
    slide_brick: 0.025
  workers: 1
  brick_heights: 3
  brick_frictions: 2
  mlflow_experiment: calibrate-smoke

collect:
  preset: default
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  objects: {push_bar: 4, pick_bar: 4, slide_brick: 4, open_box: 4, turn_faucet: 4}
  failures: {push_bar: 2, pick_bar: 2, slide_brick: 2, open_box: 1, turn_faucet: 1}
  n_frames: 8
  objects_per_shard: 2
  val_fraction: 0.25
  test_fraction: 0.25
  split_seed: 0
  workers: 1

encode:
  encoder: pixels
  weights: null
  allow_download: false
  n_frames: 8
  pca_dim: 4
  batch_size: 16
  device: cpu
  tau: 0.1
  tau_sweep: [0.1, 1.0]
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  mlflow_experiment: encode-smoke
