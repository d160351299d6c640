"""Metrics of design §5, defined once.

Retrieval quality: for failed interactions of held-out (val/test) objects, the error between the
retrieved training object's θ and the true θ (continuous tasks), or the exact-match rate (discrete),
against a uniformly random choice of training entry. Reported as expectations under the retrieval
distribution p_i ∝ exp(−d_i/τ) (exact, no sampling noise), and for the single nearest entry.
"""

from __future__ import annotations

from math import comb

import numpy as np

from ise.distances import distances, retrieval_probs
from ise.stats import mean_sem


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
    """Replans until success (design §5) over trials.

    ``replans``: per trial the 0-based index of the successful attempt, M − 1 for an unsolved trial
    (paper-compatible); ``solved``: per trial whether any attempt succeeded. Returns the mean ± s.e.,
    the success rate within M, the unsolved count and the share solved within k replans, k = 0..M−1.
    """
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


def paired_difference(a, b) -> dict:
    """The paired difference a − b of replans over trials run on the same seeds and θ (design §5).

    ``a`` and ``b`` are per-trial replans of two variants, trial i of each on the same scene, so the
    scene-to-scene spread cancels in d_i = a_i − b_i. Returns the mean of d and its standard error
    (sd / √n), whether it is separated from 0 at 2 s.e. (|mean| > 2 s.e.; no spread and a non-zero
    mean counts as separated), and an exact two-sided sign test: under "neither variant tends to need
    fewer replans" the non-zero d_i are positive with probability ½, so with k of the n_pos + n_neg
    non-zero differences in the rarer direction, p = min(1, 2 · P[Bin(n_pos + n_neg, ½) ≤ k]).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) != len(b) or len(a) == 0:
        raise ValueError(f"a paired difference needs the same number (> 0) of trials, got {len(a)} and {len(b)}")
    d = a - b
    mean, sem = mean_sem(d)
    n_pos, n_neg = int((d > 0).sum()), int((d < 0).sum())
    m, k = n_pos + n_neg, min(n_pos, n_neg)
    p = 1.0 if m == 0 else min(1.0, 2.0 * sum(comb(m, i) for i in range(k + 1)) / 2.0**m)
    return {"n": int(len(d)), "mean": mean, "sem": sem, "separated": bool(abs(mean) > 2.0 * sem),
            "n_pos": n_pos, "n_neg": n_neg, "n_zero": int(len(d) - m), "sign_test_p": float(p)}


def time_to_success(planning_seconds, failed_executions, execute_seconds: float) -> np.ndarray:
    """Per trial: planning + execution time until the first success (design §6), in seconds.

    ``planning_seconds``: per trial the planning time of every attempt up to and including the
    successful one (retrieval, refinement, DDIM, upsampling, selection, action decoding, as measured);
    ``failed_executions``: per trial the failed executions before it; each costs ``execute_seconds``
    (the paper's ≈ 25 s per failed execution on its robot, not our simulator's time); the successful
    execution itself is not counted, as in the paper's figure. An unsolved trial counts all M attempts'
    planning and M failed executions, which makes the mean a lower bound when some trial is unsolved.
    """
    return np.asarray(planning_seconds, dtype=float) + execute_seconds * np.asarray(failed_executions, dtype=float)
