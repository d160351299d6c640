"""DVC stage `baselines`: BC and CQL (d3rlpy) on the single-step attempts of every task (paper §5.3).

Usage: python stages/baselines.py --params params.yaml --raw data/raw --embeddings data/embeddings \
           --out data/baselines --metrics reports/baselines/metrics.json

Per `baselines.algos` × `baselines.tasks`: a d3rlpy policy trained on every attempt of the training
objects (observation: the first frame's feature and the latest failed interaction's PCA feature;
action: the guess; reward: success), saved to `<out>/<algo>/<task>/` (model.d3, obs.npz, meta.json)
and logged as an MLflow run. Writes the metrics (per algo and task: transitions, seconds, the guess's
error or accuracy on held-out objects beside a constant guess) and the stage's seconds. A finished
(algo, task) with unchanged inputs is kept, so an interrupted run resumes. Pairs train
`baselines.workers` at a time, in processes of one torch thread each.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from ise.baselines.train import train_all, write_metrics
from ise.params import load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("baselines")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--out", default="data/baselines")
    parser.add_argument("--metrics", default="reports/baselines/metrics.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()  # a kill stops the stage cleanly (each pair's MLflow run is written when it is trained)
    p = load_section(args.params, "baselines")
    n_frames = load_section(args.params, "encode").n_frames  # F of the video features in the embeddings
    log.info("params: %s (encode.n_frames %d)", p.model_dump(), n_frames)
    t0 = time.perf_counter()
    metas = train_all(p, Path(args.raw), Path(args.embeddings), Path(args.out), n_frames)
    write_metrics(metas, args.metrics, time.perf_counter() - t0)


if __name__ == "__main__":
    main()
