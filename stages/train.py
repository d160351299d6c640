"""DVC stage `train`: the shared planner / identification video diffusion model and its upsampler.

Usage: python stages/train.py --params params.yaml --raw data/raw --embeddings data/embeddings \
           --out data/models --metrics reports/train/metrics.json

Writes `<out>/video/last.ckpt` (EMA weights inside), `<out>/upsampler/last.ckpt` and the metrics
(train/loss, val/loss, samples_per_s, plan_psnr_cond vs plan_psnr_null on held-out objects). Logs to
MLflow; an interrupted run resumes from `<out>/video/last.ckpt` into the same MLflow run.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

from ise.models.presets import resolve_train_params
from ise.params import load_section
from ise.train import train_all
from ise.tracking import stop_on_sigterm

log = logging.getLogger("train")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--out", default="data/models")
    parser.add_argument("--metrics", default="reports/train/metrics.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()  # a kill ends this stage's MLflow runs KILLED, not RUNNING
    p = resolve_train_params(load_section(args.params, "train"))
    log.info("params (preset resolved): %s", p.model_dump())
    t0 = time.perf_counter()
    metrics = train_all(p, Path(args.raw), Path(args.embeddings) / p.encoder, Path(args.out))
    if metrics is None:  # a DDP worker process (rank > 0): rank 0 writes the metrics
        return
    metrics["stage_seconds"] = round(time.perf_counter() - t0, 1)
    Path(args.metrics).parent.mkdir(parents=True, exist_ok=True)
    Path(args.metrics).write_text(json.dumps(metrics, indent=1, sort_keys=True) + "\n")
    log.info("plan PSNR conditioned %.3f ± %.3f vs null %.3f ± %.3f dB; wrote %s", metrics["plan_psnr_cond"],
             metrics["plan_psnr_cond_sem"], metrics["plan_psnr_null"], metrics["plan_psnr_null_sem"], args.metrics)


if __name__ == "__main__":
    main()
