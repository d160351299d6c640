# The push-or-pull door (issue 24 part 2; params `door`): a pipeline of its own, so the default
# `dvc repro` never runs it. Run it with `make door`:
#   dvc repro experiments/door/dvc.yaml   (door_collect -> door_action)
# So far its videos (the paper's 20 training videos, 10 / 10, and held-out layouts) and the door's
# Action Module, fitted on the training videos and measured on the held-out ones. Stages run from the
# repository root (wdir), with the root stages' scripts and params.yaml; deps as dvc.yaml's.
stages:
  door_collect:
    wdir: ../..
    cmd: python stages/door_collect.py --params params.yaml --out data/door/raw --report reports/door/collect.json
    deps:
      - stages/door_collect.py
      - ise/__init__.py
      - ise/constants.py
      - ise/data/__init__.py
      - ise/data/collect.py
      - ise/data/index.py
      - ise/data/shards.py
      - ise/envs
      - ise/params.py
    params:
      - door.layouts
      - door.heldout_layouts
      - door.workers
      - collect.n_frames
      - collect.objects_per_shard
      - envs.image_size
    outs:
      # persist: finished shards survive an interruption (the stage resumes from them)
      - data/door/raw:
          persist: true
    metrics:
      - reports/door/collect.json:
          cache: false
  door_action:
    wdir: ../..
    cmd: python stages/door_action.py --params params.yaml --raw data/door/raw --calibration data/door/calibration.json --report reports/door/action.json
    deps:
      - stages/door_action.py
      - data/door/raw
      - ise/__init__.py
      - ise/action
      - ise/constants.py
      - ise/data/__init__.py
      - ise/data/index.py
      - ise/data/shards.py
      - ise/encoders
      - ise/envs
      - ise/params.py
      - ise/stats.py
      - ise/tracking.py
    params:
      - door
      - action
    outs:
      - data/door/calibration.json
    metrics:
      - reports/door/action.json:
          cache: false
