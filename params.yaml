# Pipeline parameters: one section per DVC stage (schema and docs: ise/params.py, one dataclass per
# section). Unknown keys and bad values are rejected when a stage loads its section.
# Override for an experiment without editing:  dvc exp run -S calibrate.n_seeds=80

envs:
  image_size: 128       # side of the square rendered frames, px (32..512)
  frame_stride: 4       # keep every k-th env step's frame in recorded rollouts
  max_steps: 500        # horizon of one attempt, env steps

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
  preset: default       # default | paper | paper28: objects x failures per task (ise/data/collect.py)
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  objects: {}           # per-task override of the preset's object count, e.g. {push_bar: 20}
  failures: {}          # per-task override of the wrong-guess attempts per object
  n_frames: 16          # frames per episode, evenly spaced, first and last included
  objects_per_shard: 10 # objects per WebDataset shard (the unit of parallel work)
  val_fraction: 0.1     # objects (by object ID) in val
  test_fraction: 0.1    # objects (by object ID) in test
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
