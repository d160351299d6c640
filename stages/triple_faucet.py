"""DVC stage `triple_faucet` (experiments/triple_faucet/dvc.yaml): exact-match retrieval over dataset sizes.

Usage: python stages/triple_faucet.py --params params.yaml --raw data/triple_faucet/raw \
           --embeddings data/triple_faucet/embeddings --state data/triple_faucet/queries \
           --out reports/triple_faucet

Per dataset size (`triple_faucet.sizes`, nested prefixes of the collection): the videos encoded with the
encode stage's encoder (`encode.encoder`, `encode.n_frames`) and a PCA fitted on that size's videos
(`encode.pca_dim`), written to `<embeddings>/<n>.npz`. Then `triple_faucet.n_queries` fresh scenes, each
a wrong guess's failure retrieved against every size (`ise/eval/triple_faucet.py`). Each finished query
is appended to `<state>/<key>/records.jsonl` (the key hashes the settings, the embeddings and the query
code), so an interrupted run resumes. Writes `<out>/summary.json` and `<out>/appendix.md`, logged to an
MLflow run.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ise.data.embeddings import build_task_embeddings, save_embeddings
from ise.data.index import load_frames, read_index
from ise.deps import code_sha1
from ise.encoders import make_encoder, subsample_indices
from ise.eval.tables import triple_faucet_appendix, triple_faucet_markdown
from ise.eval.triple_faucet import TASK, measure, object_order, size_label, summarise
from ise.jsonl import read_jsonl
from ise.params import ParamsError, load_section
from ise.tracking import log_metrics_flat, start_run, stop_on_sigterm

log = logging.getLogger("triple_faucet")


def encode_sizes(raw: Path, out: Path, sizes: list[int], order_seed: int, enc) -> dict[str, str]:
    """Every size's embeddings (``<out>/<n>.npz``): the encoder's features of its videos, a PCA of its own."""
    index = read_index(raw / "index.parquet")
    rows = index[index["task"] == TASK].reset_index(drop=True)
    n_objects = int(rows["object_id"].nunique())
    if not rows["success"][rows["correct"]].all():
        log.warning("some correct guesses failed in the collection: those objects have no success video")
    if max(sizes) > n_objects:
        raise ParamsError(f"triple_faucet.sizes asks for {max(sizes)} objects, the collection in {raw} has "
                          f"{n_objects}: rerun `dvc repro experiments/triple_faucet/dvc.yaml` after changing layouts")
    encoder = make_encoder(enc.encoder, weights=enc.weights, device=enc.device, batch_size=enc.batch_size,
                           allow_download=enc.allow_download)
    frames = load_frames(rows, raw, regenerate="dvc repro experiments/triple_faucet/dvc.yaml")
    feats = []
    for start in tqdm(range(0, len(rows), 64), desc="encode turn_faucets", leave=False):
        keys = rows["key"].iloc[start : start + 64]
        feats.append(encoder.encode(np.stack([frames[k][subsample_indices(len(frames[k]), enc.n_frames)] for k in keys])))
    raw_feats = np.concatenate(feats)
    order = object_order(n_objects, order_seed)
    paths = {}
    for n in sizes:
        keep = rows["object_id"].isin(order[:n]).to_numpy()
        emb = build_task_embeddings(rows[keep], raw_feats[keep], enc.pca_dim, encoder.distance)
        path = out / f"{n}.npz"
        save_embeddings(path, emb)
        paths[size_label(n)] = str(path)
        log.info("size %s: %d videos, PCA %d components", size_label(n), int(keep.sum()), int((emb["pca_explained"] > 0).sum()))
    return paths


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/triple_faucet/raw")
    parser.add_argument("--embeddings", default="data/triple_faucet/embeddings")
    parser.add_argument("--state", default="data/triple_faucet/queries", help="finished queries (resumption)")
    parser.add_argument("--out", default="reports/triple_faucet")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    p = load_section(args.params, "triple_faucet")
    enc = load_section(args.params, "encode")
    tau = load_section(args.params, "evaluate").tau
    image_size = load_section(args.params, "envs").image_size
    t0 = time.perf_counter()
    paths = encode_sizes(Path(args.raw), Path(args.embeddings), list(p.sizes), p.order_seed, enc)
    encode_seconds = round(time.perf_counter() - t0, 1)
    # a record is reusable only under the same settings, embeddings and query code
    setting = {"seed_start": p.seed_start, "encoder": enc.encoder, "weights": enc.weights, "tau": tau,
               "image_size": image_size,
               "emb_sha1": {k: hashlib.sha1(Path(f).read_bytes()).hexdigest() for k, f in paths.items()},
               "code_sha1": code_sha1(["ise/eval/triple_faucet.py"])}
    key = hashlib.sha1(json.dumps(setting, sort_keys=True).encode()).hexdigest()[:12]
    state = Path(args.state) / key
    state.mkdir(parents=True, exist_ok=True)
    records_file = state / "records.jsonl"
    done = {rec["i"]: rec for rec in read_jsonl(records_file)}
    log.info("params: %s; tau %g, encoder %s; %d queries kept in %s", p.model_dump(), tau, enc.encoder, len(done), state)
    t1 = time.perf_counter()
    with records_file.open("a") as f:
        def keep(rec: dict) -> None:
            f.write(json.dumps(rec, sort_keys=True) + "\n")
            f.flush()

        records = measure(p.n_queries, p.seed_start, paths, enc.encoder, enc.weights, tau, image_size, p.workers,
                          done=done, on_record=keep)
    labels = list(paths)
    summary = {"sizes": summarise(records, labels), "labels": labels, "tau": tau, "encoder": enc.encoder,
               "n_queries": p.n_queries, "jam_counts": {str(k): sum(r["jam"] == k for r in records) for k in range(3)},
               "encode_seconds": encode_seconds, "seconds_this_run": round(time.perf_counter() - t1, 1),
               "queries_this_run": len(records) - len(done), "params": p.model_dump()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({**summary, "appendix": triple_faucet_appendix(summary)}, indent=1,
                                                 sort_keys=True) + "\n")
    (out / "appendix.md").write_text(triple_faucet_markdown(summary))
    for label in labels:
        s = summary["sizes"][label]
        log.info("%s: exact match %.4f ± %.4f (random %.4f, ceiling %.4f; %d queries)", label, s["exact_match"]["mean"],
                 s["exact_match"]["sem"], s["random"]["mean"], s["ceiling"]["mean"], s["exact_match"]["n"])
    with start_run(p.mlflow_experiment, run_name="triple faucet: exact match over dataset sizes",
                   params={"triple_faucet": p.model_dump(), "tau": tau, "encoder": enc.encoder}):
        objects = {size_label(n): n for n in p.sizes}  # metric names take no parentheses: keyed by objects
        log_metrics_flat({f"objects_{objects[label]}": {row: s[row]["mean"] for row in ("exact_match", "nearest", "random",
                                                                                         "ceiling")}
                          for label, s in summary["sizes"].items()})
        import mlflow

        for f in (out / "summary.json", out / "appendix.md", records_file):
            mlflow.log_artifact(str(f))
    print(triple_faucet_markdown(summary), flush=True)
    log.info("wrote %s (%.0f s of queries)", out / "summary.json", summary["seconds_this_run"])


if __name__ == "__main__":
    main()
