"""DVC stage `door_encode` (experiments/door/dvc.yaml): the door's video embeddings, as the encode stage's.

Usage: python stages/door_encode.py --params params.yaml --raw data/door/raw --out data/door/embeddings \
           --report reports/door/retrieval.json

The `encode` section's encoder, frames and PCA (``ise.eval.encode.encode_tasks``) on the door's
videos (door_collect): `<out>/<encoder>/open_door.npz`, from which the joint model (door_train) takes
the door's state vectors and the door's evaluation (door_eval) retrieves. The PCA is fitted on the 20
training videos, fewer than `encode.pca_dim` components: the rest are zero, so the door's state vectors
have the suite's size. The report: exact match of retrieval from the held-out layouts' failures (split
test) against random, logged to MLflow (`door.mlflow_experiment`).
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from ise.encoders import make_encoder
from ise.eval.encode import encode_tasks
from ise.params import load_section
from ise.tracking import log_metrics_flat, start_run, stop_on_sigterm

TASK = "open_door"

log = logging.getLogger("door_encode")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/door/raw")
    parser.add_argument("--out", default="data/door/embeddings")
    parser.add_argument("--report", default="reports/door/retrieval.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    p = load_section(args.params, "encode")
    door = load_section(args.params, "door")
    encoder = make_encoder(p.encoder, weights=p.weights, device=p.device, batch_size=p.batch_size,
                           allow_download=p.allow_download)
    report, timing = encode_tasks(p, encoder, Path(args.raw), Path(args.out), [TASK])
    report[TASK]["seconds"] = timing[TASK]
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
    with start_run(door.mlflow_experiment, run_name=f"door: encode-{p.encoder}", params={"encode": p.model_dump()}):
        log_metrics_flat({TASK: {k: v for k, v in report[TASK].items() if k in ("exact_match", "random_match", "nearest")}})
    log.info("wrote %s", args.report)


if __name__ == "__main__":
    main()
