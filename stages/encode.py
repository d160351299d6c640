"""DVC stage `encode`: video features, per-task PCA, canonical embeddings and retrieval quality.

Usage: python stages/encode.py --params params.yaml --raw data/raw --out data/embeddings \
           --report reports/encode/retrieval.json

Writes `<out>/<encoder>/<task>.npz` and the retrieval report (per task: retrieval_error and
random_error for the continuous tasks, exact_match and random_match for the discrete ones, at
`encode.tau` and over `encode.tau_sweep`), logged to MLflow too.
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

log = logging.getLogger("encode")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--out", default="data/embeddings")
    parser.add_argument("--report", default="reports/encode/retrieval.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()  # a kill ends this stage's MLflow runs KILLED, not RUNNING
    p = load_section(args.params, "encode")
    log.info("params: %s", p.model_dump())
    encoder = make_encoder(p.encoder, weights=p.weights, device=p.device, batch_size=p.batch_size,
                           allow_download=p.allow_download)
    report, timing = encode_tasks(p, encoder, Path(args.raw), Path(args.out), list(p.tasks))
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
    with start_run(p.mlflow_experiment, run_name=f"encode-{p.encoder}", params={"encode": p.model_dump()}):
        keep = ("retrieval_error", "random_error", "exact_match", "random_match", "nearest")
        log_metrics_flat({t: {k: v for k, v in r.items() if k in keep} for t, r in report.items()})
        log_metrics_flat({"seconds": timing})
        import mlflow

        mlflow.log_artifact(args.report)
    log.info("wrote %s", args.report)


if __name__ == "__main__":
    main()
