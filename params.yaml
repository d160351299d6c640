# Pipeline parameters: one section per DVC stage (schema and docs: ise/params.py, one dataclass per
# section). Unknown keys and bad values are rejected when a stage loads its section.
# Override for an experiment without editing:  dvc exp run -S calibrate.n_seeds=80

envs:                   # read by collect only: the other stages render 128² (the upsampler's output size)
  image_size: 128       # side of the square frames of the collected videos, px (32..512)

calibrate:
  n_seeds: 100          # evaluation seeds per task and swept setting
  seed_start: 100000    # first evaluation seed (disjoint from collection seeds)
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  n_offsets: 11         # guess errors swept per continuous task (>= 3; 0 is always included)
  max_error:            # half-width of that sweep, in the guess's unit (m)
    push_bar: 0.05
    pick_bar: 0.125
    slide_brick: 0.025
  workers: 2            # parallel worker processes
  brick_heights: 25     # slide brick: push heights in the coarse friction x height re-check grid
  brick_frictions: 9    # slide brick: ramp frictions in that grid
  mlflow_experiment: calibrate

collect:
  preset: default       # default | paper | paper28: layouts x θ per layout x failures per task (ise/data/collect.py)
  design: crossed       # crossed: every layout with every planned θ (the paper's) | per_object: a layout per object
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  layouts: {}           # per-task override of the preset's layouts (scene seeds), e.g. {push_bar: 20}
  thetas: {}            # per-task override of the θ values per layout (evenly over the grid)
  failures: {}          # per-task override of the wrong-guess attempts per object
  n_frames: 16          # frames per episode, evenly spaced, first and last included
  objects_per_shard: 10 # objects per WebDataset shard (the unit of parallel work)
  val_fraction: 0.1     # layouts in val (a layout's objects share its split)
  test_fraction: 0.1    # layouts in test
  split_seed: 0
  workers: 2

encode:
  encoder: pixels       # pixels (offline default) | dinov2 | clip | r3m
  weights: null         # local dir / HF id (dinov2, clip) or R3M model.pt; null: default hub id
  allow_download: false # true lets transformers fetch missing weights (needs internet)
  n_frames: 8           # F frames per video, first and last included
  pca_dim: 32           # PCA dimension per task (paper: 32)
  batch_size: 64        # frames per encoder forward pass
  device: cpu
  tau: 0.1              # retrieval temperature: p_i ~ exp(-d_i / tau)
  tau_sweep: [0.01, 0.03, 0.1, 0.3, 1.0]
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  mlflow_experiment: encode

train:
  preset: default       # default ((2+1)-D convs, base 24, batch 8, 1600 steps: ≈ 25 min on 2 AVX2 cores) | paper (design §4: base 128, batch 128, 12k steps)
  encoder: pixels       # whose canonical embeddings condition the model
  resolution: 32        # diffusion resolution (upsampled to 128 by the super-resolution model)
  base_channels: null   # null: the preset's value
  conv: null            # 3d (3x3x3, the paper's) | 2+1d (3x3 per frame, then 3 taps over time); null: the preset's (2+1d / 3d)
  channel_mult: null
  num_res_blocks: null
  attention_levels: null
  state_skip: false     # also a zero-initialised linear path from the embedding to the timestep embedding
  state_lr_mult: 1.0    # lr multiplier of the embedding's projections
  network: unet3d       # unet3d | frames2d (frames stacked on channels, direct conditioning); null: the preset's
  time_shift: default   # frames2d: default (shift) | scale_shift, how blocks apply the embedding
  guide: true           # pixels + pca: also feed the embedding decoded into its video (PCA basis) as input channels
  p_cross: 0.5          # condition a clip on a same-θ training object's embedding from another layout
  cross_nearest: 2      # that object from the k layouts nearest to the clip's (first frame); 0: any
  p_loo: 0.0            # a clip keeping its own embedding gets its leave-layout-out form (as a held-out scene's); 0.5 measured, not kept
  batch_size: null
  max_steps: null
  lr: null              # Adam lr; null: the preset's (2e-4 default, 1e-4 paper)
  state: pca            # embedding fed to the model: pca (unit-RMS PCA projection) | raw (encoder feature)
  balance_tasks: true   # equal sampling probability per task
  task_shares: null     # {task: share} of the draws for the tasks named, the rest split equally (the door's joint model: {open_door: 0.4}); null: equal
  success_share: 0.5    # share of successful videos per task's draws; null: natural (push bar 13 %)
  p_plan: 1.0           # a successful clip trains the planning mode with this probability (else identify)
  ema_decay: 0.995
  p_drop_state: 0.2     # embedding -> null token with this probability in training
  p_drop_mode: 0.2      # mode -> null mode with this probability
  num_timesteps: 100
  sampling_steps: 4     # sampler steps of the plans train itself samples (plan quality, GIFs); evaluate.sampling_steps sets evaluation's
  sampling_solver: dpmpp    # that sampler: dpmpp (DPM-Solver++ 2M, as evaluate) | ddim (the paper's, 25 steps)
  sampling_spacing: trailing  # leading | trailing (dpmpp needs trailing)
  min_snr_gamma: 5.0
  snr_floor: 1.0        # floor of the x0-space loss weight (1: high-noise steps weighted ~1 instead of ~SNR)
  guidance_scale: 2.0   # classifier-free guidance over the embedding (w of v_null + (1+w)(v - v_null)); 0 = off (the paper's); 2 chosen from {1, 2, 3} by the conditioning measurement
  precision: auto       # auto: bf16 on GPU / CPUs with native bf16 (AMX, AVX512-BF16), else fp32
  accelerator: auto
  devices: auto
  strategy: auto        # e.g. ddp with devices: 8 for multi-GPU
  num_nodes: 1
  val_every_n_steps: 500
  sample_every_n_steps: 600
  checkpoint_every_n_steps: 100
  sr_steps: 200         # upsampler steps (fp32 on CPU)
  sr_batch_size: 2
  sr_base_channels: 16
  num_workers: 0
  seed: 0
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  mlflow_experiment: train

