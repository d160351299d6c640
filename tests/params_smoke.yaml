# Tiny parameters for the stage smoke tests (tests/smoke/): every stage runs end to end in seconds.
# Same schema as params.yaml (ise/params.py).

envs:
  image_size: 64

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
  design: crossed
  layouts: {push_bar: 3, pick_bar: 3, slide_brick: 3, open_box: 3, turn_faucet: 3}
  thetas: {push_bar: 2, pick_bar: 2, slide_brick: 2, open_box: 2, turn_faucet: 2}
  failures: {push_bar: 1, pick_bar: 1, slide_brick: 1, open_box: 1, turn_faucet: 1}
  n_frames: 8
  objects_per_shard: 3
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

train:
  preset: default
  encoder: pixels
  resolution: 16
  base_channels: 8
  channel_mult: [1, 2]
  num_res_blocks: 1
  attention_levels: [1]
  state_skip: true      # the smoke run exercises the non-default conditioning and sampling options
  state_lr_mult: 10.0
  network: unet3d
  time_shift: default
  guide: true           # the default levers (design §4 additions): guide video, x0 weight floor, CFG
  p_cross: 0.5
  cross_nearest: 1
  batch_size: 4
  max_steps: 6
  lr: 1.0e-4
  state: pca
  balance_tasks: true
  success_share: 0.5
  p_plan: 0.9
  ema_decay: 0.995
  p_drop_state: 0.5
  p_drop_mode: 0.5
  num_timesteps: 100
  sampling_steps: 3
  min_snr_gamma: 5.0
  snr_floor: 1.0
  guidance_scale: 1.0
  precision: auto
  accelerator: cpu
  devices: auto
  strategy: auto
  num_nodes: 1
  val_every_n_steps: 3
  sample_every_n_steps: 3
  checkpoint_every_n_steps: 2
  sr_steps: 2
  sr_batch_size: 2
  sr_base_channels: 8
  num_workers: 0
  seed: 0
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  mlflow_experiment: train-smoke

action:
  flow: dis
  dis_preset: medium
  upsample: 2
  search_radius: 128
  motion_cost: 0.3
  match_blur: 1.0
  crop_margin: 6
  n_points: 100
  erode: 1
  ransac_threshold: 1.0
  ransac_iters: 50
  translation_prior: 20.0
  seed: 0

action_bench:
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  max_per_task: 2
  degrade_size: 32

conditioning:
  n_objects: 2
  seed_start: 300000
  upsample: false       # the smoke model is 16² (its upsampler makes 64², the scenes are 128²): bicubic
  guidance_scale: null
  cross: nearest
  workers: 1
  tasks: [open_box, push_bar]
  mlflow_experiment: conditioning-smoke

baselines:
  algos: [bc, cql]
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  encoder: pixels
  frame_dim: 2
  bc_data: success
  n_steps: 20
  n_steps_per_epoch: 10
  batch_size: 8
  hidden_units: [16]
  device: cpu
  seed: 0
  mlflow_experiment: baselines-smoke

evaluate:
  variants: [avdc, ours, ours_refine]
  tasks: [open_box, push_bar]
  n_trials: 2
  n_trials_by_variant: {ours: 3}
  max_attempts: 2
  seed_start: 200000
  n_candidates: 2
  tau: 0.1
  retrieval_query: latest
  match_layout: true
  layout_distance: object
  refine_steps: 2
  refine_lr: 1.0e-3
  refine_batch: 1
  reject_kernel: l2
  upsample: false       # as conditioning: the 16² smoke model has no 128² upsampler
  workers: 2
  backend: local
  ray_address: null
  gif_trials: 1
  mlflow_experiment: evaluate-smoke

sweeps:
  n_trials: 2
  tasks: null
  gif_trials: 0
  mlflow_experiment: sweeps-smoke
  axes:
    n_candidates: {key: evaluate.n_candidates, values: [1, 2], variant: ours}
    distance: {key: evaluate.reject_kernel, values: [l2, masked_l2, dinov2], variant: ours}

data_scale:
  full: paper
  cut: paper28
  seed: 0
  label: 28%
  variants: [avdc, ours]
  n_trials: 2
  mlflow_experiment: data_scale-smoke

report:
  variants: [avdc, ours, ours_refine]
  reference: ours
  pairs: [[avdc, ours], [ours_refine, ours]]

appearance:
  n_trials: 3
  seed_start: 400000
  workers: 1
  tasks: [push_bar, open_box]
  mlflow_experiment: appearance-smoke

appearance_replans:
  variants: [ours, avdc]
  appearance: randomized
  n_trials: 2
  tasks: null
  gif_trials: 1
  mlflow_experiment: appearance_replans-smoke

noisy_backgrounds:
  background: pixel_noise
  tasks: [open_box]
  distances: [none, l2, masked_l2, dinov2]
  beside: [avdc]
  n_trials: 2
  gif_trials: 1
  mlflow_experiment: noisy_backgrounds-smoke

triple_faucet:
  layouts: 1
  sizes: [2, 8]
  n_queries: 3
  seed_start: 600000
  order_seed: 0
  workers: 2
  mlflow_experiment: triple_faucet-smoke

door:
  layouts: 1
  heldout_layouts: 1
  workers: 1
  mlflow_experiment: door-smoke
