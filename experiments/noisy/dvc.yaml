# Replanning on noisy backgrounds by rejection distance (issue 24 part 1; params `noisy_backgrounds`): a
# pipeline of its own, so the default `dvc repro` never runs it (6 distance rows and avdc on slide brick
# and open box at T = 30). It reads the default pipeline's model and database, so `dvc repro` runs what
# is stale upstream first. Run it with `make noisy-backgrounds`:
#   dvc repro experiments/noisy/dvc.yaml   (noisy_backgrounds)
#   dvc repro --force --single-item report (the root report adds it to reports/tables/appendix.*)
# The root report reads reports/noisy_backgrounds/summary.json without declaring it (a dep would put
# this pipeline upstream of the default one). Stages run from the repository root (wdir).
stages:
  noisy_backgrounds:
    wdir: ../..
    cmd: python stages/noisy_backgrounds.py --params params.yaml --models data/models --embeddings data/embeddings --raw data/raw --memo data/memo --state data/noisy_backgrounds --out reports/noisy_backgrounds
    deps:
      - stages/noisy_backgrounds.py
      - data/models
      - data/embeddings
      - data/raw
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
      - noisy_backgrounds
      - evaluate
      - action
      - encode.weights
    outs:
      # persist: finished trials survive an interruption and are not rerun
      - data/noisy_backgrounds:
          persist: true
      - reports/noisy_backgrounds:
          cache: false