action:
  flow: dis             # dense flow refining each tracked body: dis | farneback (OpenCV, training-free)
  dis_preset: medium    # ultrafast | fast | medium
  upsample: 2           # grayscale frames enlarged x2 before the flow
  search_radius: 128    # px: masked template search before the flow (0 = plain flow)
  motion_cost: 0.3      # template search: cost of moving, kappa*(d/size)^2
  match_blur: 1.0       # template search: Gaussian blur sigma (px) of both frames
  crop_margin: 6        # px around the body that the refining flow sees
  n_points: 300         # points sampled in the first-frame mask (AVDC: 500)
  erode: 1              # px eroded off the mask before sampling
  ransac_threshold: 1.0 # px, 2D similarity RANSAC
  ransac_iters: 100
  translation_prior: 20.0  # lambda of the rigid fit's translation prior (px per m)
  seed: 0

action_bench:           # benchmarks/action.py only (the Action Module on ground-truth videos; --fit refits ise/action/calibration.json): no stage hashes it
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  max_per_task: 240     # videos per task and split group (train fit / val+test report)
  degrade_size: 32      # frames down to 32^2 and back, the generator's resolution

conditioning:
  n_objects: 40         # objects per task, each on a fresh layout with a θ of the training objects
  seed_start: 300000    # scene seeds (disjoint from collection, calibration and evaluation)
  upsample: true        # super-resolve plans before decoding, as evaluate does
  guidance_scale: null  # classifier-free guidance of the conditioned plans; null: evaluate's (as evaluate plans)
  cross: nearest        # same-θ training object on the layout nearest to the scene (as match_layout retrieval) | any
  workers: 2
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  mlflow_experiment: conditioning

baselines:
  algos: [bc, cql]      # d3rlpy BC / CQL (DiscreteBC / DiscreteCQL on open box, turn faucet); pearl_ac / hipmdp_ac: the latent-context actor-critics (ise/baselines/latent.py), trained by `make latent`
  workers: 2            # (algo, task) pairs trained side by side, one torch thread each
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  encoder: pixels       # whose features the observation holds (data/embeddings/<encoder>/)
  frame_dim: 32         # PCA components of the first frame's feature (0: first frame left out)
  bc_data: success      # success: BC imitates the successful attempts | all: every attempt
  n_steps: 1000         # gradient steps per (algo, task)
  n_steps_per_epoch: 250  # steps between logged training metrics
  batch_size: 128
  hidden_units: [256, 256]  # MLP encoder of every network (d3rlpy's default)
  latent_dim: 8         # pearl_ac / hipmdp_ac: latent context dimension (z, w)
  kl_weight: 0.1        # pearl_ac: KL weight of the context encoder (PEARL's default)
  n_contexts: 4         # pearl_ac / hipmdp_ac: random contexts (subsets of the object's other failures) per training attempt
  infer_steps: 50       # hipmdp_ac: Adam steps of the test-time inference of w
  device: cpu
  seed: 0
  mlflow_experiment: baselines

