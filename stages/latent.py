"""DVC stage `latent` (experiments/latent/dvc.yaml): the latent-context baselines on Table 1's trials.

Usage: python stages/latent.py --params params.yaml --models data/models --embeddings data/embeddings \
           --raw data/raw --baselines data/latent/baselines --ours reports/eval --memo data/memo \
           --state data/latent/eval --out reports/latent

The evaluate stage's trials (`ise.eval.run`) of `latent.variants` (HiP-MDP-AC, PEARL-AC: their policies
pick each guess; HiP-MDP-ISE, PEARL-ISE: ours with their latent in place of retrieval) at
`latent.n_trials` per task, on Table 1's seeds and θ, with the default pipeline's model and database and
the policies the pipeline's `latent_baselines` stage trained (`--baselines`); every other setting as the
`evaluate` section says. Writes `<out>/eval/<variant>/<task>.json` as the evaluate stage does, and
`<out>/summary.json`: the appendix table (`ise.eval.report.latent_context_summary`) beside the evaluate
stage's ours (`--ours`), paired by seed. MLflow runs in `latent.mlflow_experiment` (tagged `sweep` =
latent). Resumable as evaluate (`--state`, persist); plans shared with the other runs through `--memo`.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
from pathlib import Path

from ise.eval.report import latent_context_summary, load_results
from ise.eval.run import evaluate_variants
from ise.params import load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("latent")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--baselines", default="data/latent/baselines", help="the pipeline's -AC policies")
    parser.add_argument("--ours", default="reports/eval", help="the evaluate stage's records (ours, Table 1's trials)")
    parser.add_argument("--memo", default=None, help="plan and execution memo shared with other runs (ise.planning.memo)")
    parser.add_argument("--state", default="data/latent/eval")
    parser.add_argument("--out", default="reports/latent")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    lat = load_section(args.params, "latent")
    evaluate = load_section(args.params, "evaluate")
    tasks = list(evaluate.tasks)
    ours, missing = load_results(Path(args.ours), ["ours"], tasks)
    if missing:  # checked first: the table pairs every row with ours, so trials without it are refused
        raise SystemExit(f"{args.ours} lacks {', '.join(missing)}: the trials of ours these rows pair with. Run "
                         "the default pipeline first (`dvc repro evaluate`) with ours in evaluate.variants")
    short = [t for t in tasks if ours["ours"][t]["n_trials"] < lat.n_trials]
    if short:
        raise SystemExit(f"{args.ours}: ours has fewer than latent.n_trials = {lat.n_trials} trials on "
                         f"{', '.join(short)}: raise evaluate.n_trials_by_variant.ours or lower latent.n_trials")
    p = evaluate.model_copy(update={
        "variants": list(lat.variants), "n_trials": lat.n_trials, "n_trials_by_variant": {},
        "gif_trials": lat.gif_trials, "mlflow_experiment": lat.mlflow_experiment})
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    log.info("latent-context baselines: %s on %s at T = %d (evaluate params otherwise)", lat.variants, tasks,
             lat.n_trials)
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "baselines": args.baselines, "memo": args.memo}
    out = Path(args.out)
    evaluate_variants(p, action, paths, Path(args.state), out / "eval", {"sweep": "latent"})
    results, _ = load_results(out / "eval", lat.variants, tasks)
    summary = latent_context_summary({**results, **ours}, tasks)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    log.info("normalised replans (ours = 1): %s", {v: round(x, 2) for v, x in summary["normalised"].items()})
    log.info("wrote %s", out / "summary.json")


if __name__ == "__main__":
    main()
