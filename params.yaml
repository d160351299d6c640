# Pipeline parameters: one section per DVC stage (schema and docs: ise/params.py, one dataclass per
# section). Unknown keys and bad values are rejected when a stage loads its section.
# Override for an experiment without editing:  dvc exp run -S calibrate.n_seeds=80

envs:
  image_size: 128       # side of the square rendered frames, px (32..512)
  frame_stride: 4       # keep every k-th env step's frame in recorded rollouts
  max_steps: 500        # horizon of one attempt, env steps

calibrate:
  n_seeds: 40           # evaluation seeds per task and swept setting
  seed_start: 100000    # first evaluation seed (disjoint from collection seeds)
  tasks: [push_bar, pick_bar, slide_brick, open_box, turn_faucet]
  n_offsets: 9          # guess errors swept per continuous task (>= 3)
  workers: 2            # parallel worker processes
  brick_heights: 17     # slide brick: push heights in the friction x height grid
  brick_frictions: 9    # slide brick: ramp frictions in the friction x height grid
  mlflow_experiment: calibrate
