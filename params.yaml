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