evaluate:
  variants: [avdc, ours, ours_refine, ours_no_retrieval, ours_no_rejection, ours_posterior, bc, cql]  # design §2 (ours_posterior: retrieval from every failure, an extension; also: attract; the latent-context pearl_ac, hipmdp_ac, pearl_ise, hipmdp_ise: section latent)
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  n_trials: 8           # T per (variant, task) unless n_trials_by_variant says otherwise
  n_trials_by_variant: {avdc: 30, ours: 30, ours_posterior: 30, bc: 30, cql: 30}  # per-variant T (Table 1's rows 30); trial i has the same seed and θ for every variant
  max_attempts: 14      # M
  seed_start: 200000    # trial seeds (disjoint from collection and calibration)
  n_candidates: 2       # n for the variants that reject / attract
  tau: 0.1              # retrieval temperature: p_i ~ exp(-d_i / tau)
  retrieval_query: latest  # latest failed interaction | all of B_I (distances averaged; ours_posterior reads every failure regardless)
  match_layout: true    # retrieved object -> the same-θ training object on the layout nearest to the scene
  layout_distance: object  # nearest layout by: object (the task object's first-frame mask) | frame (whole first frame, encoder distance)
  refine_steps: 20      # ours_refine: Adam steps on the embedding per replan (reference: 40-100)
  refine_lr: 1.0e-3
  refine_batch: 1       # noise/timestep draws per refinement step
  refine_shared: true   # ours_refine: one refined embedding conditions all n candidates (reference); false: one per candidate
  reject_kernel: l2     # l2 on raw pixels | features (the encode stage's) | masked_l2 (the object's region) | masked_features (features of that region) | dinov2 (needs weights)
  reject_weights: null  # dinov2: a save_pretrained folder or HF hub id (null: the default hub id, from the HF cache)
  mask_dilate: 2        # masked_l2: px the object's first-frame mask is dilated by at the plan resolution
  upsample: true        # super-resolve plans to 128² before decoding (false: bicubic)
  first_frame_noise: 0.0  # σ of Gaussian noise on the planner's first frame (model units), per candidate (the door's: door.first_frame_noise); 0: off
  background: plain     # the scenes' table and floor: plain | pixel_noise | uniform_noise (per scene; visual only)
  appearance: default   # the task object's look: default | randomized (one colour per scene, no texture; visual only)
  sampling_steps: 4     # sampler steps per plan; null: the model's (train.sampling_steps, 25). conditioning plans alike
  solver: dpmpp         # ddim (the paper's) | dpmpp (DPM-Solver++ 2M, needs timestep_spacing: trailing)
  guidance_scale: null  # classifier-free guidance over the embedding; null: the model's (train.guidance_scale)
  guidance_steps: null  # guide only the first k (noisiest) sampler steps; null: every step
  timestep_spacing: trailing  # leading (the paper's) | trailing (starts at t = 99 with any step count)
  workers: 2            # local worker processes (or the CPUs of a local Ray instance)
  backend: local        # local (process pool) | ray (one Ray task per trial; pip install 'ise[ray]')
  ray_address: null     # Ray cluster to join (e.g. auto); null: start a local instance
  gif_trials: 2         # trials per (variant, task) with GIFs in MLflow
  mlflow_experiment: evaluate

sweeps:                 # ablations (design §2): each value of an axis is a DVC stage sweep_<axis>@<value>
  n_trials: 15          # T per (point, task); trial i has Table 1's seed and θ (30: the full-power sweep, an estimated +14 min: T = 15 took 14.2)
  tasks: null           # null: evaluate.tasks
  gif_trials: 0
  mlflow_experiment: sweeps
  axes:                 # key: variant | evaluate.<field>; the point equal to the evaluate section is the default
    retrieval_rejection: {key: variant, values: [ours, ours_no_retrieval, ours_no_rejection, avdc]}
    distance: {key: evaluate.reject_kernel, values: [l2, features, masked_l2, dinov2], variant: ours}
    n_candidates: {key: evaluate.n_candidates, values: [1, 2, 3, 4, 5], variant: ours}
    attract: {key: variant, values: [ours, attract]}

data_scale:             # the data-scale ablation: its own pipeline (experiments/data_scale/dvc.yaml), run by `make data-scale`
  full: paper           # the preset whose failures per task are 100 % (6000, 6000, 1560, 20, 20)
  cut: paper28          # the preset whose failures the subset keeps, as a fraction of full's (1/6, 1/6, 5/6, 1, 1); every success kept
  seed: 0               # which failures stay (spread evenly over the objects)
  label: 28%            # the subset's point in reports/tables/ablations.* and MLflow (tags.point)
  variants: [avdc, ours, bc, cql]  # evaluated on the subset's model and policies (100 %: the evaluate stage's)
  n_trials: 30          # T per (variant, task), Table 1's seeds and θ
  mlflow_experiment: data_scale

report:
  variants: [cql, bc, avdc, ours, ours_refine, ours_no_retrieval, ours_no_rejection, ours_posterior]
  reference: ours       # normalised overall divides by this variant's mean
  pairs:                # paired differences a - b per task (same seeds); the first is a row of Table 1
    - [avdc, ours]
    - [ours_no_retrieval, ours]
    - [ours_no_rejection, ours]
    - [ours_refine, ours]
    - [ours_posterior, ours]
    - [avdc, ours_posterior]

