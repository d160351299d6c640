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
