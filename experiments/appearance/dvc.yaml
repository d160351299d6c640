# Ours vs avdc replanning on an unseen object appearance (issue 23; params `appearance_replans`): a
# pipeline of its own, so the default `dvc repro` never runs it (~30 min on 2 AVX2 cores for ours and
# avdc at T = 30). It reads the default pipeline's model, database and Table 1's trials (reports/eval),
# so run the default pipeline first. Run it with `make appearance-replans`:
#   dvc repro experiments/appearance/dvc.yaml   (appearance_replans)
#   dvc repro --force --single-item report      (the root report adds it to reports/tables/appendix.*)
# The root report reads reports/appearance_replans/summary.json without declaring it (a dep would put
# this pipeline upstream of the default one). Stages run from the repository root (wdir).
stages:
  appearance_replans:
    wdir: ../..
    cmd: python stages/appearance_replans.py --params params.yaml --models data/models --embeddings data/embeddings --raw data/raw --seen reports/eval --memo data/memo --state data/appearance_replans --out reports/appearance_replans
    deps:
      - stages/appearance_replans.py
      - data/models
      - data/embeddings
      - data/raw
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
      - ise/eval/__init__.py
      - ise/eval/cache.py
      - ise/eval/evaluate.py
      - ise/eval/metrics.py
      - ise/eval/paper.py
      - ise/eval/report.py
      - ise/eval/run.py
      - ise/jsonl.py
      - ise/models
      - ise/params.py
      - ise/planning
      - ise/stats.py
      - ise/tracking.py
    params:
      - appearance_replans
      - evaluate
      - action
      - encode.weights
    outs:
      # persist: finished trials survive an interruption and are not rerun
      - data/appearance_replans:
          persist: true
      - reports/appearance_replans/eval:
          cache: false
    metrics:
      - reports/appearance_replans/summary.json:
          cache: false
