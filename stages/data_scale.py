"""DVC stage `data_scale` (experiments/data_scale/dvc.yaml): the data-scale ablation's evaluation.

Usage: python stages/data_scale.py --params params.yaml --models data/data_scale/models \
           --embeddings data/data_scale/embeddings --raw data/data_scale/raw \
           --baselines data/data_scale/baselines --state data/data_scale/eval --out reports/data_scale/eval

The evaluate stage's trials (`ise.eval.run`) of `data_scale.variants` at `data_scale.n_trials` per
task, on Table 1's seeds and θ, with the model, embeddings, retrieval database and policies trained on
the subset; the other settings as the `evaluate` section says. Writes `<out>/<variant>/<task>.json` and
`<out>/summary.json` as the evaluate stage does; MLflow runs in `data_scale.mlflow_experiment`, tagged
`sweep` = data_scale and `point` = `data_scale.label`. Resumable as evaluate (`--state`, persist).
"""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path

from ise.eval.run import evaluate_variants
from ise.params import load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("data_scale")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/data_scale/models")
    parser.add_argument("--embeddings", default="data/data_scale/embeddings")
    parser.add_argument("--raw", default="data/data_scale/raw")
    parser.add_argument("--baselines", default="data/data_scale/baselines")
    parser.add_argument("--state", default="data/data_scale/eval")
    parser.add_argument("--out", default="reports/data_scale/eval")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    ds = load_section(args.params, "data_scale")
    p = load_section(args.params, "evaluate").model_copy(update={
        "variants": ds.variants, "n_trials": ds.n_trials, "n_trials_by_variant": {},
        "mlflow_experiment": ds.mlflow_experiment})
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    log.info("data scale %s: %s at T = %d (evaluate params otherwise)", ds.label, ds.variants, ds.n_trials)
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "baselines": args.baselines}
    evaluate_variants(p, action, paths, Path(args.state), Path(args.out), {"sweep": "data_scale", "point": ds.label})


if __name__ == "__main__":
    main()