latent:                 # the latent-context baselines (issue 25): their own pipeline (experiments/latent/dvc.yaml), run by `make latent`
  variants: [pearl_ac, hipmdp_ac, pearl_ise, hipmdp_ise]  # -AC: policies (trained by latent_baselines with the baselines section's settings into data/latent/baselines); -ISE: ours with their latent in place of retrieval
  n_trials: 30          # T per (variant, task): Table 1's trials 0 .. T-1, paired with the evaluate stage's ours
  gif_trials: 1
  mlflow_experiment: latent

power:                  # Table 1's pairs again at a larger T on fresh seeds: its own pipeline (experiments/power/dvc.yaml), run by `make power`
  variants: [avdc, ours, ours_posterior]
  tasks: [push_bar]     # the one task whose avdc - ours Table 1 (T = 30) does not separate
  n_trials: 100         # T per (variant, task): ~80 % power for a paired difference of 1.5 replans at Table 1's s.d. (5.4)
  seed_start: 800000    # trial seeds, disjoint from Table 1's (evaluate.seed_start) and every other stage's
  pairs: [[avdc, ours], [avdc, ours_posterior], [ours_posterior, ours]]
  gif_trials: 0
  mlflow_experiment: power

appearance:             # retrieval under an unseen object appearance (issue 23): Random / ISE-Seen / ISE-Unseen
  n_trials: 200         # fresh scenes per task, each a seen and an unseen query (same seed, θ, guess)
  seed_start: 400000    # scene seeds (disjoint from collection, calibration, evaluation and conditioning)
  workers: 2
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  mlflow_experiment: appearance

appearance_replans:     # ours vs avdc replanning on an unseen object appearance (issue 23): its own pipeline (experiments/appearance/dvc.yaml), run by `make appearance-replans`
  variants: [ours, avdc]  # video variants; beside them the evaluate stage's trials of the same variants (default appearance), paired by seed
  appearance: randomized  # evaluate.appearance of these trials (every other evaluate setting as it is)
  n_trials: 30          # T per (variant, task): Table 1's trials 0 .. T-1
  tasks: null           # null: evaluate.tasks
  gif_trials: 1
  mlflow_experiment: appearance

noisy_backgrounds:      # replanning on noisy backgrounds by rejection distance (issue 24): its own pipeline (experiments/noisy/dvc.yaml), run by `make noisy-backgrounds`
  background: pixel_noise  # evaluate.background of these trials: pixel_noise | uniform_noise (the table and floor repainted per scene)
  tasks: [slide_brick, open_box]  # the paper's two
  distances: [none, l2, features, masked_l2, masked_features, dinov2]  # none: ours_no_rejection; else ours with that evaluate.reject_kernel (dinov2: needs evaluate.reject_weights)
  beside: [avdc]        # video variants on the same noisy scenes
  n_trials: 30          # T per (row, task): Table 1's trials 0 .. T-1
  gif_trials: 1
  mlflow_experiment: noisy_backgrounds

door:                   # the push-or-pull door (issue 24 part 2): its own pipeline (experiments/door/dvc.yaml), run by `make door`
  layouts: 5            # training layouts x 2 modes = objects, one failure + one success each: 20 videos (10 / 10, the paper's)
  heldout_layouts: 10   # more layouts collected the same way, split test: the Action Module is measured on them
  workers: 2
  task_share: 0.4       # door_train: the door's share of the joint model's draws (the suite's five split 60 %), the paper's
  train_steps: null     # door_train: steps of the joint model; null: train.max_steps
  first_frame_noise: 0.1  # door_eval: sigma of the noise on the planner's first frame (model units; the paper's is not stated)
  n_candidates: 4       # door_eval: ours' candidates per replan (the paper's n = 4)
  min_initial_failures: 100  # door_eval: scenes whose attempt 0 failed (each one replanning episode per method)
  n_trials: 200         # door_eval: first round of trials; more are added until min_initial_failures ...
  max_trials: 400       # ... up to this many
  seed_start: 700000    # door_eval: scene seeds
  gif_trials: 1
  mlflow_experiment: door

triple_faucet:          # retrieval on three faucets in sequence (issue 23): its own pipeline (experiments/triple_faucet/dvc.yaml), run by `make triple-faucet`
  layouts: 15           # collected layouts x the 8 modes = objects, each tried with all 8 guesses (7 failures, 1 success)
  sizes: [2, 10, 40, 120]  # dataset sizes in objects, nested: n objects = (n, 7n) (successes, failures), the paper's four
  n_queries: 640        # fresh query scenes, θ balanced over the modes, a wrong guess each (the paper's 640)
  seed_start: 600000    # query seeds (disjoint from every other stage's)
  order_seed: 0         # order of the modes within a layout: which objects the small sizes hold
  workers: 2
  mlflow_experiment: triple_faucet
