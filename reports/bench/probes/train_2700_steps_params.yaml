envs:
  image_size: 128
  frame_stride: 4
  max_steps: 500
calibrate:
  n_seeds: 100
  seed_start: 100000
  tasks:
  - push_bar
  - pick_bar
  - slide_brick
  - open_box
  - turn_faucet
  n_offsets: 11
  max_error:
    push_bar: 0.05
    pick_bar: 0.125
    slide_brick: 0.025
  workers: 2
  brick_heights: 25
  brick_frictions: 9
  mlflow_experiment: calibrate
collect:
  preset: default
  tasks:
  - push_bar
  - pick_bar
  - slide_brick
  - open_box
  - turn_faucet
  objects: {}
  failures: {}
  n_frames: 16
  objects_per_shard: 10
  val_fraction: 0.1
  test_fraction: 0.1
  split_seed: 0
  workers: 2
encode:
  encoder: pixels
  weights: null
  allow_download: false
  n_frames: 8
  pca_dim: 32
  batch_size: 64
  device: cpu
  tau: 0.1
  tau_sweep:
  - 0.01
  - 0.03
  - 0.1
  - 0.3
  - 1.0
  tasks:
  - push_bar
  - pick_bar
  - slide_brick
  - open_box
  - turn_faucet
  mlflow_experiment: encode
train:
  preset: default
  encoder: pixels
  resolution: 32
  base_channels: null
  channel_mult: null
  num_res_blocks: null
  attention_levels: null
  batch_size: null
  max_steps: 2700
  lr: null
  state: pca
  balance_tasks: true
  ema_decay: 0.995
  p_drop_state: 0.5
  p_drop_mode: 0.5
  num_timesteps: 100
  sampling_steps: 25
  min_snr_gamma: 5.0
  guidance_scale: 0.0
  precision: auto
  accelerator: auto
  devices: auto
  strategy: auto
  num_nodes: 1
  val_every_n_steps: 300
  sample_every_n_steps: 600
  checkpoint_every_n_steps: 100
  sr_steps: 200
  sr_batch_size: 2
  sr_base_channels: 16
  num_workers: 0
  seed: 0
  tasks:
  - push_bar
  - pick_bar
  - slide_brick
  - open_box
  - turn_faucet
  mlflow_experiment: train_probe
  state_skip: false
  p_plan: 0.5
  success_share: null
  state_lr_mult: 1.0
action:
  flow: dis
  dis_preset: medium
  upsample: 2
  search_radius: 128
  motion_cost: 0.3
  match_blur: 1.0
  crop_margin: 6
  n_points: 300
  erode: 1
  ransac_threshold: 1.0
  ransac_iters: 100
  translation_prior: 20.0
  seed: 0
  tasks:
  - push_bar
  - pick_bar
  - slide_brick
  - open_box
  - turn_faucet
  max_per_task: 240
  degrade_size: 32
evaluate:
  variants:
  - avdc
  - ours
  - ours_refine
  - ours_no_retrieval
  - ours_no_rejection
  tasks:
  - push_bar
  - pick_bar
  - slide_brick
  - open_box
  - turn_faucet
  n_trials: 10
  max_attempts: 14
  seed_start: 200000
  n_candidates: 2
  tau: 0.1
  retrieval_query: latest
  refine_steps: 20
  refine_lr: 0.001
  refine_batch: 1
  reject_kernel: l2
  upsample: true
  workers: 2
  gif_trials: 2
  mlflow_experiment: evaluate
report:
  variants:
  - avdc
  - ours
  - ours_refine
  - ours_no_retrieval
  - ours_no_rejection
  reference: ours
