# The ISE pipeline (design §1). Each stage is a thin script in stages/ named after it; paths come in
# through `cmd`, `deps` list the script and every ise/ file it can execute (imports followed
# transitively, function-level ones included, and the package data beside them), and `params` every
# section it loads (tests/test_dvc.py checks both).
stages:
  calibrate:
    cmd: python stages/calibrate.py --params params.yaml --out reports/calibration
    deps:
      - stages/calibrate.py
      - ise/__init__.py
      - ise/envs
      - ise/params.py
      - ise/plots.py
      - ise/tracking.py
      - ise/constants.py
    params:
      - calibrate
    metrics:
      - reports/calibration/summary.json:
          cache: false
    outs:
      - reports/calibration/brick_grid.json:
          cache: false
    plots:
      - reports/calibration/push_bar.png:
          cache: false
      - reports/calibration/pick_bar.png:
          cache: false
      - reports/calibration/slide_brick.png:
          cache: false
      - reports/calibration/open_box.png:
          cache: false
      - reports/calibration/turn_faucet.png:
          cache: false
      - reports/calibration/slide_brick_grid.png:
          cache: false
  collect:
    cmd: python stages/collect.py --params params.yaml --out data/raw --report reports/collect/summary.json
    deps:
      - stages/collect.py
      - ise/__init__.py
      - ise/data/__init__.py
      - ise/data/collect.py
      - ise/data/shards.py
      - ise/data/index.py
      - ise/envs
      - ise/params.py
      - ise/constants.py
    params:
      - collect
      - envs.image_size
    outs:
      # persist: dvc must not delete the shards before rerunning, so an interrupted collection resumes
      - data/raw:
          persist: true
    metrics:
      - reports/collect/summary.json:
          cache: false
  encode:
    cmd: python stages/encode.py --params params.yaml --raw data/raw --out data/embeddings --report reports/encode/retrieval.json
    deps:
      - stages/encode.py
      - data/raw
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
      - data/embeddings
    metrics:
      - reports/encode/retrieval.json:
          cache: false
  appearance:
    # retrieval under an unseen object appearance (issue 23): no video model, so it runs before train
    cmd: python stages/appearance.py --params params.yaml --embeddings data/embeddings --state data/appearance --out reports/appearance
    deps:
      - stages/appearance.py
      - data/embeddings
      - ise/__init__.py
      - ise/action
      - ise/constants.py
      - ise/deps.py
      - ise/jsonl.py
      - ise/data/__init__.py
      - ise/data/embeddings.py
      - ise/data/index.py
      - ise/data/shards.py
      - ise/distances.py
      - ise/encoders
      - ise/envs
      - ise/eval/__init__.py
      - ise/eval/appearance.py
      - ise/eval/metrics.py
      - ise/eval/paper.py
      - ise/eval/report.py
      - ise/eval/tables.py
      - ise/params.py
      - ise/planning/__init__.py
      - ise/planning/retrieval.py
      - ise/planning/step.py
      - ise/stats.py
      - ise/tracking.py
    params:
      - appearance
      - encode.encoder
      - encode.weights
      - evaluate.tau
    outs:
      # persist: finished scenes survive an interruption (the stage resumes from them)
      - data/appearance:
          persist: true
      - reports/appearance/appendix.md:
          cache: false
    metrics:
      - reports/appearance/summary.json:
          cache: false
  train:
    cmd: python stages/train.py --params params.yaml --raw data/raw --embeddings data/embeddings --out data/models --metrics reports/train/metrics.json
    deps:
      - stages/train.py
      - data/raw
      - data/embeddings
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
      # persist: an interrupted run resumes from data/models/video/last.ckpt
      - data/models:
          persist: true
    metrics:
      - reports/train/metrics.json:
          cache: false
  conditioning:
    cmd: python stages/conditioning.py --params params.yaml --models data/models --embeddings data/embeddings --raw data/raw --train-metrics reports/train/metrics.json --out reports/conditioning
    deps:
      - ise/distances.py
      - stages/conditioning.py
      - data/models
      - data/embeddings
      - data/raw
      - reports/train/metrics.json
      - ise/__init__.py
      - ise/eval/__init__.py
      - ise/eval/conditioning.py
      - ise/action
      - ise/planning
      - ise/models
      - ise/envs
      - ise/data
      - ise/encoders
      - ise/params.py
      - ise/tracking.py
      - ise/constants.py
    params:
      - conditioning
      - action
      - encode.weights
      - evaluate.sampling_steps
      - evaluate.solver
      - evaluate.timestep_spacing
      - evaluate.guidance_scale
      - evaluate.guidance_steps
      - evaluate.layout_distance
    outs:
      - reports/conditioning/records.jsonl:
          cache: false
    metrics:
      - reports/conditioning/summary.json:
          cache: false
  baselines:
    cmd: python stages/baselines.py --params params.yaml --raw data/raw --embeddings data/embeddings --out data/baselines --metrics reports/baselines/metrics.json
    deps:
      - stages/baselines.py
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
      - encode.n_frames
    outs:
      # persist: a finished (algo, task) with unchanged inputs is kept, so an interrupted run resumes
      - data/baselines:
          persist: true
    metrics:
      - reports/baselines/metrics.json:
          cache: false
  evaluate:
    # --memo: plans and executions shared with the sweep points (ise/planning/memo.py): not an output,
    # as a hit gives what the computation would (tested); keyed by the model, params, code and CPU
    cmd: python stages/evaluate.py --params params.yaml --models data/models --embeddings data/embeddings --raw data/raw --baselines data/baselines --state data/eval --memo data/memo --out reports/eval
    deps:
      - ise/deps.py
      - ise/jsonl.py
      - ise/distances.py
      - ise/stats.py
      - stages/evaluate.py
      - data/models
      - data/embeddings
      - data/raw
      - data/baselines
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
      # the retrieval encoder's weights (encode.encoder other than the offline pixels)
      - encode.weights
    outs:
      # persist: finished trials survive an interruption and are not rerun
      - data/eval:
          persist: true
      - reports/eval:
          cache: false
  sweep_retrieval_rejection:
    # one stage per point: adding a value to sweeps.axes.<axis>.values runs that point only;
    # the point equal to the evaluate section copies the evaluate stage's trials (data/eval)
    matrix:
      point: ${sweeps.axes.retrieval_rejection.values}
    cmd: python stages/sweep.py --params params.yaml --axis retrieval_rejection --point ${item.point} --models data/models --embeddings data/embeddings --raw data/raw --baselines data/baselines --eval-state data/eval --state data/sweeps/retrieval_rejection/${item.point} --memo data/memo --out reports/sweeps/retrieval_rejection/${item.point}
    deps: &sweep_deps
      - stages/sweep.py
      - data/models
      - data/embeddings
      - data/raw
      - data/baselines
      - data/eval
      - ise/__init__.py
      - ise/baselines
      - ise/constants.py
      - ise/data
      - ise/deps.py
      - ise/jsonl.py
      - ise/distances.py
      - ise/encoders
      - ise/envs
      - ise/eval
      - ise/action
      - ise/models
      - ise/params.py
      - ise/planning
      - ise/stats.py
      - ise/tracking.py
    params:
      - evaluate
      - action
      - encode.weights
      - sweeps.n_trials
      - sweeps.tasks
      - sweeps.gif_trials
      - sweeps.mlflow_experiment
      - sweeps.axes.retrieval_rejection.key
    outs:
      - data/sweeps/retrieval_rejection/${item.point}:
          persist: true
      - reports/sweeps/retrieval_rejection/${item.point}:
          cache: false
  sweep_distance:
    matrix:
      point: ${sweeps.axes.distance.values}
    cmd: python stages/sweep.py --params params.yaml --axis distance --point ${item.point} --models data/models --embeddings data/embeddings --raw data/raw --baselines data/baselines --eval-state data/eval --state data/sweeps/distance/${item.point} --memo data/memo --out reports/sweeps/distance/${item.point}
    deps: *sweep_deps
    params:
      - evaluate
      - action
      - encode.weights
      - sweeps.n_trials
      - sweeps.tasks
      - sweeps.gif_trials
      - sweeps.mlflow_experiment
      - sweeps.axes.distance.key
      - sweeps.axes.distance.variant
    outs:
      - data/sweeps/distance/${item.point}:
          persist: true
      - reports/sweeps/distance/${item.point}:
          cache: false
  sweep_n_candidates:
    matrix:
      point: ${sweeps.axes.n_candidates.values}
    cmd: python stages/sweep.py --params params.yaml --axis n_candidates --point ${item.point} --models data/models --embeddings data/embeddings --raw data/raw --baselines data/baselines --eval-state data/eval --state data/sweeps/n_candidates/${item.point} --memo data/memo --out reports/sweeps/n_candidates/${item.point}
    deps: *sweep_deps
    params:
      - evaluate
      - action
      - encode.weights
      - sweeps.n_trials
      - sweeps.tasks
      - sweeps.gif_trials
      - sweeps.mlflow_experiment
      - sweeps.axes.n_candidates.key
      - sweeps.axes.n_candidates.variant
    outs:
      - data/sweeps/n_candidates/${item.point}:
          persist: true
      - reports/sweeps/n_candidates/${item.point}:
          cache: false
  sweep_attract:
    matrix:
      point: ${sweeps.axes.attract.values}
    cmd: python stages/sweep.py --params params.yaml --axis attract --point ${item.point} --models data/models --embeddings data/embeddings --raw data/raw --baselines data/baselines --eval-state data/eval --state data/sweeps/attract/${item.point} --memo data/memo --out reports/sweeps/attract/${item.point}
    deps: *sweep_deps
    params:
      - evaluate
      - action
      - encode.weights
      - sweeps.n_trials
      - sweeps.tasks
      - sweeps.gif_trials
      - sweeps.mlflow_experiment
      - sweeps.axes.attract.key
    outs:
      - data/sweeps/attract/${item.point}:
          persist: true
      - reports/sweeps/attract/${item.point}:
          cache: false
  report:
    cmd: python stages/report.py --params params.yaml --eval reports/eval --calibration reports/calibration/summary.json --conditioning reports/conditioning/summary.json --sweeps reports/sweeps --appearance reports/appearance/summary.json --figures reports/figures --out reports/tables
    deps:
      - reports/sweeps
      - reports/appearance/summary.json
      - reports/conditioning/summary.json
      - ise/distances.py
      - ise/stats.py
      - stages/report.py
      - reports/eval
      - reports/calibration/summary.json
      - ise/__init__.py
      - ise/eval
      - ise/envs
      - ise/plots.py
      - ise/params.py
      - ise/tracking.py
      - ise/constants.py
    params:
      - report
      - sweeps
      - evaluate.tasks
      - data_scale.variants
      - data_scale.label
    outs:
      - reports/tables:
          cache: false
    plots:
      - reports/figures/ablations.png:
          cache: false
