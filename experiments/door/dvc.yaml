# The push-or-pull door (issue 24 part 2; params `door`): a pipeline of its own, so the default
# `dvc repro` never runs it. Run it with `make door`:
#   dvc repro experiments/door/dvc.yaml   (door_collect -> door_action, door_encode -> door_train -> door_eval)
# Its videos (the paper's 20 training videos, 10 / 10, and held-out layouts), the door's Action Module
# (fitted on the training videos, measured on the held-out ones), their embeddings, the joint model (the
# door's videos at 40 % of the draws beside the suite's; it reads the default pipeline's data/raw and
# data/embeddings, so `dvc repro` runs what is stale upstream first) and replanning once after an initial
# failure, ours against the naive planner. Stages run from the repository root (wdir), with the root
# stages' scripts and params.yaml; deps as dvc.yaml's.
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
  door_encode:
    wdir: ../..
    cmd: python stages/door_encode.py --params params.yaml --raw data/door/raw --out data/door/embeddings --report reports/door/retrieval.json
    deps:
      - stages/door_encode.py
      - data/door/raw
      - ise/__init__.py
      - ise/constants.py
      - ise/data/__init__.py
      - ise/data/embeddings.py
      - ise/data/index.py
      - ise/data/shards.py
      - ise/distances.py
      - ise/encoders
      - ise/envs
      - ise/eval/__init__.py
      - ise/eval/encode.py
      - ise/eval/metrics.py
      - ise/params.py
      - ise/stats.py
      - ise/tracking.py
    params:
      - encode
      - door.mlflow_experiment
    outs:
      - data/door/embeddings
    metrics:
      - reports/door/retrieval.json:
          cache: false
  door_train:
    wdir: ../..
    cmd: python stages/door_train.py --params params.yaml --raw data/raw --embeddings data/embeddings --door-raw data/door/raw --door-embeddings data/door/embeddings --out data/door/models --metrics reports/door/train.json
    deps:
      - stages/door_train.py
      - data/raw
      - data/embeddings
      - data/door/raw
      - data/door/embeddings
      - ise/__init__.py
      - ise/constants.py
      - ise/data
      - ise/encoders
      - ise/models
      - ise/params.py
      - ise/stats.py
      - ise/tracking.py
      - ise/train.py
      - ise/video.py
    params:
      - train
      - door.task_share
      - door.train_steps
      - door.mlflow_experiment
    outs:
      # persist: an interrupted training resumes from data/door/models/video/last.ckpt
      - data/door/models:
          persist: true
    metrics:
      - reports/door/train.json:
          cache: false
  door_eval:
    wdir: ../..
    cmd: python stages/door_eval.py --params params.yaml --models data/door/models --embeddings data/door/embeddings --raw data/door/raw --calibration data/door/calibration.json --state data/door/eval --out reports/door/eval --summary reports/door/summary.json
    deps:
      - stages/door_eval.py
      - data/door/models
      - data/door/embeddings
      - data/door/raw
      - data/door/calibration.json
      - ise/__init__.py
      - ise/action
      - ise/baselines
      - ise/constants.py
      - ise/data
      - ise/deps.py
      - ise/distances.py
      - ise/encoders
      - ise/envs
      - ise/eval/__init__.py
      - ise/eval/cache.py
      - ise/eval/door.py
      - ise/eval/evaluate.py
      - ise/eval/metrics.py
      - ise/eval/paper.py
      - ise/eval/report.py
      - ise/eval/run.py
      - ise/eval/tables.py
      - ise/jsonl.py
      - ise/models
      - ise/params.py
      - ise/planning
      - ise/stats.py
      - ise/tracking.py
    params:
      - door
      - evaluate
      - action
    outs:
      # persist: finished trials survive an interruption (the stage resumes from them)
      - data/door/eval:
          persist: true
      - reports/door/eval:
          cache: false
    metrics:
      - reports/door/summary.json:
          cache: false
