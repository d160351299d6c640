"""DVC stage `conditioning`: does the trained planner use the state embedding, on unseen layouts?

Usage: python stages/conditioning.py --params params.yaml --models data/models --embeddings data/embeddings \
           --train-metrics reports/train/metrics.json --out reports/conditioning

Per task, `conditioning.n_objects` fresh layouts, each planned (with `evaluate`'s sampler) with the
null, the object's own and a same-θ training object's embedding (`ise/eval/conditioning.py`), decoded and executed. Writes
`<out>/summary.json` (per task and condition: success and guess error with s.e., paired differences
to null; beside them train's per-task val/loss gaps) and `<out>/records.jsonl` (one line per object),
and logs both to an MLflow run.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from pathlib import Path

from ise.eval.conditioning import CONDITIONS, measure
from ise.params import load_section
from ise.tracking import log_metrics_flat, start_run, stop_on_sigterm

log = logging.getLogger("conditioning")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--train-metrics", default="reports/train/metrics.json")
    parser.add_argument("--out", default="reports/conditioning")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()  # a kill ends this stage's MLflow runs KILLED, not RUNNING
    p = load_section(args.params, "conditioning")
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    ev = load_section(args.params, "evaluate")
    sampler = ev.sampler()  # plan and match layouts as `evaluate` does
    log.info("params: %s; sampler %s; layout distance %s", p.model_dump(), sampler, ev.layout_distance)
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights}
    t0 = time.perf_counter()
    result = measure(list(p.tasks), paths, action, p.n_objects, p.seed_start, p.workers, p.upsample,
                     p.guidance_scale, p.cross, sampler=sampler, layout_distance=ev.layout_distance)
    seconds = round(time.perf_counter() - t0, 1)
    metrics_file = Path(args.train_metrics)
    val = json.loads(metrics_file.read_text()).get("val_per_task", {}) if metrics_file.exists() else {}
    summary = {task: {**r["summary"], "val": val.get(task)} for task, r in result.items()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({"tasks": summary, "seconds": seconds, "params": p.model_dump(),
                                                  "sampler": sampler, "layout_distance": ev.layout_distance},
                                                 indent=1, sort_keys=True, default=str) + "\n")
    with (out / "records.jsonl").open("w") as f:
        for task, r in result.items():
            for rec in r["records"]:
                f.write(json.dumps(rec, sort_keys=True, default=str) + "\n")
    for task, s in summary.items():
        err = "guess_abs_error" if s["continuous"] else "guess_wrong"
        log.info("%s: success null %s / own %s / cross %s; %s null %s / own %s / cross %s", task,
                 *(_fmt(s[c]["success"]) for c in CONDITIONS), err, *(_fmt(s[c][err]) for c in CONDITIONS))
    with start_run(p.mlflow_experiment, run_name="conditioning",
                   params={"conditioning": p.model_dump(), "sampler": sampler}):
        log_metrics_flat({t: {c: {k: v for k, v in s[c].items() if isinstance(v, (int, float))} for c in CONDITIONS}
                          for t, s in summary.items()})
        import mlflow

        mlflow.log_artifact(str(out / "summary.json"))
        mlflow.log_artifact(str(out / "records.jsonl"))
    log.info("wrote %s (%.0f s)", out / "summary.json", seconds)


def _fmt(x) -> str:
    return "–" if x is None else f"{x:.3f}"


if __name__ == "__main__":
    main()
