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
import json
import logging
import os
import time
from pathlib import Path

from ise.action import check_fitted_data
from ise.data.index import read_index
from ise.eval.cache import policy_setting, state_dir, video_setting
from ise.eval.evaluate import evaluate_all
from ise.params import BASELINE_ALGOS, load_section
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
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()  # a kill ends this stage's MLflow runs KILLED, not RUNNING
    p = load_section(args.params, "evaluate")
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    log.info("params: %s", p.model_dump())
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "baselines": args.baselines}
    policies = [v for v in p.variants if v in BASELINE_ALGOS]  # bc / cql: no video model, their own setting
    plans = [v for v in p.variants if v not in policies]
    t0 = time.perf_counter()
    check = calibration_check(Path(args.raw))
    summaries = {}
    if plans:
        state = state_dir(Path(args.state), video_setting(p, action, Path(args.models), weights))
        summaries.update(evaluate_all(p.model_copy(update={"variants": plans}), action, paths, state, Path(args.out)))
    if policies:
        state = state_dir(Path(args.state), policy_setting(p, policies, Path(args.baselines)))
        summaries.update(evaluate_all(p.model_copy(update={"variants": policies}), action, paths, state, Path(args.out)))
    summaries = {v: summaries[v] for v in p.variants}
    brief = {v: {t: {k: s[k] for k in ("replans_mean", "replans_sem", "success_rate", "n_trials")}
                 for t, s in ts.items()} for v, ts in summaries.items()}
    out = {"results": brief, "calibration_check": check, "stage_seconds": round(time.perf_counter() - t0, 1)}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "summary.json").write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    log.info("wrote %s", Path(args.out) / "summary.json")


def calibration_check(raw: Path) -> dict[str, str]:
    """Was the committed action calibration fitted on this collection's videos? Per task "ok" or what
    differs (logged as a warning: the decoder then reads plans with constants fitted on other data)."""
    problems = check_fitted_data(read_index(raw / "index.parquet"))
    for task, problem in problems.items():
        if problem:
            log.warning("the action calibration of %s was not fitted on %s: %s; refit it with "
                        "`python benchmarks/action.py --fit` (then commit ise/action/calibration.json)", task, raw, problem)
    return {t: problem or "ok" for t, problem in problems.items()}


if __name__ == "__main__":
    main()
