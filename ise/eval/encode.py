"""The encode stage's work, for any episode store: features, per-task PCA, canonical embeddings, and
how well retrieval over them recovers a held-out object's θ.

Run by `stages/encode.py` (the suite, `data/raw` → `data/embeddings`) and `stages/door_encode.py`
(the door pipeline, `data/door/raw` → `data/door/embeddings`).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ise.data.embeddings import build_task_embeddings, save_embeddings
from ise.data.index import load_frames, read_index
from ise.encoders import subsample_indices
from ise.envs.spec import get_spec
from ise.eval.metrics import retrieval_quality

log = logging.getLogger(__name__)


def encode_tasks(p, encoder, raw: Path, out: Path, tasks: list[str]) -> tuple[dict, dict]:
    """Encode every episode of ``tasks`` in ``raw`` with ``encoder`` (``p``: the `encode` params) into
    ``out/<p.encoder>/<task>.npz``; returns (the retrieval report per task, seconds per task)."""
    index = read_index(Path(raw) / "index.parquet")
    taus = sorted({p.tau, *p.tau_sweep})
    report, timing = {}, {}
    for task in tasks:
        t0 = time.perf_counter()
        rows = index[index["task"] == task].reset_index(drop=True)
        if rows.empty:
            raise ValueError(f"task {task} has no episodes in {raw}/index.parquet: collect it first")
        frames = load_frames(rows, Path(raw))
        feats = []
        for start in tqdm(range(0, len(rows), 64), desc=f"encode {task}", leave=False):
            keys = rows["key"].iloc[start : start + 64]
            videos = np.stack([frames[k][subsample_indices(len(frames[k]), p.n_frames)] for k in keys])
            feats.append(encoder.encode(videos))
        emb = build_task_embeddings(rows, np.concatenate(feats), p.pca_dim, encoder.distance)
        save_embeddings(Path(out) / p.encoder / f"{task}.npz", emb)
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
    return report, timing
