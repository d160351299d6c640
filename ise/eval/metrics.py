"""Metrics of SPEC §5, defined once.

Retrieval quality: for failed interactions of held-out (val/test) objects, the error between the
retrieved training object's θ and the true θ (continuous tasks), or the exact-match rate (discrete),
against a uniformly random choice of training entry. Reported as expectations under the retrieval
distribution p_i ∝ exp(−d_i/τ) (exact, no sampling noise), and for the single nearest entry.
"""

from __future__ import annotations

import numpy as np

from ise.planning.retrieval import distances, retrieval_probs


def retrieval_quality(emb: dict[str, np.ndarray], taus: list[float], continuous: bool) -> dict:
    """Retrieval quality of one task's embeddings (the dict of ``data/embeddings/<enc>/<task>.npz``)."""
    train = emb["split"] == "train"
    queries = (emb["split"] != "train") & ~emb["success"]
    if not queries.any():
        raise ValueError("no failed interactions of val/test objects to query with")
    db, q = emb["pca"][train], emb["pca"][queries]
    dist = str(emb["distance"])
    if continuous:
        th_db = emb["hidden"][train].astype(float)
        th_q = emb["hidden"][queries].astype(float)
        score = np.abs(th_db[None, :] - th_q[:, None])  # (Q, N) θ error of each candidate
    else:
        score = (emb["hidden"][train][None, :] == emb["hidden"][queries][:, None]).astype(float)
    nearest = np.argmin(distances(q, db, dist), axis=1)
    out = {
        "n_queries": int(queries.sum()),
        "n_database": int(train.sum()),
        "distance": dist,
        "random": float(score.mean()),
        "nearest": float(score[np.arange(len(q)), nearest].mean()),
        "by_tau": {},
    }
    for tau in taus:
        p = retrieval_probs(q, db, tau, dist)
        out["by_tau"][f"{tau:g}"] = {
            "expected": float((p * score).sum(axis=1).mean()),
            "entropy_ratio": float((-(p * np.log(np.maximum(p, 1e-300))).sum(1) / np.log(p.shape[1])).mean()),
        }
    return out
