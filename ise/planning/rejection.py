"""Rejection Module (design §2 step 2) and the `attract` alternative.

Rejection picks the candidate farthest from the failed plans: v* = argmax_i min_{F ∈ B_P} K(v_i, F),
with K = L2 on raw pixels by default (DINOv2 cosine as an option, :class:`DinoKernel`). With an empty
buffer every candidate ties and the first is taken. `attract` picks the candidate closest to a target
video (the best retrieved object's successful video).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ise.distances import distances

Kernel = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (n, ...) candidates, (m, ...) videos -> (n, m)


def pixel_l2(candidates: np.ndarray, videos: np.ndarray) -> np.ndarray:
    """L2 distance between flattened videos (float pixels), (n, m)."""
    a = candidates.reshape(len(candidates), -1).astype(np.float64)
    b = videos.reshape(len(videos), -1).astype(np.float64)
    sq = (a**2).sum(1)[:, None] + (b**2).sum(1)[None, :] - 2.0 * a @ b.T
    return np.sqrt(np.maximum(sq, 0.0))


class DinoKernel:
    """K = 1 − cosine between DINOv2 video features (8 frames' CLS tokens concatenated).

    Takes the videos as the replanner holds its candidates and failed plans, float (n, 8, 3, r, r) in
    [−1, 1] at the diffusion resolution (converted to uint8 RGB for the encoder, which resizes them to
    its input), or as uint8 (n, 8, H, W, 3)."""

    def __init__(self, encoder):
        self.encoder = encoder

    def __call__(self, candidates: np.ndarray, videos: np.ndarray) -> np.ndarray:
        return distances(self.encoder.encode(_uint8_videos(candidates)), self.encoder.encode(_uint8_videos(videos)),
                         "cosine")


def _uint8_videos(x) -> np.ndarray:
    """uint8 (n, T, H, W, 3) as they are; float model-space (n, T, 3, h, w) in [−1, 1] → uint8 (n, T, h, w, 3)."""
    x = np.asarray(x)
    if x.dtype == np.uint8:
        return x
    if x.ndim != 5 or x.shape[2] != 3:
        raise ValueError(f"expected float videos (n, T, 3, h, w) in [-1, 1] or uint8 (n, T, H, W, 3), got "
                         f"{x.dtype} {x.shape}")
    return np.rint((np.clip(x.astype(np.float32), -1, 1) + 1) * 127.5).astype(np.uint8).transpose(0, 1, 3, 4, 2)


def reject(candidates: np.ndarray, failed: Sequence[np.ndarray], kernel: Kernel = pixel_l2) -> tuple[int, np.ndarray]:
    """Index of argmax_i min_F K(v_i, F), and the per-candidate min distance (inf with no failed plans)."""
    if len(failed) == 0:
        return 0, np.full(len(candidates), np.inf)
    score = kernel(candidates, np.stack(failed)).min(axis=1)
    return int(np.argmax(score)), score


def attract(candidates: np.ndarray, target: np.ndarray, kernel: Kernel = pixel_l2) -> tuple[int, np.ndarray]:
    """Index of the candidate closest to ``target``, and the distances."""
    d = kernel(candidates, target[None])[:, 0]
    return int(np.argmin(d)), d
