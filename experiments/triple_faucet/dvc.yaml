# Retrieval on three faucets in sequence over dataset sizes (issue 23; params `triple_faucet`): a pipeline
# of its own, so the default `dvc repro` never runs it (~30 min on 2 AVX2 cores). Run it with
# `make triple-faucet`:
#   dvc repro experiments/triple_faucet/dvc.yaml   (triple_faucet_collect -> triple_faucet)
#   dvc repro --force --single-item report         (the root report adds it to reports/tables/appendix.*)
# The root report reads reports/triple_faucet/summary.json without declaring it (a dep would put this
# pipeline upstream of the default one). Stages run from the repository root (wdir), deps as dvc.yaml's.
stages:
  triple_faucet_collect:
    wdir: ../..
    cmd: python stages/triple_faucet_collect.py --params params.yaml --out data/triple_faucet/raw --report reports/triple_faucet/collect.json
    deps:
      - stages/triple_faucet_collect.py
      - ise/__init__.py
      - ise/constants.py
      - ise/data/__init__.py
      - ise/data/collect.py
      - ise/data/index.py
      - ise/data/shards.py
      - ise/envs
      - ise/params.py
    params:
      - triple_faucet.layouts
      - collect.n_frames
      - collect.objects_per_shard
      - envs.image_size
    outs:
      # persist: finished shards survive an interruption (the stage resumes from them)
      - data/triple_faucet/raw:
          persist: true
    metrics:
      - reports/triple_faucet/collect.json:
          cache: false
  triple_faucet:
    wdir: ../..
    cmd: python stages/triple_faucet.py --params params.yaml --raw data/triple_faucet/raw --embeddings data/triple_faucet/embeddings --state data/triple_faucet/queries --out reports/triple_faucet
    deps:
      - stages/triple_faucet.py
      - data/triple_faucet/raw
      - ise/__init__.py
      - ise/action
      - ise/constants.py
      - ise/data/__init__.py
      - ise/data/collect.py
      - ise/data/embeddings.py
      - ise/data/index.py
      - ise/data/shards.py
      - ise/deps.py
      - ise/distances.py
      - ise/encoders
      - ise/envs
      - ise/eval/__init__.py
      - ise/eval/metrics.py
      - ise/eval/paper.py
      - ise/eval/report.py
      - ise/eval/tables.py
      - ise/eval/triple_faucet.py
      - ise/jsonl.py
      - ise/params.py
      - ise/planning/__init__.py
      - ise/planning/retrieval.py
      - ise/planning/step.py
      - ise/stats.py
      - ise/tracking.py
    params:
      - triple_faucet
      - encode.encoder
      - encode.weights
      - encode.allow_download
      - encode.device
      - encode.batch_size
      - encode.n_frames
      - encode.pca_dim
      - evaluate.tau
      - envs.image_size
    outs:
      - data/triple_faucet/embeddings
      # persist: finished queries survive an interruption (the stage resumes from them)
      - data/triple_faucet/queries:
          persist: true
      - reports/triple_faucet/appendix.md:
          cache: false
    metrics:
      - reports/triple_faucet/summary.json:
          cache: false
