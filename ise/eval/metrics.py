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


def replans_summary(replans, solved, max_attempts: int) -> dict:
    """Replans until success (SPEC §5) over trials.

    ``replans``: per trial the 0-based index of the successful attempt, M − 1 for an unsolved trial
    (paper-compatible); ``solved``: per trial whether any attempt succeeded. Returns the mean ± s.e.,
    the success rate within M, the unsolved count and the share solved within k replans, k = 0..M−1.
    """
    from ise.eval.video import mean_sem

    r, ok = np.asarray(replans, dtype=float), np.asarray(solved, dtype=bool)
    if len(r) == 0 or len(r) != len(ok):
        raise ValueError(f"need one replans count and one solved flag per trial, got {len(r)} and {len(ok)}")
    if ((r < 0) | (r > max_attempts - 1)).any() or (r[~ok] != max_attempts - 1).any():
        raise ValueError(f"replans must lie in [0, {max_attempts - 1}], and be {max_attempts - 1} when unsolved")
    mean, sem = mean_sem(r)
    return {
        "n_trials": int(len(r)), "max_attempts": int(max_attempts),
        "replans_mean": mean, "replans_sem": sem,
        "success_rate": float(ok.mean()), "unsolved": int((~ok).sum()),
        "replans": [int(x) for x in r], "solved": [bool(x) for x in ok],
        "success_within_k": [float((ok & (r <= k)).mean()) for k in range(max_attempts)],
    }
