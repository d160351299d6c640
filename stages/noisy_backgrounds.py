"""DVC stage `noisy_backgrounds` (experiments/noisy/dvc.yaml): replanning on noisy backgrounds, by rejection distance.

Usage: python stages/noisy_backgrounds.py --params params.yaml --models data/models --embeddings data/embeddings \
           --raw data/raw --memo data/memo --state data/noisy_backgrounds --out reports/noisy_backgrounds

The paper's appendix "noisy environments" (issue 24 part 1): do task-irrelevant pixels mislead the
Rejection Module, and does measuring the distance on the task object only fix it? The evaluate stage's
trial loop (`ise.eval.run`) runs Table 1's trials 0 … T − 1 (`evaluate.seed_start` + i, the same θ) of
`noisy_backgrounds.tasks` with `evaluate.background` = `noisy_backgrounds.background` (the table and
floor repainted per scene; the object, the arm and the dynamics unchanged), every other evaluate
setting as it is: one row per rejection distance of `noisy_backgrounds.distances` (`none`: ours without
rejection, `ours_no_rejection`; else `ours` with that `evaluate.reject_kernel`), and the variants of
`noisy_backgrounds.beside` (avdc) on the same scenes. A `dinov2` row without DINOv2 weights runs
nothing and says so (never replaced by another distance). Rows share plans and executions through the
memo (`--memo`): attempt 0 is the same for every row.

Writes `<out>/<row>/<variant>/<task>.json` and `<out>/<row>/summary.json` as the evaluate stage does,
and `<out>/summary.json` (:func:`ise.eval.report.noisy_backgrounds_summary`; the report stage's appendix
reads it where it exists). MLflow: runs in `noisy_backgrounds.mlflow_experiment`, tagged `sweep` =
noisy_backgrounds and `point` = the row, a child run per trial (GIFs for the first `gif_trials`).
Resumable as evaluate (`--state`, persist).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
from pathlib import Path

from ise.eval.report import load_results, noisy_backgrounds_summary
from ise.eval.run import evaluate_variants, rejection_weights_problem
from ise.params import load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("noisy_backgrounds")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--memo", default=None, help="plan and execution memo shared with other runs (ise.planning.memo)")
    parser.add_argument("--state", default="data/noisy_backgrounds")
    parser.add_argument("--out", default="reports/noisy_backgrounds")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    nb = load_section(args.params, "noisy_backgrounds")
    base = load_section(args.params, "evaluate").model_copy(update={
        "tasks": list(nb.tasks), "background": nb.background, "n_trials": nb.n_trials, "n_trials_by_variant": {},
        "gif_trials": nb.gif_trials, "mlflow_experiment": nb.mlflow_experiment})
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "memo": args.memo}
    out = Path(args.out)
    runs = [(d, "ours_no_rejection" if d == "none" else "ours", {} if d == "none" else {"reject_kernel": d})
            for d in nb.distances] + [(v, v, {}) for v in nb.beside]
    rows: dict = {}
    beside: dict = {}
    for row, name, update in runs:
        p = base.model_copy(update={"variants": [name], **update})
        problem = rejection_weights_problem(p)
        if problem:
            log.warning("noisy backgrounds: row %s runs nothing: %s", row, problem)
            rows[row] = problem
            continue
        log.info("noisy backgrounds (%s): row %s = %s%s on %s at T = %d", nb.background, row, name,
                 f" with reject_kernel {update['reject_kernel']}" if update else "", list(nb.tasks), nb.n_trials)
        evaluate_variants(p, action, paths, Path(args.state), out / row, {"sweep": "noisy_backgrounds", "point": row})
        results, _ = load_results(out / row, [name], nb.tasks)
        (rows if row in nb.distances else beside)[row] = results[name]
    summary = noisy_backgrounds_summary(rows, beside, nb.tasks, nb.background)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    for label, pairs in summary["masking"].items():
        log.info("%s: %s", label, {t: f"{d['mean']:+.2f} ± {d['sem']:.2f}" for t, d in pairs.items()})
    log.info("wrote %s", out / "summary.json")


if __name__ == "__main__":
    main()
