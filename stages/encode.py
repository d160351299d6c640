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
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ise.data.embeddings import build_task_embeddings, save_embeddings
from ise.data.index import load_frames, read_index
from ise.encoders import make_encoder, subsample_indices
from ise.envs.spec import get_spec
from ise.eval.metrics import retrieval_quality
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
    index = read_index(Path(args.raw) / "index.parquet")
    taus = sorted({p.tau, *p.tau_sweep})
    report, timing = {}, {}
    for task in p.tasks:
        t0 = time.perf_counter()
        rows = index[index["task"] == task].reset_index(drop=True)
        if rows.empty:
            raise ValueError(f"task {task} has no episodes in {args.raw}/index.parquet: collect it first")
        frames = load_frames(rows, Path(args.raw))
        feats = []
        for start in tqdm(range(0, len(rows), 64), desc=f"encode {task}", leave=False):
            keys = rows["key"].iloc[start : start + 64]
            videos = np.stack([frames[k][subsample_indices(len(frames[k]), p.n_frames)] for k in keys])
            feats.append(encoder.encode(videos))
        emb = build_task_embeddings(rows, np.concatenate(feats), p.pca_dim, encoder.distance)
        save_embeddings(Path(args.out) / p.encoder / f"{task}.npz", emb)
        continuous = get_spec(task).continuous
        if not ((emb["split"] != "train") & ~emb["success"]).any():
            # a small collection (or a data-scale subset) can leave no held-out failure to query with:
            # the embeddings stand, the retrieval measurement does not
            log.warning("%s: no failed interaction of a val / test object to query with: retrieval quality not "
                        "measured (collect more layouts or failures)", task)
            report[task] = {"n_queries": 0, "encoder": p.encoder, "n_objects": int(len(emb["object_ids"])),
                            "note": "no held-out failure to query with"}
            timing[task] = round(time.perf_counter() - t0, 2)
            continue
        q = retrieval_quality(emb, taus, continuous)
        head = q["by_tau"][f"{p.tau:g}"]["expected"]
        names = ("retrieval_error", "random_error") if continuous else ("exact_match", "random_match")
        report[task] = {names[0]: head, names[1]: q["random"], "nearest": q["nearest"], "tau": p.tau,
                        "by_tau": q["by_tau"], "n_queries": q["n_queries"], "n_database": q["n_database"],
                        "distance": q["distance"], "encoder": p.encoder, "feature_dim": int(emb["raw"].shape[1]),
                        "n_objects": int(len(emb["object_ids"]))}
        timing[task] = round(time.perf_counter() - t0, 2)
        log.info("%s: %s %.4f vs random %.4f (nearest %.4f; %d queries, %.1f s)", task, names[0], head,
                 q["random"], q["nearest"], q["n_queries"], timing[task])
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
