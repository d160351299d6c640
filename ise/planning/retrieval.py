"""Retrieval module: sample a dataset entry close to the latest failed interaction (SPEC §2, step 5).

Paper: encode the failed interaction with the context encoder E, compare it with every dataset
video's feature, and sample entry i with probability

    p_i ∝ exp(−d_i / τ),      d_i = K(E(query), E(v_i))

then return the *canonical embedding* of the sampled entry's object. Symbols: ``query`` = E(query)
(PCA-projected, L2-normalised), ``database`` = the E(v_i) stacked, ``tau`` = τ, ``distance`` = K
(``cosine``: 1 − cos, for DINOv2 and CLIP features; ``l2``: Euclidean, otherwise).

The reference code instead used softmax(0.3 · cos), i.e. it *multiplied* the similarity by its
"temperature": with cosines in [−1, 1] the best-to-worst probability ratio is at most e^0.6 ≈ 1.8,
so its retrieval was close to uniform (REFERENCE A§6). τ here divides, as the paper writes it.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

Distance = Literal["cosine", "l2"]


def distances(query: np.ndarray, database: np.ndarray, distance: Distance) -> np.ndarray:
    """d (Q, N) between queries (Q, D) and database rows (N, D)."""
    query, database = np.atleast_2d(query), np.atleast_2d(database)
    if query.shape[1] != database.shape[1]:
        raise ValueError(f"query dim {query.shape[1]} != database dim {database.shape[1]}")
    if distance == "cosine":
        qn = query / np.maximum(np.linalg.norm(query, axis=1, keepdims=True), 1e-12)
        dn = database / np.maximum(np.linalg.norm(database, axis=1, keepdims=True), 1e-12)
        return 1.0 - qn @ dn.T
    if distance == "l2":
        sq = (query**2).sum(1)[:, None] + (database**2).sum(1)[None, :] - 2.0 * query @ database.T
        return np.sqrt(np.maximum(sq, 0.0))
    raise ValueError(f"unknown distance {distance!r}: choose 'cosine' or 'l2'")


def retrieval_probs(query: np.ndarray, database: np.ndarray, tau: float, distance: Distance) -> np.ndarray:
    """p (Q, N): p_i ∝ exp(−d_i / τ), computed stably (max-subtracted)."""
    if tau <= 0:
        raise ValueError(f"retrieval temperature tau must be > 0, got {tau}")
    logits = -distances(query.astype(np.float64), database.astype(np.float64), distance) / tau
    logits -= logits.max(axis=1, keepdims=True)
    p = np.exp(logits)
    return p / p.sum(axis=1, keepdims=True)


def sample_entries(probs: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n entry indices per query row (with replacement, as the paper's multinomial)."""
    return np.stack([rng.choice(probs.shape[1], size=n, replace=True, p=row) for row in np.atleast_2d(probs)])
