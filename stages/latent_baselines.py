"""DVC stage `latent_baselines` (experiments/latent/dvc.yaml): the latent-context actor-critics.

Usage: python stages/latent_baselines.py --params params.yaml --raw data/raw --embeddings data/embeddings \
           --out data/latent/baselines --metrics reports/latent/baselines/metrics.json

The baselines stage's training (`ise.baselines.train.train_all`) of the -AC policies that
`latent.variants` need: PEARL-AC and HiP-MDP-AC (`ise/baselines/latent.py`; an -ISE variant needs its
-AC policy's latent), with the `baselines` section's settings, under `<out>/<algo>/<task>/`, an MLflow
run per pair in `baselines.mlflow_experiment`. Writes the metrics as the baselines stage does; a
finished (algo, task) with unchanged inputs is kept, so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from ise.baselines.train import train_all, write_metrics
from ise.params import load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("latent_baselines")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--out", default="data/latent/baselines")
    parser.add_argument("--metrics", default="reports/latent/baselines/metrics.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    p = load_section(args.params, "baselines").model_copy(update={"algos": load_section(args.params, "latent").algos})
    n_frames = load_section(args.params, "encode").n_frames  # F of the video features in the embeddings
    log.info("latent-context policies %s (baselines params otherwise: %s)", p.algos, p.model_dump())
    t0 = time.perf_counter()
    metas = train_all(p, Path(args.raw), Path(args.embeddings), Path(args.out), n_frames)
    write_metrics(metas, args.metrics, time.perf_counter() - t0)


if __name__ == "__main__":
    main()
