"""DVC stage `power` (experiments/power/dvc.yaml): Table 1's pairs again at a larger T, on fresh seeds.

Usage: python stages/power.py --params params.yaml --models data/models --embeddings data/embeddings \
           --raw data/raw --baselines data/baselines --table1 reports/eval --memo data/memo \
           --state data/power/eval --out reports/power

The evaluate stage's trials (`ise.eval.run`) of `power.variants` on `power.tasks` at `power.n_trials` per
task, trial i on seed `power.seed_start + i` (its θ drawn from it as Table 1's are; disjoint from Table 1's
seeds), with the default pipeline's model and database and every other `evaluate` setting. Writes
`<out>/eval/<variant>/<task>.json` as the evaluate stage does, and `<out>/summary.json`
(`ise.eval.report.power_summary`): the cells, the paired differences `power.pairs`, and beside each the
same pair on Table 1's trials (`--table1`, where they exist). MLflow runs in `power.mlflow_experiment`
(tagged `sweep` = power). Resumable as evaluate (`--state`, persist: finished trials are kept); plans
shared with the other runs through `--memo`.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
from pathlib import Path

from ise.eval.report import load_results, power_summary
from ise.eval.run import evaluate_variants
from ise.params import load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("power")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--baselines", default="data/baselines", help="the policies, should a pair name bc or cql")
    parser.add_argument("--table1", default="reports/eval", help="the evaluate stage's records (Table 1's trials)")
    parser.add_argument("--memo", default=None, help="plan and execution memo shared with other runs (ise.planning.memo)")
    parser.add_argument("--state", default="data/power/eval")
    parser.add_argument("--out", default="reports/power")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    pw = load_section(args.params, "power")
    evaluate = load_section(args.params, "evaluate")
    p = evaluate.model_copy(update={
        "variants": list(pw.variants), "tasks": list(pw.tasks), "n_trials": pw.n_trials, "n_trials_by_variant": {},
        "seed_start": pw.seed_start, "gif_trials": pw.gif_trials, "mlflow_experiment": pw.mlflow_experiment})
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    log.info("power: %s on %s at T = %d from seed %d (evaluate params otherwise)", pw.variants, pw.tasks,
             pw.n_trials, pw.seed_start)
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "baselines": args.baselines, "memo": args.memo}
    out = Path(args.out)
    evaluate_variants(p, action, paths, Path(args.state), out / "eval", {"sweep": "power"})
    results, _ = load_results(out / "eval", pw.variants, pw.tasks)
    table1, _ = load_results(Path(args.table1), pw.variants, pw.tasks)
    summary = power_summary(results, pw.variants, pw.tasks, pw.pairs, pw.seed_start, table1)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    for name, per_task in summary["pairs"].items():
        log.info("%s: %s", name, {t: f"{d['mean']:+.2f} ± {d['sem']:.2f}" for t, d in per_task.items()})
    log.info("wrote %s", out / "summary.json")


if __name__ == "__main__":
    main()
