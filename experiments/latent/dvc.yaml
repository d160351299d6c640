# The latent-context baselines (issue 25; params `latent`): HiP-MDP-AC and PEARL-AC as policies,
# HiP-MDP-ISE and PEARL-ISE as ours with their latent in place of retrieval. A pipeline of its own, so the
# default `dvc repro` never runs it (18 min on 2 AVX2-emulated cores at T = 30). It reads the default pipeline's
# model, database and Table 1's ours (reports/eval), so run the default pipeline first. Run it with
# `make latent`:
#   dvc repro experiments/latent/dvc.yaml   (latent_baselines -> latent)
#   dvc repro --force --single-item report  (the root report adds it to reports/tables/appendix.*)
# The root report reads reports/latent/ without declaring it (a dep would put this pipeline upstream of
# the default one). Stages run from the repository root (wdir), deps as dvc.yaml's (tests/test_dvc.py).
stages:
  latent_baselines:
    wdir: ../..
    cmd: python stages/latent_baselines.py --params params.yaml --raw data/raw --embeddings data/embeddings --out data/latent/baselines --metrics reports/latent/baselines/metrics.json
    deps:
      - stages/latent_baselines.py
      - data/raw
      - data/embeddings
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
      - latent.variants
      - encode.n_frames
    outs:
      # persist: a finished (algo, task) with unchanged inputs is kept, so an interrupted run resumes
      - data/latent/baselines:
          persist: true
    metrics:
      - reports/latent/baselines/metrics.json:
          cache: false
  latent:
    wdir: ../..
    cmd: python stages/latent.py --params params.yaml --models data/models --embeddings data/embeddings --raw data/raw --baselines data/latent/baselines --ours reports/eval --memo data/memo --state data/latent/eval --out reports/latent
    deps:
      - stages/latent.py
      - data/models
      - data/embeddings
      - data/raw
      - data/latent/baselines
      - reports/eval
      - ise/__init__.py
      - ise/action
      - ise/baselines
      - ise/constants.py
      - ise/data
      - ise/deps.py
      - ise/distances.py
      - ise/encoders
      - ise/envs
      - ise/eval
      - ise/jsonl.py
      - ise/models
      - ise/params.py
      - ise/planning
      - ise/stats.py
      - ise/tracking.py
    params:
      - latent
      - evaluate
      - action
      - encode.weights
    outs:
      # persist: finished trials survive an interruption and are not rerun
      - data/latent/eval:
          persist: true
      - reports/latent/eval:
          cache: false
    metrics:
      - reports/latent/summary.json:
          cache: false
