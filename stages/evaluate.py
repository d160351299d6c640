"""DVC stage `evaluate`: closed-loop replanning trials per method variant and task (design §2, §5).

Usage: python stages/evaluate.py --params params.yaml --models data/models --embeddings data/embeddings \
           --raw data/raw --baselines data/baselines --state data/eval --out reports/eval

Writes `reports/eval/<variant>/<task>.json` (replans_mean, replans_sem, success_rate, n_trials,
unsolved, seconds_per_replan by component, success_within_k, per-trial replans, solved, seeds and time
to first success) and `reports/eval/summary.json` (with `calibration_check`: per task, whether the
committed action calibration was fitted on the videos of `--raw`, `ise.action.check_fitted_data`); logs an
MLflow parent run per (variant, task) with a child run per trial (GIFs for the first trials). Finished
trials are kept in `data/eval/<setting hash>/` (persist): an interrupted run resumes after the last
finished trial, and runs with other params (ablations) keep their own trials (`ise.eval.cache`: what
the setting hashed covers).
`evaluate.backend: ray` runs the trials as Ray tasks with the same results.
"""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path

from ise.eval.run import evaluate_variants
from ise.params import load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("evaluate")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--baselines", default="data/baselines")
    parser.add_argument("--state", default="data/eval")
    parser.add_argument("--out", default="reports/eval")
    parser.add_argument("--memo", default=None, help="plan and execution memo shared with the sweep points (ise.planning.memo)")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()  # a kill ends this stage's MLflow runs KILLED, not RUNNING
    p = load_section(args.params, "evaluate")
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    log.info("params: %s", p.model_dump())
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "baselines": args.baselines, "memo": args.memo}
    evaluate_variants(p, action, paths, Path(args.state), Path(args.out))


if __name__ == "__main__":
    main()
