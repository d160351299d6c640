"""DVC stage `door_train` (experiments/door/dvc.yaml): the door's joint model, its videos beside the suite's.

Usage: python stages/door_train.py --params params.yaml --raw data/raw --embeddings data/embeddings \
           --door-raw data/door/raw --door-embeddings data/door/embeddings --out data/door/models \
           --metrics reports/door/train.json

The paper trains its real-robot planner on the door's 20 videos (10 successes, 10 failures) joined with
the suite's data, 40 % door and 60 % suite (§5.6). Here: the default model's `train` params (preset
resolved) with `open_door` added to `train.tasks` (its task token: ``ise.constants.task_index``),
`train.task_shares` = {open_door: `door.task_share`} (the suite's five split the rest equally) and
`door.train_steps` steps (null: the default's); the door's clips come from `--door-raw` /
`--door-embeddings` (the door pipeline's door_collect and door_encode). Everything else is the train
stage's (``ise.train.train_all``): resumable from `<out>/video/last.ckpt`, MLflow run in
`door.mlflow_experiment`, the upsampler on both sources, plan quality on the held-out objects of both
(the door's: its held-out layouts, split test).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

from ise.data.datamodule import Source
from ise.models.presets import resolve_train_params
from ise.params import load_section
from ise.tracking import stop_on_sigterm
from ise.train import train_all

TASK = "open_door"

log = logging.getLogger("door_train")


def door_train_params(params: Path):
    """The joint model's train params: the default model's with the door added (see the module docstring)."""
    base = resolve_train_params(load_section(params, "train"))
    door = load_section(params, "door")
    if TASK in base.tasks:
        raise ValueError(f"train.tasks already lists {TASK}: the door pipeline adds it itself; remove it")
    return base.model_copy(update={
        "tasks": [*base.tasks, TASK], "task_shares": {TASK: door.task_share},
        "max_steps": door.train_steps or base.max_steps, "mlflow_experiment": door.mlflow_experiment})


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--door-raw", default="data/door/raw")
    parser.add_argument("--door-embeddings", default="data/door/embeddings")
    parser.add_argument("--out", default="data/door/models")
    parser.add_argument("--metrics", default="reports/door/train.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    p = door_train_params(Path(args.params))
    log.info("joint model params: %s", p.model_dump())
    door = Source(Path(args.door_raw), Path(args.door_embeddings) / p.encoder, (TASK,))
    t0 = time.perf_counter()
    metrics = train_all(p, Path(args.raw), Path(args.embeddings) / p.encoder, Path(args.out), extra=(door,))
    if metrics is None:  # a DDP worker process
        return
    metrics["stage_seconds"] = round(time.perf_counter() - t0, 1)
    Path(args.metrics).parent.mkdir(parents=True, exist_ok=True)
    Path(args.metrics).write_text(json.dumps(metrics, indent=1, sort_keys=True, default=str) + "\n")
    door_q = metrics["plan_quality"]["per_task"].get(TASK, {})
    log.info("plan PSNR conditioned %.3f vs null %.3f dB (door: %s); wrote %s", metrics["plan_psnr_cond"],
             metrics["plan_psnr_null"], {k: round(v, 3) for k, v in door_q.items() if isinstance(v, float)},
             args.metrics)


if __name__ == "__main__":
    main()
