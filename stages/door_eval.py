"""DVC stage `door_eval` (experiments/door/dvc.yaml): replanning once after an initial failure, on the door.

Usage: python stages/door_eval.py --params params.yaml --models data/door/models --embeddings data/door/embeddings \
           --raw data/door/raw --calibration data/door/calibration.json --state data/door/eval --out reports/door/eval

The paper's real-robot protocol (§5.6), simulated: the door's joint model (`door_train`) plans on
fresh door scenes (seeds `door.seed_start` + i, push or pull drawn per seed), Gaussian noise of σ =
`door.first_frame_noise` on the first frame each candidate is conditioned on. Table 1's trial loop
(``ise.eval.run``) at M = 2 with the evaluate section's other settings: attempt 0 is the shared
null-embedding plan; on the scenes where it failed, attempt 1 is ours (retrieval over the door's
training videos, `door.n_candidates` candidates, rejection) or the naive planner (``avdc``: the null
embedding again, one candidate). Trials are added by seed until `door.min_initial_failures` scenes
failed at attempt 0 (a rule that reads only the shared attempt 0, so it favours neither method), up to
`door.max_trials`. Decoding uses the door's Action Module constants (`--calibration`, door_action).

Writes `<out>/<variant>/open_door.json`, `<out>/summary.json` as the evaluate stage does and
`reports/door/summary.json` (:func:`ise.eval.door.door_summary`; the report stage's appendix key `door`
reads it). MLflow: experiment `door.mlflow_experiment`, runs tagged `sweep` = door, GIFs of the first
`door.gif_trials` trials. Resumable (`--state`, persist).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
from pathlib import Path

from ise.eval.door import METHODS, door_summary, initial_failures
from ise.eval.run import evaluate_variants
from ise.eval.tables import door_markdown
from ise.params import load_section
from ise.tracking import stop_on_sigterm

TASK = "open_door"

log = logging.getLogger("door_eval")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/door/models")
    parser.add_argument("--embeddings", default="data/door/embeddings")
    parser.add_argument("--raw", default="data/door/raw")
    parser.add_argument("--calibration", default="data/door/calibration.json")
    parser.add_argument("--state", default="data/door/eval")
    parser.add_argument("--out", default="reports/door/eval")
    parser.add_argument("--summary", default="reports/door/summary.json")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    door = load_section(args.params, "door")
    if not Path(args.calibration).exists():
        raise FileNotFoundError(f"{args.calibration} is missing: run `dvc repro experiments/door/dvc.yaml` "
                                "(its door_action stage fits the door's Action Module)")
    variants = list(METHODS.values())
    p = load_section(args.params, "evaluate").model_copy(update={
        "tasks": [TASK], "variants": variants, "n_trials_by_variant": {}, "max_attempts": 2,
        "seed_start": door.seed_start, "n_candidates": door.n_candidates, "first_frame_noise": door.first_frame_noise,
        "gif_trials": door.gif_trials, "mlflow_experiment": door.mlflow_experiment})
    action = load_section(args.params, "action")
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": None,
             "calibration": args.calibration}
    out = Path(args.out)
    n = door.n_trials
    while True:
        p = p.model_copy(update={"n_trials": n})
        log.info("door: %d scenes, ours (n = %d) and the naive planner, first-frame noise σ = %g", n,
                 door.n_candidates, door.first_frame_noise)
        evaluate_variants(p, action, paths, Path(args.state), out, {"sweep": "door", "point": "eval"})
        summaries = {v: json.loads((out / v / f"{TASK}.json").read_text()) for v in variants}
        k = len(initial_failures(summaries["ours"]))
        if k >= door.min_initial_failures or n >= door.max_trials:
            break
        rate = max(k / n, 0.05)  # attempt 0's failure rate so far
        n = min(door.max_trials, n + math.ceil((door.min_initial_failures - k) / rate))
        log.info("door: %d of the scenes failed at attempt 0 (%d wanted): adding trials up to %d", k,
                 door.min_initial_failures, n)
    if k < door.min_initial_failures:
        log.warning("door: only %d initial failures in %d scenes (door.min_initial_failures %d): raise "
                    "door.max_trials for more", k, n, door.min_initial_failures)
    table = door_summary(summaries, door.first_frame_noise)
    Path(args.summary).parent.mkdir(parents=True, exist_ok=True)
    Path(args.summary).write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    log.info("door:\n%s", door_markdown(table))
    log.info("wrote %s", args.summary)


if __name__ == "__main__":
    main()
