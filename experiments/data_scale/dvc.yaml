# The data-scale ablation (the paper's 28 % vs 100 % table; params `data_scale`): a pipeline of its
# own, so the default `dvc repro` (the root dvc.yaml) never runs it. Run it with `make data-scale`:
#   dvc repro experiments/data_scale/dvc.yaml   (subset -> encode -> train -> baselines -> data_scale)
#   dvc repro --force --single-item report      (the root report adds it to reports/tables/ablations.*)
# The root report reads reports/data_scale/ without declaring it: a dep on a stage output of this file
# would make these stages upstream of the default pipeline. Every stage runs from the repository root
# (wdir), with the root stages' scripts and params.yaml; deps as dvc.yaml's (tests/test_dvc.py checks both).
stages:
  subset:
    wdir: ../..
    cmd: python stages/subset.py --params params.yaml --raw data/raw --out data/data_scale/raw --report reports/data_scale/subset.json
    deps:
      - stages/subset.py
      - data/raw
      - ise/__init__.py
      - ise/data
      - ise/envs
      - ise/params.py
      - ise/constants.py
    params:
      - data_scale.full
      - data_scale.cut
      - data_scale.seed
      - data_scale.label
    outs:
      - data/data_scale/raw
    metrics:
      - reports/data_scale/subset.json:
          cache: false
  encode:
    wdir: ../..
    cmd: python stages/encode.py --params params.yaml --raw data/data_scale/raw --out data/data_scale/embeddings --report reports/data_scale/encode/retrieval.json
    deps:
      - stages/encode.py
      - data/raw
      - data/data_scale/raw
      - ise/__init__.py
      - ise/data/__init__.py
      - ise/data/embeddings.py
      - ise/data/shards.py
      - ise/data/index.py
      - ise/encoders
      - ise/envs
      - ise/eval/__init__.py
      - ise/eval/encode.py
      - ise/eval/metrics.py
      - ise/distances.py
      - ise/stats.py
      - ise/params.py
      - ise/tracking.py
      - ise/constants.py
    params:
      - encode
    outs:
      - data/data_scale/embeddings
    metrics:
      - reports/data_scale/encode/retrieval.json:
          cache: false
  train:
    wdir: ../..
    cmd: python stages/train.py --params params.yaml --raw data/data_scale/raw --embeddings data/data_scale/embeddings --out data/data_scale/models --metrics reports/data_scale/train/metrics.json
    deps:
      - stages/train.py
      - data/raw
      - data/data_scale/raw
      - data/data_scale/embeddings
      - ise/__init__.py
      - ise/models
      - ise/data
      - ise/encoders
      - ise/train.py
      - ise/stats.py
      - ise/video.py
      - ise/params.py
      - ise/tracking.py
      - ise/constants.py
    params:
      - train
    outs:
      # persist: an interrupted run resumes from data/data_scale/models/video/last.ckpt
      - data/data_scale/models:
          persist: true
    metrics:
      - reports/data_scale/train/metrics.json:
          cache: false
  baselines:
    wdir: ../..
    cmd: python stages/baselines.py --params params.yaml --raw data/data_scale/raw --embeddings data/data_scale/embeddings --out data/data_scale/baselines --metrics reports/data_scale/baselines/metrics.json
    deps:
      - stages/baselines.py
      - data/raw
      - data/data_scale/raw
      - data/data_scale/embeddings
      - ise/__init__.py
      - ise/baselines
      - ise/deps.py
      - ise/data/__init__.py
      - ise/data/embeddings.py
      - ise/data/index.py
      - ise/data/shards.py
      - ise/envs
      - ise/params.py
      - ise/tracking.py
      - ise/constants.py
    params:
      - baselines
      - encode.n_frames
    outs:
      - data/data_scale/baselines:
          persist: true
    metrics:
      - reports/data_scale/baselines/metrics.json:
          cache: false
  data_scale:
    wdir: ../..
    cmd: python stages/data_scale.py --params params.yaml --models data/data_scale/models --embeddings data/data_scale/embeddings --raw data/data_scale/raw --baselines data/data_scale/baselines --state data/data_scale/eval --out reports/data_scale/eval
    deps:
      - ise/deps.py
      - ise/jsonl.py
      - ise/distances.py
      - ise/stats.py
      - stages/data_scale.py
      - data/raw
      - data/data_scale/models
      - data/data_scale/embeddings
      - data/data_scale/raw
      - data/data_scale/baselines
      - ise/baselines
      - ise/__init__.py
      - ise/eval
      - ise/planning
      - ise/action
      - ise/models
      - ise/envs
      - ise/data
      - ise/encoders
      - ise/params.py
      - ise/tracking.py
      - ise/constants.py
    params:
      - evaluate
      - action
      - encode.weights
      - data_scale.variants
      - data_scale.n_trials
      - data_scale.label
      - data_scale.mlflow_experiment
    outs:
      - data/data_scale/eval:
          persist: true
      - reports/data_scale/eval:
          cache: false
