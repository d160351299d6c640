"""DVC stage `appearance_replans` (experiments/appearance/dvc.yaml): replanning on an unseen object appearance.

Usage: python stages/appearance_replans.py --params params.yaml --models data/models \
           --embeddings data/embeddings --raw data/raw --seen reports/eval --memo data/memo \
           --state data/appearance_replans --out reports/appearance_replans

The paper measures an unseen appearance by retrieval only (the `appearance` stage); this asks whether
the planner survives it too (issue 23 part 3). The evaluate stage's trial loop (`ise.eval.run`) runs
`appearance_replans.variants` on Table 1's trials 0 … T − 1 (`evaluate.seed_start` + i, the same θ)
with `evaluate.appearance` = `appearance_replans.appearance` (the task object recoloured per scene, no
material: a look no training video has; dynamics unchanged) and every other evaluate setting as it is:
the same model, retrieval database (default appearance) and Action Module. Beside them `--seen`, the
evaluate stage's per-(variant, task) records of the same variants on the default appearance (Table 1's
trials), paired by seed: unseen − seen per variant and task, and avdc − ours on each appearance.

Writes `<out>/eval/<variant>/<task>.json` and `<out>/eval/summary.json` as the evaluate stage does, and
`<out>/summary.json` (:func:`ise.eval.report.appearance_replans_summary`; the report stage's appendix
reads it where it exists). MLflow: runs in `appearance_replans.mlflow_experiment`, tagged `sweep` =
appearance and `point` = the appearance, a child run per trial. Resumable as evaluate (`--state`, persist).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
from pathlib import Path

from ise.eval.report import appearance_replans_summary, load_results
from ise.eval.run import evaluate_variants
from ise.params import load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("appearance_replans")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--seen", default="reports/eval", help="the evaluate stage's records (default appearance)")
    parser.add_argument("--memo", default=None, help="plan and execution memo shared with other runs (ise.planning.memo)")
    parser.add_argument("--state", default="data/appearance_replans")
    parser.add_argument("--out", default="reports/appearance_replans")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    ar = load_section(args.params, "appearance_replans")
    evaluate = load_section(args.params, "evaluate")
    tasks = list(ar.tasks or evaluate.tasks)
    p = evaluate.model_copy(update={
        "variants": list(ar.variants), "tasks": tasks, "appearance": ar.appearance, "n_trials": ar.n_trials,
        "n_trials_by_variant": {}, "gif_trials": ar.gif_trials, "mlflow_experiment": ar.mlflow_experiment})
    seen, missing = load_results(Path(args.seen), ar.variants, tasks)
    if missing:  # checked first: the comparison is the point, so an hour of trials without it is refused
        raise SystemExit(f"{args.seen} lacks {', '.join(missing)}: the default-appearance trials these pair with. "
                         f"Run the evaluate stage first (`dvc repro evaluate`) with {', '.join(ar.variants)} in "
                         "evaluate.variants")
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    log.info("appearance %s: %s on %s at T = %d (evaluate params otherwise)", ar.appearance, ar.variants, tasks,
             ar.n_trials)
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "memo": args.memo}
    out = Path(args.out)
    evaluate_variants(p, action, paths, Path(args.state), out / "eval", {"sweep": "appearance", "point": ar.appearance})
    unseen, _ = load_results(out / "eval", ar.variants, tasks)
    summary = appearance_replans_summary(unseen, seen, ar.variants, tasks, ar.appearance)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    for v in ar.variants:
        log.info("%s unseen − seen replans: %s", v, {t: f"{d['mean']:+.2f} ± {d['sem']:.2f}"
                                                    for t, d in summary[v]["unseen_minus_seen"].items()})
    log.info("wrote %s", out / "summary.json")


if __name__ == "__main__":
    main()
