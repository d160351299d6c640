# Table 1's pairs again at a larger T on fresh seeds (params `power`): a pipeline of its own, so the default
# `dvc repro` never runs it. It reads the default pipeline's model, database and Table 1's records
# (reports/eval), so run the default pipeline first. Run it with `make power`:
#   dvc repro experiments/power/dvc.yaml    (power)
#   dvc repro --force --single-item report  (the root report adds it to reports/tables/appendix.*)
# The root report reads reports/power/ without declaring it (a dep would put this pipeline upstream of the
# default one). Stages run from the repository root (wdir), deps as dvc.yaml's (tests/test_dvc.py).
stages:
  power:
    wdir: ../..
    cmd: python stages/power.py --params params.yaml --models data/models --embeddings data/embeddings --raw data/raw --baselines data/baselines --table1 reports/eval --memo data/memo --state data/power/eval --out reports/power
    deps:
      - stages/power.py
      - data/models
      - data/embeddings
      - data/raw
      - data/baselines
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
      - power
      - evaluate
      - action
      - encode.weights
    outs:
      # persist: finished trials survive an interruption and are not rerun
      - data/power/eval:
          persist: true
      - reports/power/eval:
          cache: false
    metrics:
      - reports/power/summary.json:
          cache: false
